"""One run of a scenario: load, simulate, verify, results, as one `Run` record.

Every command that runs a scenario (``run``, ``play``, ``report``, ``demo``) and the
benchmark's continuous pipeline go through `execute`, so a run is judged the same way
everywhere: the simulator produces the Trajectory, the independent checker judges it, and
robomove.results reads the figures, the status and the failures off both.

The status (robomove.results.RUN_STATUSES) is ``solved`` only when every robot arrived (or
was removed by an event) and the checker found nothing. Failures name what failed; for the
paper's method they are named after the paper's rule (docs/paper.md): ``dc-check`` (the
two-corner DC check let robots overlap), ``virtual-path`` (a robot's path met a wall, a block
or the workspace's edge the virtual path should have led it around), ``deadlock`` (the DC
check stops every step of the robots left). Messages speak of the run as it ended: a plan's
forecast (a deadlock it foresaw) is kept only when the run reached it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robomove.model import Scenario
from robomove.progress import ProgressEvent, ProgressSink, tell
from robomove.results import (
    Failure,
    Option,
    Results,
    RobotResult,
    RunStatus,
    Timings,
    basic_failures,
    robot_results,
    run_end,
    run_status,
)
from robomove.trajectory import Trajectory
from robomove.verify import Violation

if TYPE_CHECKING:
    from robomove.planners.base import Planner

DEFAULT_SOURCE = "scenarios/paper.rmv"
"""The name shown for the bundled paper scenario, the default of the commands."""

EPS = 1e-9
"""Times closer than this are the same moment."""


@dataclass(frozen=True)
class Run:
    """Everything one run produced and how it was asked for.

    `source` is the name the scenario is shown by (a path, ``<stdin>``); `planner_options`
    the options given to the planner (None: its default); `horizon` the one given (None: the
    simulator's default bound); `seed` and `time_limit` are None for a trajectory judged
    without being simulated here (`judge`). `results` carries the figures, status, failures
    and messages every view shows, in the one robot order.
    """

    scenario: Scenario
    source: str
    planner: str
    planner_options: Mapping[str, Option]
    seed: int | None
    time_limit: float | None
    horizon: float | None
    trajectory: Trajectory
    violations: tuple[Violation, ...]
    results: Results
    timings: Timings

    @property
    def status(self) -> RunStatus:
        return self.results.status

    @property
    def solved(self) -> bool:
        return self.results.solved

    @property
    def verified(self) -> bool:
        return not self.violations

    @property
    def title(self) -> str:
        """The scenario's title, else its file name without the extension."""
        return self.scenario.title or Path(self.source).stem or "robomove run"


# --------------------------------------------------------------------------- loading


def parse_text(text: str, name: str) -> Scenario:
    """A scenario from its text; `name` is the file the diagnostics name."""
    from robomove import dsl

    return dsl.parse(text, file=name)


def load(path: str | None) -> tuple[str, Scenario]:
    """Read and parse the file at `path` (None: the bundled paper scenario).

    Returns the name to show for it and the scenario; errors are RobomoveErrors.
    """
    from robomove.errors import RobomoveError
    from robomove.fileio import read_text
    from robomove.resources import scenario_path

    if path is None:
        bundled = scenario_path()
        return DEFAULT_SOURCE, parse_text(read_text(bundled), str(bundled))
    p = Path(path)
    if not p.exists():
        raise RobomoveError(f"{path}: no such file")
    if p.is_dir():
        raise RobomoveError(f"{path}: is a folder, not a file")
    return path, parse_text(read_text(p), path)


# --------------------------------------------------------------------------- failures


def _names(names: Sequence[str]) -> str:
    return ", ".join(names)


def paper_failures(
    robots: Sequence[RobotResult],
    violations: Sequence[Violation],
    stats: Mapping[str, float | int | str],
    end: float,
) -> list[Failure]:
    """The failures of a run of the paper's method, named after the paper's rules: each
    checker finding as the rule that let it happen, then the deadlock, then the rest."""
    out = [_paper_finding(v, end) for v in violations]
    deadlock = _paper_deadlock(robots, stats, end)
    if deadlock is not None:
        out.append(deadlock)
        robots = [r for r in robots if r.status != "not_arrived"]  # explained by the deadlock
    out.extend(basic_failures(robots, (), end))
    return out


def _paper_finding(v: Violation, end: float) -> Failure:
    """A checker finding in a run of the paper's method, as the rule that let it happen: the
    DC check (robots overlap) or the virtual path (a robot meets a line)."""
    if v.kind == "robot-robot":
        return Failure(
            "dc-check",
            tuple(v.subjects),
            v.time,
            f"the DC check let robots {_names(v.subjects)} overlap, first at {v.time:.2f} s "
            "(it tests two corners of the other robot only)",
        )
    if v.kind in ("robot-wall", "robot-block", "outside-workspace"):
        robot, *what = v.subjects
        where = f"{v.kind.removeprefix('robot-')} {_names(what)}"
        if v.kind == "outside-workspace":
            where = "the workspace's edge"
        return Failure(
            "virtual-path",
            (robot,),
            v.time,
            f"robot {robot} ran into {where} at {v.time:.2f} s: its virtual path did not lead "
            "it around the line",
        )
    [failure] = basic_failures((), (v,), end)
    return failure


def _paper_deadlock(
    robots: Sequence[RobotResult], stats: Mapping[str, float | int | str], end: float
) -> Failure | None:
    """The last plan's deadlock, when the run lasted until it; it names the robots that did
    not arrive (every robot that had not arrived was stopped by the DC check).

    >>> stuck = [RobotResult("a", 0, 0.0, None, 80.0, 1.0, "not_arrived")]
    >>> _paper_deadlock(stuck, {"deadlock_at": 5.0}, 5.0).robots
    ('a',)
    >>> _paper_deadlock(stuck, {"deadlock_at": 5.0}, 3.0) is None  # foreseen after the end
    True
    """
    missing = tuple(r.name for r in robots if r.status == "not_arrived")
    stuck_at = stats.get("deadlock_at")
    if not missing or not isinstance(stuck_at, int | float) or stuck_at > end + EPS:
        return None
    return Failure(
        "deadlock",
        missing,
        float(stuck_at),
        f"deadlock at {float(stuck_at):g} s: the DC check stops every step of {_names(missing)}",
    )


FailureNamer = Callable[
    [Sequence[RobotResult], Sequence[Violation], Mapping[str, float | int | str], float],
    list[Failure],
]
FAILURE_NAMERS: dict[str, FailureNamer] = {"paper": paper_failures}
"""Planners whose failures have names of their own (the others get `basic_failures`)."""


def _limit_failures(
    failures: list[Failure], simulated: str, horizon_hit: bool, end: float
) -> list[Failure]:
    """Name the limit that stopped robots short of their goals (time limit, horizon)."""
    rule = "time-limit" if simulated == "timeout" else "horizon" if horizon_hit else None
    if simulated == "infeasible":
        rule = "infeasible"
    if rule is None:
        return failures
    why = {
        "time-limit": "the computing time limit ran out",
        "horizon": "the horizon ended the run",
        "infeasible": "the planner found no way for them",
    }[rule]
    return [
        Failure(rule, f.robots, f.time, f"{why} at {end:g} s before {_names(f.robots)} arrived")
        if f.rule == "not-arrived"
        else f
        for f in failures
    ]


# --------------------------------------------------------------------------- the run


def execute(
    scenario: Scenario,
    *,
    source: str | None = None,
    planner: str | None = None,
    refine: float | None = None,
    seed: int = 0,
    time_limit: float = 60.0,
    horizon: float | None = None,
    load_seconds: float | None = None,
    wrap: Callable[[Planner], Planner] | None = None,
    progress: ProgressSink | None = None,
) -> Run:
    """Simulate `scenario` with `planner` (default: the scenario's), check and judge it.

    `refine` as in robomove.planners.get_planner; `seed` seeds the run's random generator;
    `time_limit` bounds the planning seconds, `horizon` the simulated ones (docs/simulation.md);
    `wrap`, when given, is applied to the planner before the simulation uses it. `progress`,
    when given, receives the run's progress events (robomove.progress): the planner's, then
    ``checking``.
    """
    from robomove.planners import get_planner
    from robomove.simulate import simulate

    name = planner or scenario.planner
    t0 = time.perf_counter()
    chosen = get_planner(name, refine=refine)
    outcome = simulate(
        scenario,
        chosen if wrap is None else wrap(chosen),
        horizon=horizon,
        time_limit=time_limit,
        rng=np.random.default_rng(seed),
        progress=progress,
    )
    tell(progress, ProgressEvent("checking", at=outcome.trajectory.end_time))
    planner_message = None
    if outcome.planner_messages and outcome.planner_messages[-1][0] == outcome.last_plan_at:
        planner_message = outcome.planner_messages[-1]
    return judge(
        scenario,
        outcome.trajectory,
        source=source,
        planner=name,
        planner_options={"refine": refine},
        seed=seed,
        time_limit=time_limit,
        horizon=horizon,
        simulated=outcome.status,
        used_horizon=outcome.horizon,
        plan_seconds=outcome.plan_seconds,
        replans=outcome.replans,
        last_plan_at=outcome.last_plan_at,
        stats=outcome.stats,
        messages=outcome.messages,
        planner_message=planner_message,
        timings=Timings(
            load=load_seconds, simulate=time.perf_counter() - t0, plan=outcome.plan_seconds
        ),
    )


def judge(
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    source: str | None = None,
    planner: str | None = None,
    planner_options: Mapping[str, Option] | None = None,
    seed: int | None = None,
    time_limit: float | None = None,
    horizon: float | None = None,
    simulated: str = "solved",
    used_horizon: float = math.inf,
    plan_seconds: float | None = None,
    replans: int | None = None,
    last_plan_at: float | None = None,
    stats: Mapping[str, float | int | str] | None = None,
    messages: Sequence[str] = (),
    planner_message: tuple[float, str] | None = None,
    timings: Timings | None = None,
) -> Run:
    """Check a simulated trajectory and read its results: the second half of `execute`.

    `simulated` is the simulator's status and `used_horizon` the horizon it ran to;
    `planner_message` the last plan's message with its time (kept, for planners without a
    `FAILURE_NAMERS` entry, as a message about the last plan).
    """
    from robomove.lowerbound import bound_stats
    from robomove.verify import verify

    name = planner or scenario.planner
    t1 = time.perf_counter()
    violations = tuple(verify(scenario, trajectory))
    t2 = time.perf_counter()
    rows = robot_results(scenario, trajectory)
    stats = {**dict(stats or {}), **bound_stats(scenario, {r.name: r.arrived for r in rows})}
    end = run_end(trajectory)
    namer = FAILURE_NAMERS.get(name)
    if namer is not None:
        failures = namer(rows, violations, stats, end)
    else:
        failures = basic_failures(rows, violations, end)
    failures = _limit_failures(failures, simulated, end >= used_horizon - EPS, end)
    notes = list(messages)
    if namer is None and planner_message is not None:
        at, text = planner_message
        notes.append(f"the last plan (at {at:g} s): {text}")
    status = run_status(
        rows,
        violations,
        simulated=simulated,
        deadlock=any(f.rule == "deadlock" for f in failures),
    )
    given = timings or Timings()
    timings = replace(given, verify=t2 - t1, results=time.perf_counter() - t2)
    options = dict(planner_options or {})
    shown = scenario.source if source is None else source
    results = Results(
        scenario=shown,
        title=scenario.title,
        planner=name,
        status=status,
        robots=rows,
        violations=violations,
        end_time=end,
        failures=tuple(failures),
        messages=tuple(notes),
        planner_options=options,
        seed=seed,
        time_limit=time_limit,
        horizon=horizon,
        plan_seconds=plan_seconds,
        replans=replans,
        last_plan_at=last_plan_at,
        stats=stats,
        timings=timings,
    )
    return Run(
        scenario=scenario,
        source=shown,
        planner=name,
        planner_options=options,
        seed=seed,
        time_limit=time_limit,
        horizon=horizon,
        trajectory=trajectory,
        violations=violations,
        results=results,
        timings=timings,
    )


def run_file(
    path: str | None,
    *,
    planner: str | None = None,
    refine: float | None = None,
    seed: int = 0,
    time_limit: float = 60.0,
    horizon: float | None = None,
    progress: ProgressSink | None = None,
) -> Run:
    """`load` the file at `path` (None: the bundled paper scenario), then `execute` it."""
    t0 = time.perf_counter()
    source, scenario = load(path)
    return execute(
        scenario,
        source=source,
        planner=planner,
        refine=refine,
        seed=seed,
        time_limit=time_limit,
        horizon=horizon,
        load_seconds=time.perf_counter() - t0,
        progress=progress,
    )


__all__ = [
    "DEFAULT_SOURCE",
    "FAILURE_NAMERS",
    "Run",
    "execute",
    "judge",
    "load",
    "paper_failures",
    "parse_text",
    "run_file",
]
