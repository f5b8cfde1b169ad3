"""Benchmark sweeps on MovingAI instances: one run per (map, scen, agents, planner, time limit).

Each run is independent and is executed in a fresh Python process (`run_isolated`), so its
peak memory is its own and a planner that overruns its deadline can be stopped. The code that
submits runs (`run_sweep`) takes any `concurrent.futures.Executor`: a local
ProcessPoolExecutor and a Dask cluster's executor (`dask_executor`) share one path.

A run loads the instance as a Scenario (robomove.mapimport), plans it, turns the plan into a
Trajectory, and counts it as solved only when the planner says solved, the independent
checker (robomove.verify) finds no violation, and every robot ends on its goal. The figures
(sum of costs, makespan) are re-derived from the Trajectory, not taken from the planner, in
MovingAI units: one step is one cell, sum of costs counts for each agent the step of its final
arrival at its goal; the lower bound is the sum of 4-connected shortest path lengths.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import io
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Executor, Future, as_completed
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from robomove.errors import RobomoveError
from robomove.fileio import atomic_write_text
from robomove.mapf.graph import GridGraph
from robomove.mapimport import scenario_cells, scenario_free
from robomove.model import DEFAULT_ROBOT_SIZE, PLANNERS, Scenario
from robomove.movingai import format_solution
from robomove.trajectory import Track, Trajectory

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

RunStatus = Literal["solved", "timeout", "infeasible", "incomplete", "invalid", "error"]
GRID_PLANNERS: tuple[str, ...] = ("grid-lacam", "grid-prioritized")
"""Discrete solvers run straight on the map's grid graph, bypassing the continuous pipeline."""
KNOWN_PLANNERS: tuple[str, ...] = PLANNERS + GRID_PLANNERS
SPEED_CARD: tuple[tuple[str, int, float], ...] = (
    ("random-32-32-10", 100, 1.03),
    ("random-32-32-10", 200, 1.14),
    ("random-32-32-10", 400, 1.93),
    ("room-32-32-4", 200, 2.41),
    ("maze-32-32-2", 100, 1.52),
    ("warehouse-10-20-10-2-1", 500, 1.30),
    ("warehouse-10-20-10-2-1", 1000, 2.02),
    ("den520d", 500, 1.01),
    ("den520d", 1000, 1.05),
)
"""The MovingAI instances of the planners' issue (issue 5; scenario ``{map}-random-1.scen``,
its first `agents` agents) as (map name, agents, ratio of the C++ LaCAM3 first solution's sum
of costs to the lower bound): the table of bench/mapf_bench.py and bench/refine_bench.py. The
C++ ratios play by the standard MAPF rules (right-angle following allowed), so they are a
reference, not a like-for-like target (docs/benchmarks.md)."""
CSV_FIELDS: tuple[str, ...] = (
    "map",
    "scen",
    "agents",
    "planner",
    "time_limit",
    "seed",
    "status",
    "seconds",
    "plan_seconds",
    "verify_seconds",
    "sum_of_costs",
    "makespan",
    "lower_bound",
    "soc_over_lb",
    "first_seconds",
    "first_soc_over_lb",
    "peak_mb",
    "violations",
    "message",
    "robot_fill",
)


@dataclass(frozen=True)
class RunSpec:
    """One benchmark run. Paths must be readable where the run executes (on every Dask worker).

    `planner` is one of KNOWN_PLANNERS or ``package.module:function`` naming a `PlanFunction`.
    `robot_fill` is the robot's side as a fraction of a map cell: 1 (a robot fills its cell,
    so it may not follow another around a corner) or at most 0.5 (the standard MAPF rules,
    which is what the C++ reference figures play by); see `cell_size`.
    """

    map_path: str
    scen_path: str
    agents: int
    planner: str
    time_limit: float
    seed: int = 0
    robot_size: float = DEFAULT_ROBOT_SIZE
    want_solution: bool = False
    memory_limit_mb: int | None = None
    robot_fill: float = 1.0

    @property
    def cell_size(self) -> float:
        """A map cell's side in pixels: the lattice pitch of the imported scenario."""
        return self.robot_size / self.robot_fill

    @property
    def map_name(self) -> str:
        return Path(self.map_path).stem

    @property
    def scen_name(self) -> str:
        return Path(self.scen_path).stem

    def label(self) -> str:
        return f"{self.scen_name} x{self.agents} {self.planner}"


@dataclass
class RunRecord:
    """What one run measured. Figures are None when the run did not produce them.

    `seconds` is the wall time of planning and building the trajectory (what a user waits for
    a plan); `plan_seconds` is the planner's own figure; `peak_mb` is the peak resident memory
    of the process that ran it. `solution` is Kei18's ``t:(x,y),...`` text when asked for.
    """

    map: str
    scen: str
    agents: int
    planner: str
    time_limit: float
    seed: int
    status: RunStatus
    seconds: float | None = None
    plan_seconds: float | None = None
    verify_seconds: float | None = None
    sum_of_costs: float | None = None
    makespan: float | None = None
    lower_bound: int | None = None
    soc_over_lb: float | None = None
    first_seconds: float | None = None
    first_soc_over_lb: float | None = None
    peak_mb: float | None = None
    violations: int | None = None
    message: str = ""
    robot_fill: float = 1.0
    solution: str | None = field(default=None, repr=False)

    @classmethod
    def for_spec(cls, spec: RunSpec, status: RunStatus, message: str = "") -> RunRecord:
        return cls(
            map=spec.map_name,
            scen=spec.scen_name,
            agents=spec.agents,
            planner=spec.planner,
            time_limit=spec.time_limit,
            seed=spec.seed,
            status=status,
            message=message,
            robot_fill=spec.robot_fill,
        )

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunRecord:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def csv_row(self) -> dict[str, str]:
        """The record as CSV cells: numbers without spurious digits, empty for missing."""
        row: dict[str, str] = {}
        for name in CSV_FIELDS:
            value = getattr(self, name)
            if value is None:
                row[name] = ""
            elif isinstance(value, float):
                exact = name in ("time_limit", "robot_fill")
                row[name] = f"{value:g}" if exact else f"{value:.6g}"
            else:
                row[name] = str(value)
        return row


@dataclass
class Attempt:
    """A plan function's answer: its status, the trajectory (when any) and its figures."""

    status: Literal["solved", "timeout", "infeasible", "incomplete"]
    trajectory: Trajectory | None
    plan_seconds: float
    message: str = ""
    stats: dict[str, float | int | str] = field(default_factory=dict)


PlanFunction = Callable[[Scenario, float, np.random.Generator], Attempt]
"""``fn(scenario, time_limit, rng) -> Attempt``: plans an imported scenario within the limit."""


# ---------------------------------------------------------------------------------------------
# Planning an instance


def plan_with_simulator(name: str) -> PlanFunction:
    """The real pipeline: robomove.simulate with planner `name` on the imported scenario."""

    def run(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
        from robomove.planners import get_planner
        from robomove.simulate import simulate

        outcome = simulate(scenario, get_planner(name), time_limit=time_limit, rng=rng)
        notes = list(outcome.messages[-2:])
        if "path" in outcome.stats:
            notes.insert(0, f"path {outcome.stats['path']}")
        return Attempt(
            outcome.status,
            outcome.trajectory,
            outcome.plan_seconds,
            "; ".join(notes),
            outcome.stats,
        )

    return run


def plan_on_grid(name: str) -> PlanFunction:
    """A discrete solver straight on the grid of the map, its plan stepped at robot speed.

    This measures the MAPF solver alone (no roadmap, no timing of the plan by the executor),
    as MovingAI results are usually reported; the checker still judges the trajectory.
    """

    def run(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
        from robomove.planners.roadmap import right_angle_follow_is_safe

        free = scenario_free(scenario)
        graph = GridGraph.from_free(
            free,
            right_angle_follow=right_angle_follow_is_safe(scenario.grid, scenario.robot_size),
        )
        pairs = scenario_cells(scenario)
        starts = np.array([graph.index[y, x] for (x, y), _ in pairs], dtype=np.int64)
        goals = np.array([graph.index[y, x] for _, (x, y) in pairs], dtype=np.int64)
        t0 = time.monotonic()
        deadline = t0 + time_limit
        if name == "grid-lacam":
            from robomove.mapf.lacam import solve_lacam

            result = solve_lacam(graph, starts, goals, deadline=deadline, rng=rng)
        else:
            from robomove.mapf.prioritized import solve_prioritized

            result = solve_prioritized(graph, starts, goals, deadline=deadline, rng=rng)
        seconds = time.monotonic() - t0
        trajectory = None
        if result.paths is not None and result.status == "solved":
            trajectory = grid_trajectory(scenario, graph, result.paths)
        return Attempt(result.status, trajectory, seconds, result.message)

    return run


def resolve_planner(name: str) -> PlanFunction:
    """The plan function for a planner name or a ``module:function`` reference."""
    if name in PLANNERS:
        return plan_with_simulator(name)
    if name in GRID_PLANNERS:
        return plan_on_grid(name)
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            fn = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            raise RobomoveError(f"cannot load planner function {name!r}: {exc}") from None
        if not callable(fn):
            raise RobomoveError(f"{name!r} is not a function")
        return fn  # type: ignore[no-any-return]
    raise RobomoveError(
        f"unknown planner {name!r}; choose one of {', '.join(KNOWN_PLANNERS)}"
        " or give package.module:function"
    )


def grid_trajectory(scenario: Scenario, graph: GridGraph, paths: IntArray) -> Trajectory:
    """A discrete plan (T+1, n node ids) as a Trajectory: one cell per grid/speed seconds.

    Each robot's trailing waits at its goal are dropped (a track holds its last point).
    """
    s = scenario.grid
    paths = np.asarray(paths, dtype=np.int64)
    tracks: dict[str, Track] = {}
    for i, robot in enumerate(scenario.robots):
        step = s / scenario.speed_of(robot)
        col = paths[:, i]
        last = len(col) - 1
        while last > 0 and col[last - 1] == col[last]:
            last -= 1
        xy = graph.cells[col[: last + 1]].astype(np.float64) * s
        times = np.arange(last + 1, dtype=np.float64) * step
        tracks[robot.name] = Track(robot.name, times, xy)
    end = max((tr.end for tr in tracks.values()), default=0.0)
    return Trajectory(tracks, {}, end)


# ---------------------------------------------------------------------------------------------
# Figures from a trajectory


def arrival_times(scenario: Scenario, trajectory: Trajectory) -> dict[str, float | None]:
    """For each robot, when it last reached its goal to stay there (None: it does not end there)."""
    out: dict[str, float | None] = {}
    for robot in scenario.robots:
        tr = trajectory.tracks.get(robot.name)
        out[robot.name] = None if tr is None else tr.arrival(robot.goal)
    return out


def lower_bounds(
    free: BoolArray, pairs: Sequence[tuple[tuple[int, int], tuple[int, int]]]
) -> IntArray:
    """Each agent's 4-connected shortest path length from start to goal (-1: unreachable).

    One breadth-first search per agent, all of them advanced together level by level with numpy
    (frontiers of (agent, cell) codes), each stopping as soon as it reaches its start.
    """
    graph = GridGraph.from_free(free)
    n_nodes = graph.num_nodes
    k = len(pairs)
    out = np.full(k, -1, dtype=np.int64)
    if k == 0 or n_nodes == 0:
        return out
    starts = np.array([graph.index[y, x] for (x, y), _ in pairs], dtype=np.int64)
    goals = np.array([graph.index[y, x] for _, (x, y) in pairs], dtype=np.int64)
    chunk = max(1, 40_000_000 // n_nodes)  # bound the visited array to ~40 MB
    for lo in range(0, k, chunk):
        hi = min(k, lo + chunk)
        out[lo:hi] = _bfs_batch(graph.neighbors, n_nodes, starts[lo:hi], goals[lo:hi])
    return out


def _bfs_batch(neighbors: IntArray, n_nodes: int, starts: IntArray, goals: IntArray) -> IntArray:
    k = len(starts)
    dist = np.full(k, -1, dtype=np.int64)
    visited = np.zeros(k * n_nodes, dtype=bool)
    frontier = np.arange(k, dtype=np.int64) * n_nodes + goals
    visited[frontier] = True
    level = 0
    while len(frontier):
        src = frontier // n_nodes
        node = frontier % n_nodes
        hit = node == starts[src]
        if hit.any():
            dist[src[hit]] = level
            frontier = frontier[dist[src] < 0]
            if not len(frontier):
                break
            src = frontier // n_nodes
            node = frontier % n_nodes
        # One direction at a time: within a direction, cell -> neighbour is injective, so the
        # new frontier has no duplicates once each direction sees the cells marked before it.
        parts = []
        for d in range(neighbors.shape[1]):
            nb = neighbors[node, d]
            ok = nb >= 0
            codes = src[ok] * n_nodes + nb[ok]
            codes = codes[~visited[codes]]
            visited[codes] = True
            parts.append(codes)
        frontier = np.concatenate(parts)
        level += 1
    return dist


def kei18_solution(scenario: Scenario, trajectory: Trajectory) -> str | None:
    """The plan in Kei18's text format, one ``t:(x,y),...`` line per step, agents in order.

    Positions are sampled every grid/speed seconds; None when a sample is off the cell
    corners (a plan that is not synchronous on the grid cannot be written in that format).
    """
    s = scenario.grid
    if len({scenario.speed_of(r) for r in scenario.robots}) > 1:
        return None
    step = s / scenario.speed
    end = max((tr.end for tr in trajectory.tracks.values()), default=0.0)
    steps = math.ceil(end / step - 1e-9)
    ts = np.arange(steps + 1, dtype=np.float64) * step
    cells = np.zeros((steps + 1, len(scenario.robots), 2), dtype=np.int64)
    for i, robot in enumerate(scenario.robots):
        tr = trajectory.tracks.get(robot.name)
        if tr is None or not len(tr.times):
            return None
        xy = np.stack(
            [np.interp(ts, tr.times, tr.xy[:, 0]), np.interp(ts, tr.times, tr.xy[:, 1])], axis=1
        )
        grid = np.round(xy / s)
        if np.any(np.abs(grid * s - xy) > 1e-6):
            return None
        cells[:, i] = grid.astype(np.int64)
    graph = GridGraph.from_free(scenario_free(scenario))
    nodes = graph.index[cells[:, :, 1], cells[:, :, 0]]
    if np.any(nodes < 0):
        return None
    return format_solution(graph, nodes)


# ---------------------------------------------------------------------------------------------
# One run


def run_spec(spec: RunSpec) -> RunRecord:
    """Run one spec in this process: import, plan, check, measure. Never raises for a bad run.

    Prefer `run_isolated`, which does this in a fresh process: here `peak_mb` is the peak of
    the whole current process so far.
    """
    try:
        return _run_spec(spec)
    except RobomoveError as exc:
        # the first line of a diagnostic reads "FILE:LINE:COL: error: ..."; the status says error
        first = str(exc).splitlines()[0].replace(": error: ", ": ", 1)
        return _with_memory(RunRecord.for_spec(spec, "error", first))
    except MemoryError:
        return _with_memory(RunRecord.for_spec(spec, "error", "out of memory"))
    except Exception as exc:  # a crash of a planner is a result of the benchmark too
        if spec.memory_limit_mb and isinstance(exc, SystemError | SyntaxError):
            # Under an address-space limit CPython can report a failed allocation as a
            # SystemError ("returned NULL without setting an exception") instead of MemoryError,
            # or, when it happens while a module is being compiled, as a SyntaxError. The
            # message keeps the original error.
            return _with_memory(
                RunRecord.for_spec(spec, "error", f"out of memory ({type(exc).__name__}: {exc})")
            )
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        return _with_memory(
            RunRecord.for_spec(spec, "error", f"{type(exc).__name__}: {exc}{where}")
        )


def _run_spec(spec: RunSpec) -> RunRecord:
    from robomove.mapimport import import_movingai
    from robomove.verify import verify

    plan = resolve_planner(spec.planner)
    scenario = import_movingai(
        spec.map_path,
        spec.scen_path,
        agents=spec.agents,
        robot_size=spec.robot_size,
        cell=spec.cell_size,
    )
    rng = np.random.default_rng(spec.seed)
    record = RunRecord.for_spec(spec, "error")
    lb = lower_bounds(scenario_free(scenario), scenario_cells(scenario))
    record.lower_bound = int(lb.sum()) if np.all(lb >= 0) else None

    t0 = time.monotonic()
    attempt = plan(scenario, spec.time_limit, rng)
    record.seconds = time.monotonic() - t0
    record.plan_seconds = attempt.plan_seconds
    record.message = attempt.message
    status: RunStatus = attempt.status
    if status == "solved" and record.seconds > spec.time_limit * 1.05 + 0.5:
        status, record.message = "timeout", f"solved after the time limit ({record.seconds:.1f} s)"
    if attempt.trajectory is not None and status == "solved":
        t1 = time.monotonic()
        violations = verify(scenario, attempt.trajectory)
        record.verify_seconds = time.monotonic() - t1
        record.violations = len(violations)
        arrivals = arrival_times(scenario, attempt.trajectory)
        missing = [name for name, t in arrivals.items() if t is None]
        if violations:
            status = "invalid"
            kinds = sorted({str(getattr(v, "kind", v)) for v in violations})
            record.message = f"checker found {len(violations)} violations: {', '.join(kinds)}"
        elif missing:
            status = "invalid"
            record.message = (
                f"{len(missing)} robots do not end on their goals: {', '.join(missing[:5])}"
            )
        else:
            unit = {r.name: scenario.speed_of(r) / scenario.grid for r in scenario.robots}
            costs = [t * unit[name] for name, t in arrivals.items() if t is not None]
            record.sum_of_costs = float(sum(costs))
            record.makespan = float(max(costs, default=0.0))
            if record.lower_bound:
                record.soc_over_lb = record.sum_of_costs / record.lower_bound
            elif record.lower_bound == 0:
                record.soc_over_lb = 1.0
            _first_plan(record, attempt.stats)
            if spec.want_solution:
                record.solution = kei18_solution(scenario, attempt.trajectory)
    record.status = status
    record.message = clip(record.message)
    return _with_memory(record)


def _first_plan(record: RunRecord, stats: dict[str, float | int | str]) -> None:
    """The figures of the first complete plan, before the planner refined it (hybrid): its
    seconds are the run's minus the refinement's, its ratio the discrete sum of costs over the
    lower bound (the same units for an imported map: one cell per step)."""
    refine_s = stats.get("refine_seconds")
    first_soc = stats.get("first_sum_of_costs")
    if not isinstance(refine_s, int | float) or not isinstance(first_soc, int | float):
        return
    if record.seconds is not None:
        record.first_seconds = max(0.0, record.seconds - float(refine_s))
    if record.lower_bound:
        record.first_soc_over_lb = float(first_soc) / record.lower_bound


def clip(text: str, limit: int = 200) -> str:
    """`text` cut to `limit` characters (an ellipsis marks the cut), for tables and CSV."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _with_memory(record: RunRecord) -> RunRecord:
    record.peak_mb = peak_memory_mb()
    return record


def peak_memory_mb() -> float:
    """Peak resident memory of this process, in MB.

    On Linux this is VmHWM of /proc/self/status: the peak of this program's own memory since
    it started. (``ru_maxrss`` is not used there: it survives exec, so a child would report at
    least the size its parent had when it forked.) Elsewhere ``ru_maxrss``.
    """
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text(encoding="ascii").splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    # ru_maxrss is in kilobytes on Linux, bytes on macOS
    return rss / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0)


def child_main(argv: Sequence[str]) -> int:
    """Entry of the fresh process `run_isolated` starts: ``SPEC.json OUT.json``."""
    spec_path, out_path = argv
    spec = RunSpec(**json.loads(Path(spec_path).read_text(encoding="utf-8")))
    if spec.memory_limit_mb:
        limit = spec.memory_limit_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    record = run_spec(spec)
    atomic_write_text(out_path, json.dumps(record.to_json()))
    return 0


def hard_timeout(spec: RunSpec) -> float:
    """How long `run_isolated` lets a child live: generous, since checking takes time too."""
    return 3.0 * spec.time_limit + 60.0


def run_isolated(spec: RunSpec) -> RunRecord:
    """Run one spec in a fresh Python process and return its record.

    A child that outlives `hard_timeout` is killed (status timeout); one that dies (a crash,
    the kernel's out-of-memory killer) gives status error with the end of its error output.
    """
    with tempfile.TemporaryDirectory(prefix="robomove-run-") as tmp:
        spec_file, out_file = Path(tmp, "spec.json"), Path(tmp, "record.json")
        spec_file.write_text(json.dumps(asdict(spec)), encoding="utf-8")
        code = (
            "import sys; from robomove.bench import child_main; sys.exit(child_main(sys.argv[1:]))"
        )
        env = dict(os.environ, PYTHONHASHSEED="0")
        limit = hard_timeout(spec)
        try:
            proc = subprocess.run(
                [sys.executable, "-c", code, str(spec_file), str(out_file)],
                capture_output=True,
                timeout=limit,
                env=env,
                check=False,
            )
        except subprocess.TimeoutExpired:
            record = RunRecord.for_spec(spec, "timeout", f"killed after {limit:g} s")
            record.seconds = limit
            return record
        if out_file.exists():
            return RunRecord.from_json(json.loads(out_file.read_text(encoding="utf-8")))
        tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or [""]
        return RunRecord.for_spec(
            spec, "error", f"worker exited with code {proc.returncode}: {tail[0]}"
        )


# ---------------------------------------------------------------------------------------------
# Sweeps


def make_specs(
    maps: Sequence[str | Path],
    *,
    scens: Sequence[str | Path] | None = None,
    scen_ids: Sequence[int] = (1,),
    agents: Sequence[int],
    planners: Sequence[str],
    time_limit: float,
    seed: int = 0,
    robot_size: float = DEFAULT_ROBOT_SIZE,
    robot_fill: float = 1.0,
    want_solution: bool = False,
    memory_limit_mb: int | None = None,
) -> list[RunSpec]:
    """The cross product of maps x scenario files x agent counts x planners.

    Without explicit `scens`, each map ``M.map`` uses ``M-random-I.scen`` beside it for each I
    in `scen_ids` (the benchmark's naming). With `scens`, each scen file goes with the map its
    name starts with (or with every map when there is only one).
    """
    if not 0 < robot_fill <= 1:
        raise RobomoveError(f"the robot fill must be in (0, 1], got {robot_fill:g}")
    for p in planners:
        if p not in KNOWN_PLANNERS and ":" not in p:
            raise RobomoveError(f"unknown planner {p!r}; choose one of {', '.join(KNOWN_PLANNERS)}")
    pairs: list[tuple[Path, Path]] = []
    for m in maps:
        mp = Path(m)
        if not mp.is_file():
            raise RobomoveError(f"{m}: no such map file")
        if scens:
            mine = [Path(s) for s in scens if len(maps) == 1 or Path(s).name.startswith(mp.stem)]
            if not mine:
                raise RobomoveError(f"{m}: none of the scenario files belongs to this map")
        else:
            mine = [mp.with_name(f"{mp.stem}-random-{i}.scen") for i in scen_ids]
        for sp in mine:
            if not sp.is_file():
                raise RobomoveError(f"{sp}: no such scenario file")
            pairs.append((mp, sp))
    return [
        RunSpec(
            str(mp),
            str(sp),
            n,
            planner,
            float(time_limit),
            seed,
            robot_size,
            want_solution,
            memory_limit_mb,
            robot_fill,
        )
        for mp, sp in pairs
        for n in agents
        for planner in planners
    ]


def run_sweep(
    specs: Sequence[RunSpec],
    executor: Executor,
    *,
    runner: Callable[[RunSpec], RunRecord] = run_isolated,
    on_result: Callable[[RunRecord], None] | None = None,
) -> list[RunRecord]:
    """Submit every spec to `executor`, return the records in spec order.

    Any `concurrent.futures.Executor` works: a ProcessPoolExecutor, a ThreadPoolExecutor, or
    the executor of a Dask client (``client.get_executor()``). `runner` must be picklable for
    process-based executors. `on_result` is called as each run finishes (for progress bars).
    A run whose submission itself fails (a worker lost) gives an error record.
    """
    futures: dict[Future[RunRecord], int] = {
        executor.submit(runner, spec): i for i, spec in enumerate(specs)
    }
    records: list[RunRecord | None] = [None] * len(specs)
    try:
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                record = fut.result()
            except Exception as exc:
                record = RunRecord.for_spec(specs[i], "error", f"{type(exc).__name__}: {exc}")
            records[i] = record
            if on_result is not None:
                on_result(record)
    except BaseException:
        # interrupted (Ctrl-C) or a callback failed: do not start the runs still queued
        for fut in futures:
            fut.cancel()
        raise
    return [r for r in records if r is not None]


@contextlib.contextmanager
def dask_executor(
    address: str, *, workers: int = 1, connect_timeout: float = 10.0
) -> Iterator[Executor]:
    """An Executor running on the Dask cluster at `address` (``local`` starts a LocalCluster).

    Needs the optional extra ``robomove[cluster]``; every worker needs robomove installed and
    the map and scenario files at the same paths.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise RobomoveError(
            "the Dask scheduler needs the optional extra: pip install 'robomove[cluster]'"
        ) from None
    with contextlib.ExitStack() as stack:
        if address == "local":
            cluster = stack.enter_context(
                LocalCluster(  # type: ignore[no-untyped-call]
                    n_workers=max(1, workers), threads_per_worker=1, processes=True
                )
            )
            client = stack.enter_context(Client(cluster))  # type: ignore[no-untyped-call]
        else:
            try:
                client = stack.enter_context(
                    Client(address, timeout=f"{connect_timeout}s")  # type: ignore[no-untyped-call]
                )
            except OSError as exc:
                raise RobomoveError(
                    f"cannot reach the Dask scheduler at {address}: {exc}"
                ) from None
        yield client.get_executor(pure=False)


# ---------------------------------------------------------------------------------------------
# Output


def write_csv(path: str | Path, records: Iterable[RunRecord]) -> None:
    """Write the records as CSV (columns CSV_FIELDS), atomically."""
    atomic_write_text(path, csv_text(records))


def csv_text(records: Iterable[RunRecord]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_FIELDS), lineterminator="\n")
    writer.writeheader()
    for r in records:
        writer.writerow(r.csv_row())
    return buf.getvalue()


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """The rows of a CSV written by `write_csv`, as dicts of strings."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


_STATUSES = ("solved", "timeout", "infeasible", "incomplete", "invalid", "error")


def read_records(path: str | Path) -> list[RunRecord]:
    """Records back from a CSV written by `write_csv` (solutions are not in the CSV).

    Raises RobomoveError naming the file and row when a row is not one of ours.
    """
    try:
        rows = read_csv(path)
    except OSError as exc:
        raise RobomoveError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise RobomoveError(f"{path}: not a CSV file: {exc}") from None
    out: list[RunRecord] = []
    for k, row in enumerate(rows, start=2):
        try:
            status = row["status"]
            if status not in _STATUSES:
                raise ValueError(f"unknown status {status!r}")

            def num(name: str, row: dict[str, str] = row) -> float | None:
                # columns added later (first_*) are absent from older files
                v = row.get(name, "") if name.startswith("first_") else row[name]
                return float(v) if v != "" else None

            lb = num("lower_bound")
            violations = num("violations")
            out.append(
                RunRecord(
                    map=row["map"],
                    scen=row["scen"],
                    agents=int(row["agents"]),
                    planner=row["planner"],
                    time_limit=float(row["time_limit"]),
                    seed=int(row["seed"]),
                    status=status,  # type: ignore[arg-type]
                    seconds=num("seconds"),
                    plan_seconds=num("plan_seconds"),
                    verify_seconds=num("verify_seconds"),
                    sum_of_costs=num("sum_of_costs"),
                    makespan=num("makespan"),
                    lower_bound=None if lb is None else int(lb),
                    soc_over_lb=num("soc_over_lb"),
                    first_seconds=num("first_seconds"),
                    first_soc_over_lb=num("first_soc_over_lb"),
                    peak_mb=num("peak_mb"),
                    violations=None if violations is None else int(violations),
                    message=row["message"],
                    robot_fill=float(row.get("robot_fill") or 1.0),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise RobomoveError(f"{path}: row {k} is not a robomove bench row: {exc}") from None
    return out


def solution_filename(record: RunRecord) -> str:
    return f"{record.scen}-{record.agents}-{record.planner.replace(':', '_')}.txt"


def write_solutions(folder: str | Path, records: Iterable[RunRecord]) -> list[Path]:
    """Write each solved record's solution text into `folder` (created); return the files."""
    out: list[Path] = []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for r in records:
        if r.solution is None:
            continue
        target = folder / solution_filename(r)
        atomic_write_text(target, r.solution)
        out.append(target)
    return out


# ---------------------------------------------------------------------------------------------
# Plot

PLOT_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
)


@dataclass(frozen=True)
class CurvePoint:
    """One point of the plot: at `agents`, the share of runs solved and their median seconds
    to the first complete plan (a refining planner's refinement not counted: the plot shows
    how fast a planner solves) and median sum of costs over the lower bound (final plans)."""

    agents: int
    runs: int
    solved: int
    median_seconds: float | None
    median_soc_over_lb: float | None = None

    @property
    def success_rate(self) -> float:
        return self.solved / self.runs if self.runs else 0.0


def summarize(records: Iterable[RunRecord]) -> dict[str, dict[str, list[CurvePoint]]]:
    """``{map: {planner: [CurvePoint by agents]}}``: success rate, medians over solved runs
    (seconds to the first complete plan, see CurvePoint)."""
    groups: dict[tuple[str, str, int], list[RunRecord]] = {}
    for r in records:
        groups.setdefault((r.map, r.planner, r.agents), []).append(r)
    out: dict[str, dict[str, list[CurvePoint]]] = {}
    for (m, p, n), runs in sorted(groups.items()):
        ok = [r for r in runs if r.status == "solved"]
        secs = [
            r.first_seconds if r.first_seconds is not None else r.seconds
            for r in ok
            if r.seconds is not None
        ]
        ratios = [r.soc_over_lb for r in ok if r.soc_over_lb is not None]
        point = CurvePoint(
            n,
            len(runs),
            len(ok),
            float(np.median(secs)) if secs else None,
            float(np.median(ratios)) if ratios else None,
        )
        out.setdefault(m, {}).setdefault(p, []).append(point)
    return out


@dataclass(frozen=True)
class _Axes:
    """A plot panel's box in pixels and its data ranges (y on a log scale when `log`)."""

    box: tuple[int, int, int, int]  # x0, y0 (top), x1, y1 (bottom)
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    log: bool = False

    def px(self, n: float) -> float:
        x0, _, x1, _ = self.box
        lo, hi = self.x_range
        return (x0 + x1) / 2 if hi == lo else x0 + (n - lo) / (hi - lo) * (x1 - x0)

    def py(self, v: float) -> float:
        _, y0, _, y1 = self.box
        lo, hi = self.y_range
        if self.log:
            v, lo, hi = math.log10(v), math.log10(lo), math.log10(hi)
        return y1 - (v - lo) / (hi - lo) * (y1 - y0)


def render_plot(records: Iterable[RunRecord]) -> Any:
    """A PIL image: for each map, success rate and median seconds against agent count.

    One row per map, one line per planner; seconds on a log scale (only solved runs count).
    """
    from PIL import Image, ImageDraw, ImageFont

    data = summarize(records)
    planners = sorted({p for by_planner in data.values() for p in by_planner})
    color = {p: PLOT_COLORS[i % len(PLOT_COLORS)] for i, p in enumerate(planners)}
    pw, ph, legend_h = 440, 270, 34
    maps = sorted(data)
    img = Image.new("RGB", (2 * pw, legend_h + max(1, len(maps)) * ph), "white")
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=13)
    small = ImageFont.load_default(size=11)
    x = 12
    for p in planners:
        draw.line([(x, 17), (x + 24, 17)], fill=color[p], width=3)
        draw.text((x + 30, 9), p, fill="black", font=font)
        x += 40 + int(draw.textlength(p, font=font))
    if not maps:
        draw.text((12, legend_h + 10), "no runs", fill="black", font=font)
    for row, m in enumerate(maps):
        by_planner = data[m]
        all_n = sorted({pt.agents for pts in by_planner.values() for pt in pts})
        secs = [pt.median_seconds for pts in by_planner.values() for pt in pts]
        known = [v for v in secs if v]
        s_lo = 10.0 ** math.floor(math.log10(min(known))) if known else 0.01
        s_hi = max(10.0 ** math.ceil(math.log10(max(known))) if known else 10.0, s_lo * 10)
        for col in range(2):
            ox, oy = col * pw, legend_h + row * ph
            box = (ox + 62, oy + 34, ox + pw - 18, oy + ph - 44)
            n_range = (float(all_n[0]), float(all_n[-1]))
            if col == 0:
                title = f"{m}: success rate"
                axes = _Axes(box, n_range, (0.0, 1.0))
                ticks = [(axes.py(v), f"{round(v * 100)}%") for v in (0.0, 0.25, 0.5, 0.75, 1.0)]
            else:
                title = f"{m}: seconds to a first plan (median of solved)"
                axes = _Axes(box, n_range, (s_lo, s_hi), log=True)
                exps = range(round(math.log10(s_lo)), round(math.log10(s_hi)) + 1)
                ticks = [(axes.py(10.0**e), f"{10.0**e:g}") for e in exps]
            x0, y0, x1, y1 = box
            draw.text((x0, oy + 10), title, fill="black", font=font)
            for yy, label in ticks:
                draw.line([(x0, yy), (x1, yy)], fill=(225, 225, 225))
                tw = draw.textlength(label, font=small)
                draw.text((x0 - 6 - tw, yy - 6), label, fill="black", font=small)
            for n in all_n:
                xx = axes.px(n)
                draw.line([(xx, y1), (xx, y1 + 4)], fill="black")
                tw = draw.textlength(str(n), font=small)
                draw.text((xx - tw / 2, y1 + 6), str(n), fill="black", font=small)
            draw.rectangle([x0, y0, x1, y1], outline="black")
            tw = draw.textlength("agents", font=small)
            draw.text(((x0 + x1) / 2 - tw / 2, y1 + 22), "agents", fill="black", font=small)
            for k, p in enumerate(planners):
                # earlier planners are drawn wider, so a line hidden under a later one shows
                width = 2 + 2 * (len(planners) - 1 - k)
                pts = by_planner.get(p, [])
                if col == 0:
                    xy = [(axes.px(pt.agents), axes.py(pt.success_rate)) for pt in pts]
                else:
                    xy = [
                        (axes.px(pt.agents), axes.py(pt.median_seconds))
                        for pt in pts
                        if pt.median_seconds
                    ]
                if len(xy) > 1:
                    draw.line(xy, fill=color[p], width=width, joint="curve")
                r = 1 + width
                for cx, cy in xy:
                    draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color[p])
    return img


def write_plot(path: str | Path, records: Iterable[RunRecord]) -> None:
    """Write `render_plot` as a PNG, atomically."""
    from robomove.fileio import atomic_path

    img = render_plot(records)
    with atomic_path(path, suffix=".png") as tmp:
        img.save(tmp, format="PNG")
