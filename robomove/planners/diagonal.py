"""`DiagonalFirst`: a plan on the 8-connected lattice first, the wrapped 4-connected planner's
when that fails or is not better.

For ``motion any-angle`` scenarios the lattice of the problem (robomove.planners.roadmap) gets
its diagonal moves (robomove.mapf.octile) and the robots are planned one after another in
priority order on it (robomove.mapf.octile_prioritized, under the exact step rule of
robomove.mapf.octile_conflict), timed synchronously by robomove.planners.execute. That plan is
taken only when it solves and its sum of arrival times is below the wrapped planner's:

- when it is below even the least the 4-connected plan could reach (every robot waits for the
  latest `ready`, then walks its 4-connected shortest path at its speed), the wrapped planner
  is not run at all;
- otherwise the wrapped planner plans too and the lower sum wins (ties: the wrapped planner).

So the answer is never worse than the wrapped planner's, and complete whenever it is. Robots of
different speeds share one clock of ticks, each move taking a whole number of ticks
(`tick_counts`). A robot whose goal is
off the lattice holds the tiles its last leg reaches from its arrival on (`leg_tiles`). The
attempt is skipped (the wrapped planner answers alone) for starts or goals the lattice cannot
join and goals that cannot be reached (the wrapped planner proves those). ``motion grid``
scenarios get the wrapped planner's answer unchanged. `stats["diagonal"]` says what happened
("taken", "taken, grid skipped", "worse", or why it was skipped or failed).

At a later plan of the same run the answer before is repaired first: robots whose remaining
plan still holds keep it, the others are planned around them (robomove.planners.
diagonal_repair); the repair goes through the same choice, and when it cannot be made the
attempt plans every robot from scratch.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time

import numpy as np
import numpy.typing as npt

from robomove.errors import PlanningError
from robomove.mapf.distances import DistanceTimeout, distance_table
from robomove.mapf.graph import GridGraph
from robomove.mapf.octile import octile_graph
from robomove.mapf.octile_conflict import ratio_of
from robomove.mapf.octile_prioritized import solve_octile_prioritized
from robomove.model import Point, Scenario
from robomove.planners.base import Planner, PlanResult, Problem, RobotState
from robomove.planners.diagonal_repair import (
    DiagonalAnswer,
    answer_from_tracks,
    answer_of,
    repair_diagonal,
)
from robomove.planners.execute import Execution, compress, execute_plan
from robomove.planners.roadmap import Lattice, LatticeTimeout, build_lattice
from robomove.progress import ProgressEvent, tell

FloatArray = npt.NDArray[np.float64]
Tracks = dict[str, tuple[FloatArray, FloatArray]]

__all__ = ["DiagonalFirst", "arrival_sum", "grid_floor", "leg_tiles", "plan_diagonal"]

# the part of the time left that the diagonal attempt may use, the rest kept for the wrapped
# planner: only a short time limit binds, the attempt's own end is a count of work
# (robomove.mapf.octile_prioritized.OctileOptions.work), the same on any machine; not shared
# out among the events still to come, so that a run with more events ahead (a recording of a
# live session, replayed) gives its first plan the same room
_SHARE = 0.4
# robots of different speeds share a clock whose tick is one pitch at the fastest speed, at
# most this many times the slowest (`tick_counts`)
_SPREAD = 4
# the most distances (goals x nodes) kept on a graph for the replans to come
_ROWS_KEPT = 1 << 23


class DiagonalFirst:
    """Wraps a 4-connected lattice planner; its name is the inner planner's (module
    docstring).

    It remembers its last diagonal answer that was taken: at a later plan of the same run the
    robots whose plan still holds keep it and only the others are planned again
    (robomove.planners.diagonal_repair), before the attempt from scratch. A caller that
    answers a plan for it from a memory of earlier answers takes `memo()` after the plan and
    gives it back with `recall`; `state_key` is what such a memory must match besides the
    problem."""

    def __init__(self, inner: Planner, *, budget: float | None = None) -> None:
        """`budget`: the most seconds of each diagonal attempt (None: `_SHARE` of the time
        left; 0: never tried)."""
        self.inner = inner
        self.name = inner.name
        self.budget = budget
        self._before: DiagonalAnswer | None = None
        # the problem the remembered answer answered (a later one of the same run repairs it)
        self._before_of: tuple[Scenario, float] | None = None

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        """The better of the diagonal plan and the inner planner's (module docstring)."""
        if problem.scenario.motion == "grid" or not problem.robots:
            self._remember(problem, None)
            return self.inner.plan(problem, deadline=deadline, rng=rng)
        result, answer = self._plan(problem, deadline=deadline, rng=rng)
        if answer is None and result.status == "solved":
            answer = self._answer_of(problem, result)
        if answer is not None:
            answer = dataclasses.replace(answer, handed=dict(result.tracks))
        self._remember(problem, answer)
        return result

    def handed_back(self, problem: Problem, tracks: Tracks) -> None:
        """Hear that the plan just made for `problem` was handed back as `tracks` (a
        wrapper improved it): those are what the robots follow, and what a later repair
        keeps where they hold (robomove.planners.diagonal_repair)."""
        at = self._before_of
        if self._before is None or at is None or at[0] is not problem.scenario:
            return
        if at[1] == problem.time:
            self._before = dataclasses.replace(self._before, handed=dict(tracks))

    @staticmethod
    def _answer_of(problem: Problem, result: PlanResult) -> DiagonalAnswer | None:
        """The wrapped planner's plan as an answer a repair can start from (robots of one
        speed only)."""
        speeds = {st.speed for st in problem.robots}
        if len(speeds) != 1:
            return None
        lattice = build_lattice(problem.scenario, problem.walls, problem.blocks)
        return answer_from_tracks(problem, result.tracks, lattice, lattice.pitch / speeds.pop())

    def _plan(
        self, problem: Problem, *, deadline: float, rng: np.random.Generator
    ) -> tuple[PlanResult, DiagonalAnswer | None]:
        started = time.monotonic()
        budget = self._budget(problem, deadline)
        diagonal: PlanResult | None = None
        answer: DiagonalAnswer | None = None
        repair = ""
        if budget > 0.0:
            limit = min(deadline, started + budget)
            if self._before is not None and self._follows(problem):
                diagonal, repair, answer = repair_diagonal(problem, self._before, deadline=limit)
            if diagonal is None:
                diagonal, why, answer = _plan_diagonal(problem, deadline=limit)
        else:
            why = "skipped: no time"
        spent = time.monotonic() - started
        if diagonal is None:
            result = self.inner.plan(problem, deadline=deadline, rng=rng)
            result.stats.update({"diagonal": why, "diagonal_seconds": spent})
            if repair:
                result.stats["diagonal_repair"] = repair
            return result, None
        own = arrival_sum(problem, diagonal.tracks)
        diagonal.stats.update({"diagonal_seconds": spent, "diagonal_sum": own})
        if repair:
            diagonal.stats["diagonal_repair"] = repair
        floor = grid_floor(problem, deadline=deadline)
        if floor is not None and own < floor:
            diagonal.stats.update({"diagonal": "taken, grid skipped", "grid_floor": floor})
            return diagonal, answer
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        grid = arrival_sum(problem, result.tracks)
        if result.status == "solved" and grid <= own:
            result.stats.update({"diagonal": "worse", "diagonal_sum": own, "grid_sum": grid})
            result.stats["diagonal_seconds"] = spent
            return result, None
        diagonal.stats.update({"diagonal": "taken", "grid_sum": grid})
        return diagonal, answer

    def _remember(self, problem: Problem, answer: DiagonalAnswer | None) -> None:
        self._before = answer
        self._before_of = (problem.scenario, problem.time)

    def _follows(self, problem: Problem) -> bool:
        """Whether `problem` comes later in the run whose answer is remembered."""
        if self._before_of is None:
            return False
        scenario, at = self._before_of
        return problem.scenario is scenario and problem.time > at

    def memo(self) -> DiagonalAnswer | None:
        """The answer remembered now (to give back with `recall`)."""
        return self._before

    def recall(self, problem: Problem, memo: object) -> None:
        """Remember `memo` (a `memo()` taken after a plan of `problem`) as if that plan had
        just been made."""
        self._remember(problem, memo if isinstance(memo, DiagonalAnswer) else None)

    def state_key(self) -> str:
        """A digest of what the next plan depends on besides its problem and the random
        generator: the diagonal answer remembered."""
        h = hashlib.sha256()
        if self._before_of is not None:
            h.update(repr(self._before_of[1]).encode())
        if self._before is not None:
            h.update(repr((self._before.origin, self._before.row)).encode())
            for name in sorted(self._before.robots):
                plan = self._before.robots[name]
                h.update(repr((name, plan.first, plan.cells)).encode())
                for a in plan.track:
                    h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
            handed = self._before.handed or {}
            for name in sorted(handed):
                h.update(name.encode())
                for a in handed[name]:
                    h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()

    def _budget(self, problem: Problem, deadline: float) -> float:
        if self.budget is not None:
            return self.budget
        return _SHARE * max(0.0, deadline - time.monotonic())


def plan_diagonal(problem: Problem, *, deadline: float) -> tuple[PlanResult | None, str]:
    """The prioritized plan of `problem` on the 8-connected lattice as a solved PlanResult,
    or None and the reason it was not made (module docstring)."""
    result, why, _answer = _plan_diagonal(problem, deadline=deadline)
    return result, why


def _plan_diagonal(
    problem: Problem, *, deadline: float
) -> tuple[PlanResult | None, str, DiagonalAnswer | None]:
    """`plan_diagonal`, and the answer a later repair can start from (None: robots of several
    speeds or off the lattice, robomove.planners.diagonal_repair)."""
    states = problem.robots
    scenario = problem.scenario
    ticks = tick_counts([st.speed for st in states])
    tell(problem.progress, ProgressEvent("roadmap", problem.time, deadline=deadline))
    try:
        lattice = build_lattice(scenario, problem.walls, problem.blocks, deadline=deadline)
    except LatticeTimeout:
        return None, "failed: time limit", None
    ratio = ratio_of(lattice.size, lattice.pitch)
    names = [st.robot.name for st in states]
    try:
        starts = [lattice.anchor(st.robot.name, st.position, "position") for st in states]
    except PlanningError:
        return None, "skipped: a start the lattice cannot join", None
    try:
        goals = [lattice.anchor(st.robot.name, st.robot.goal, "goal") for st in states]
    except PlanningError:
        return None, "skipped: a goal the lattice cannot join", None
    targets = [None if lattice.node_at(st.robot.goal) >= 0 else st.robot.goal for st in states]
    held = [
        () if p is None else leg_tiles(lattice, v, p) for v, p in zip(goals, targets, strict=True)
    ]
    if len(set(starts)) < len(starts) or len(set(goals)) < len(goals):
        return None, "skipped: two robots on one lattice position", None
    graph = _octile(lattice)
    tell(problem.progress, ProgressEvent("planning", problem.time, deadline=deadline))
    try:
        dist = distance_table(graph, np.asarray(goals, dtype=np.int64), deadline=deadline)
    except DistanceTimeout:
        return None, "failed: time limit", None
    res = solve_octile_prioritized(
        graph,
        starts,
        goals,
        ratio=ratio,
        deadline=deadline,
        distances=dist,
        priorities=[st.robot.priority for st in states],
        held=held,
        ticks=ticks,
    )
    if res.status != "solved" or res.paths is None:
        return None, f"failed: {res.status}", None
    paths = res.paths
    t1 = max([problem.time, *(st.ready for st in states)])
    try:
        if max(ticks) == 1:
            run = execute_plan(
                lattice,
                paths,
                start_time=t1,
                speeds=[st.speed for st in states],
                origins=[st.position for st in states],
                targets=targets,
                names=names,
            )
        else:
            run = _execute_ticks(lattice, paths, ticks, states, t1, targets)
    except PlanningError:
        return None, "failed: a start leg", None
    if run.stuck:
        return None, "failed: a last leg off the lattice", None
    tracks: Tracks = {}
    for st, (times, xy) in zip(states, run.tracks, strict=True):
        if st.ready < times[0]:
            times = np.concatenate([[st.ready], times])
            xy = np.concatenate([np.asarray([st.position], dtype=np.float64), xy])
        tracks[st.robot.name] = (times, xy)
    n = len(states)
    away = paths != paths[-1][None, :]
    stats: dict[str, float | int | str] = {
        "path": "diagonal",
        "lattice_nodes": graph.num_nodes,
        "sum_of_costs": int(
            np.where(away.any(axis=0), len(paths) - np.argmax(away[::-1], axis=0), 0).sum()
        ),
        "makespan": len(paths) - 1,
        # the seconds of one row of the plan (a step, or a tick with robots of several speeds)
        "step_seconds": lattice.pitch / _base_speed([st.speed for st in states]),
        "lower_bound": int((dist[np.arange(n), np.asarray(starts)] * np.asarray(ticks)).sum()),
    }
    answer = None
    if max(ticks) == 1 and all(lattice.node_at(st.position) >= 0 for st in states):
        answer = answer_of(lattice, names, paths, tracks, t1, float(stats["step_seconds"]))
    return PlanResult("solved", tracks, stats=stats), "", answer


def tick_counts(speeds: list[float]) -> list[int]:
    """Ticks per move of each robot when robots of different speeds share one clock.

    A tick lasts pitch / b, with b the fastest speed, at most `_SPREAD` times the slowest; a
    robot of speed v takes ceil(b / v) ticks per move, so it never goes faster than v (a
    robot faster than b, or between two multiples, goes a little slower than it could).

    >>> tick_counts([20.0, 40.0, 40.0]), tick_counts([20.0, 30.0]), tick_counts([5.0, 100.0])
    ([2, 1, 1], [2, 1], [4, 1])
    >>> tick_counts([20.0, 20.0])
    [1, 1]
    """
    base = _base_speed(speeds)
    return [max(1, math.ceil(base / v - 1e-9)) for v in speeds]


def _execute_ticks(
    lattice: Lattice,
    paths: npt.NDArray[np.int64],
    ticks: list[int],
    states: tuple[RobotState, ...],
    t1: float,
    targets: list[Point | None],
) -> Execution:
    """Time a plan whose rows are ticks (robots of different speeds): the start legs as
    `execute_plan` takes them (everyone waiting until they are done), then each move of k
    ticks linearly over those ticks, then the last leg to an off-lattice goal at once (the
    tiles it reaches are the robot's from its arrival on)."""
    n = len(states)
    legs = execute_plan(
        lattice,
        paths[:1],
        start_time=t1,
        speeds=[st.speed for st in states],
        origins=[st.position for st in states],
        targets=[None] * n,
        names=[st.robot.name for st in states],
    )
    t2 = max(legs.arrival)
    tick = lattice.pitch / _base_speed([st.speed for st in states])
    tracks = []
    arrival = []
    for i, st in enumerate(states):
        times, xy = legs.tracks[i]
        tb, pb = [float(x) for x in times], [tuple(map(float, p)) for p in xy]
        col = paths[:, i].tolist()
        for c in range(1, len(col)):
            if col[c] != col[c - 1]:
                t0 = t2 + (c - ticks[i]) * tick
                if t0 > tb[-1]:
                    tb.append(t0)
                    pb.append(pb[-1])
                tb.append(t2 + c * tick)
                pb.append(lattice.position(col[c]))
        goal = targets[i]
        if goal is not None:
            here = pb[-1]
            tb.append(tb[-1] + max(abs(goal[0] - here[0]), abs(goal[1] - here[1])) / st.speed)
            pb.append(goal)
        tracks.append(compress(np.asarray(tb), np.asarray(pb, dtype=np.float64)))
        arrival.append(tb[-1])
    return Execution(tracks, arrival)


def _base_speed(speeds: list[float]) -> float:
    """The speed b of `tick_counts`: one pitch per tick."""
    return min(max(speeds), _SPREAD * min(speeds))


def leg_tiles(lattice: Lattice, node: int, goal: Point) -> tuple[int, ...]:
    """The nodes whose tiles (the pitch-square whose top-left corner is the node) the square
    swept from `node` to the off-lattice `goal` reaches: what the robot holds from its arrival
    on, so that nobody's step (robomove.mapf.octile_conflict.footprint) can meet the leg or the
    robot standing at its goal."""
    p, s = lattice.pitch, lattice.size
    x0, y0 = lattice.position(node)
    lo_x, hi_x = min(x0, goal[0]), max(x0, goal[0]) + s
    lo_y, hi_y = min(y0, goal[1]), max(y0, goal[1]) + s
    kx, ky = lattice.nearest_cell((x0, y0))
    out: list[int] = []
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            tx, ty = (kx + dx) * p, (ky + dy) * p
            v = lattice.node_of_cell(kx + dx, ky + dy)
            if v >= 0 and tx < hi_x and tx + p > lo_x and ty < hi_y and ty + p > lo_y:
                out.append(v)
    return tuple(out)


def _octile(lattice: Lattice) -> GridGraph:
    """The lattice's graph with its diagonal moves, cached on the graph. When the pitch
    exceeds the robot size each diagonal is also checked exactly (`Lattice.leg_clear`)."""
    exact = lattice.pitch > lattice.size

    def clear(u: int, v: int) -> bool:
        return lattice.leg_clear(lattice.position(u), lattice.position(v))

    def build() -> GridGraph:
        return octile_graph(lattice.graph, clear=clear if exact else None)

    return lattice.graph.cached("octile", GridGraph, build)


def grid_floor(problem: Problem, *, deadline: float | None = None) -> float | None:
    """The least sum of arrival times any 4-connected plan of `problem` can have: each robot
    that must move waits for the latest `ready`, then walks its 4-connected shortest path at
    its speed; one that need not move arrives at its `ready`. None when some robot cannot be
    placed on the lattice or reach its goal (the bound does not apply), or when `deadline`
    passes while the distances are computed."""
    states = problem.robots
    lattice = build_lattice(problem.scenario, problem.walls, problem.blocks)
    starts = [lattice.node_at(st.position) for st in states]
    goals = [lattice.node_at(st.robot.goal) for st in states]
    if min(starts, default=0) < 0 or min(goals, default=0) < 0:
        return None
    try:
        dist = goal_distances(lattice.graph, goals, deadline=deadline)
    except DistanceTimeout:
        return None
    steps = dist[np.arange(len(states)), np.asarray(starts, dtype=np.int64)]
    if np.any(steps < 0):
        return None
    t1 = max([problem.time, *(st.ready for st in states)])
    total = [
        st.ready if k == 0 else t1 + k * lattice.pitch / st.speed
        for st, k in zip(states, steps.tolist(), strict=True)
    ]
    return math.fsum(total)


def goal_distances(
    graph: GridGraph, goals: list[int], *, deadline: float | None = None
) -> npt.NDArray[np.int32]:
    """``distance_table(graph, goals)``, each goal's row computed once per graph (cached on
    it, up to `_ROWS_KEPT` entries: the replans of a run ask for the same goals again)."""
    rows: dict[int, npt.NDArray[np.int32]] = graph.cached("goal_rows", dict, dict)
    if (len(rows) + len(goals)) * graph.num_nodes > _ROWS_KEPT:
        rows.clear()
    missing = sorted({g for g in goals if g not in rows})
    if missing:
        table = distance_table(graph, np.asarray(missing, dtype=np.int64), deadline=deadline)
        for g, row in zip(missing, table, strict=True):
            rows[g] = row
    if not goals:
        return np.zeros((0, graph.num_nodes), dtype=np.int32)
    return np.stack([rows[g] for g in goals])


def arrival_sum(problem: Problem, tracks: Tracks) -> float:
    """The sum over the problem's robots of the time each reaches its final point to stay (a
    robot without a track stays where it is from its `ready` on)."""
    out: list[float] = []
    for st in problem.robots:
        if st.robot.name not in tracks:
            out.append(st.ready)
            continue
        times, xy = tracks[st.robot.name]
        moved = np.flatnonzero(np.any(xy != xy[-1], axis=1))
        out.append(float(times[int(moved[-1]) + 1]) if len(moved) else float(times[0]))
    return math.fsum(out)
