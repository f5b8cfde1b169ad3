"""One benchmark run: import the instance, plan it, judge it (robomove.run), measure it; in
this process (`run_spec`) or in a fresh one (`run_isolated`), so its peak memory is its own
and a planner that overruns its deadline can be stopped.

A run counts as solved only when the planner says solved and robomove.run judges the
Trajectory solved: the independent checker finds no violation and every robot ends on its
goal. The figures (sum of costs, makespan) are re-derived from the Trajectory, not taken from
the planner, in MovingAI units: one step is one cell, sum of costs counts for each agent the
step of its final arrival at its goal; the lower bound is the sum of 4-connected shortest path
lengths.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from robomove.benchmark.figures import kei18_solution, lower_bounds
from robomove.benchmark.mapimport import scenario_cells, scenario_free
from robomove.benchmark.planning import Attempt, resolve_planner
from robomove.benchmark.progress_file import ProgressFile
from robomove.benchmark.records import Measurement, RunSpec, RunStatus
from robomove.errors import RobomoveError
from robomove.fileio import atomic_write_text
from robomove.model import PLANNERS, Scenario
from robomove.progress import ProgressEvent, tell


def run_spec(spec: RunSpec) -> Measurement:
    """Run one spec in this process: import, plan, check, measure. Never raises for a bad run.

    Prefer `run_isolated`, which does this in a fresh process: here `peak_mb` is the peak of
    the whole current process so far.
    """
    try:
        return _run_spec(spec)
    except RobomoveError as exc:
        # the first line of a diagnostic reads "FILE:LINE:COL: error: ..."; the status says error
        first = str(exc).splitlines()[0].replace(": error: ", ": ", 1)
        return _with_memory(Measurement.for_spec(spec, "error", first))
    except MemoryError:
        return _with_memory(Measurement.for_spec(spec, "error", "out of memory"))
    except Exception as exc:  # a crash of a planner is a result of the benchmark too
        if spec.memory_limit_mb and isinstance(exc, SystemError | SyntaxError):
            # Under an address-space limit CPython can report a failed allocation as a
            # SystemError ("returned NULL without setting an exception") instead of MemoryError,
            # or, when it happens while a module is being compiled, as a SyntaxError. The
            # message keeps the original error.
            return _with_memory(
                Measurement.for_spec(spec, "error", f"out of memory ({type(exc).__name__}: {exc})")
            )
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        return _with_memory(
            Measurement.for_spec(spec, "error", f"{type(exc).__name__}: {exc}{where}")
        )


def _run_spec(spec: RunSpec) -> Measurement:
    from robomove.benchmark.mapimport import import_movingai

    # the simulator's planners tell their own phases; of the others the sweep hears
    # "planning" and "checking"
    sink = None if spec.progress_path is None else ProgressFile(spec.progress_path)
    plan = resolve_planner(spec.planner, sink)
    scenario = import_movingai(
        spec.map_path,
        spec.scen_path,
        agents=spec.agents,
        robot_size=spec.robot_size,
        cell=spec.cell_size,
    )
    rng = np.random.default_rng(spec.seed)
    record = Measurement.for_spec(spec, "error")
    lb = lower_bounds(scenario_free(scenario), scenario_cells(scenario))
    record.lower_bound = int(lb.sum()) if np.all(lb >= 0) else None

    record.load = os.getloadavg()[0]
    t0, c0 = time.monotonic(), time.process_time()
    if spec.planner not in PLANNERS:
        tell(sink, ProgressEvent("planning", deadline=t0 + spec.time_limit))
    attempt = plan(scenario, spec.time_limit, rng)
    record.seconds = time.monotonic() - t0
    record.cpu_seconds = time.process_time() - c0
    record.plan_seconds = attempt.plan_seconds
    record.message = attempt.message
    status: RunStatus = attempt.status
    if status == "solved" and record.seconds > spec.time_limit * 1.05 + 0.5:
        status, record.message = "timeout", f"solved after the time limit ({record.seconds:.1f} s)"
    if attempt.trajectory is not None and status == "solved":
        tell(sink, ProgressEvent("checking"))
        status = _judge(spec, scenario, attempt, record)
    record.status = status
    record.message = clip(record.message)
    return _with_memory(record)


def _judge(spec: RunSpec, scenario: Scenario, attempt: Attempt, record: Measurement) -> RunStatus:
    """Judge a plan that claims solved with robomove.run and fill in the figures; the status."""
    from robomove.run import judge

    assert attempt.trajectory is not None
    run = judge(
        scenario,
        attempt.trajectory,
        planner=spec.planner,
        seed=spec.seed,
        time_limit=spec.time_limit,
        simulated=attempt.status,
        plan_seconds=attempt.plan_seconds,
        stats=attempt.stats,
    )
    record.verify_seconds = run.timings.verify
    record.violations = len(run.violations)
    if run.violations:
        kinds = sorted({v.kind for v in run.violations})
        record.message = f"checker found {len(run.violations)} violations: {', '.join(kinds)}"
        return "invalid"
    missing = [r.name for r in run.results.robots if r.arrived is None]
    if missing or not run.solved:
        record.message = (
            f"{len(missing)} robots do not end on their goals: {', '.join(missing[:5])}"
        )
        return "invalid"
    unit = {r.name: scenario.speed_of(r) / scenario.grid for r in scenario.robots}
    costs = [r.arrived * unit[r.name] for r in run.results.robots if r.arrived is not None]
    record.sum_of_costs = float(sum(costs))
    record.makespan = float(max(costs, default=0.0))
    if record.lower_bound:
        record.soc_over_lb = record.sum_of_costs / record.lower_bound
    elif record.lower_bound == 0:
        record.soc_over_lb = 1.0
    _first_plan(record, attempt.stats)
    if spec.want_solution:
        record.solution = kei18_solution(scenario, attempt.trajectory)
    return "solved"


def _first_plan(record: Measurement, stats: dict[str, float | int | str]) -> None:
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


def _with_memory(record: Measurement) -> Measurement:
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


def run_isolated(spec: RunSpec) -> Measurement:
    """Run one spec in a fresh Python process and return its record.

    A child that outlives `hard_timeout` is killed (status timeout); one that dies (a crash,
    the kernel's out-of-memory killer) gives status error with the end of its error output.
    """
    with tempfile.TemporaryDirectory(prefix="robomove-run-") as tmp:
        spec_file, out_file = Path(tmp, "spec.json"), Path(tmp, "record.json")
        spec_file.write_text(json.dumps(asdict(spec)), encoding="utf-8")
        code = (
            "import sys; from robomove.benchmark.isolated import child_main; "
            "sys.exit(child_main(sys.argv[1:]))"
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
            record = Measurement.for_spec(spec, "timeout", f"killed after {limit:g} s")
            record.seconds = limit
            return record
        if out_file.exists():
            return Measurement.from_json(json.loads(out_file.read_text(encoding="utf-8")))
        tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or [""]
        return Measurement.for_spec(
            spec, "error", f"worker exited with code {proc.returncode}: {tail[0]}"
        )
