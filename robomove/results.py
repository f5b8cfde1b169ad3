"""Results of a run, read off its Trajectory: arrivals, distances, waiting, makespan, status.

`compute_results` works from the scenario and trajectory alone (plus what only the caller
knows: the planner's name and options, the seed and limits, the simulator's status, computing
time and figures, and the checker's verdict), so a trajectory from any planner, or from
another tool, gets the same figures. `Results.to_json` is the ``robomove-results/1`` object of
docs/results.md (its JSON Schema: docs/results.schema.json). This module is data only: the
tables that show it live in robomove/cli/tables.py.

Definitions (all times in seconds from the start of the scenario):

- entered: the robot's first breakpoint time; None if it never entered;
- arrived: `robomove.trajectory.Track.arrival`, the one definition: the moment it reached its
  goal and then stayed there until the end of the run; None otherwise (a removed robot never
  arrived);
- distance: Euclidean length of its path while present;
- waiting: time present and not moving, before it arrived (until it left or the run ended if
  it never arrived);
- status: ``arrived``, else ``removed`` (it left, or was removed before it could enter), else
  ``not_arrived``; ``never_entered`` when it has no breakpoints and was not removed.

Robots are listed in one order everywhere: declaration order, then robots added by events in
event order (`Scenario.all_robots`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from robomove.lowerbound import bound_stats
from robomove.model import RemoveRobot, Robot, Scenario
from robomove.trajectory import GOAL_TOL, Track, Trajectory
from robomove.verify import Violation, verify

FORMAT = "robomove-results/1"

RobotStatus = Literal["arrived", "removed", "not_arrived", "never_entered"]
ROBOT_STATUSES: tuple[str, ...] = ("arrived", "removed", "not_arrived", "never_entered")

RunStatus = Literal[
    "solved", "collided", "invalid", "timeout", "deadlock", "infeasible", "incomplete"
]
RUN_STATUSES: tuple[str, ...] = (
    "solved",
    "collided",
    "invalid",
    "timeout",
    "deadlock",
    "infeasible",
    "incomplete",
)
"""A run's status, the first that applies: ``collided`` (the checker found robots touching
each other, a wall, a block or the workspace's edge), ``invalid`` (the checker found another
broken rule: too fast, wrong start, presence), ``timeout`` (the computing time ran out before
every robot arrived), ``deadlock`` (the planner stopped because no robot could move),
``infeasible`` (the planner proved some goal unreachable), ``incomplete`` (some robot did not
arrive or never entered), else ``solved``: every robot arrived (or was removed by an event)
and the checker found nothing."""

COLLISION_KINDS: frozenset[str] = frozenset(
    {"robot-robot", "robot-wall", "robot-block", "outside-workspace"}
)
"""Checker findings that make a run ``collided``; any other finding makes it ``invalid``."""

Option = float | int | str | bool | None


@dataclass(frozen=True)
class RobotResult:
    """One robot's line of the results."""

    name: str
    priority: int
    entered: float | None
    arrived: float | None
    distance: float
    waiting: float
    status: RobotStatus

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "priority": self.priority,
            "entered": self.entered,
            "arrived": self.arrived,
            "distance": self.distance,
            "waiting": self.waiting,
            "status": self.status,
        }


@dataclass(frozen=True)
class Failure:
    """Why a run is not solved, in one sentence about the run as it ended.

    `rule` names what failed: for the paper's method the rule of the paper (``dc-check``,
    ``virtual-path``, ``deadlock``), otherwise the checker's kind or ``time-limit``,
    ``horizon``, ``infeasible``, ``not-arrived``, ``never-entered``. `robots` are the robots
    concerned (in the results' order), `time` when it first happened (None: at no one time).
    """

    rule: str
    robots: tuple[str, ...]
    time: float | None
    message: str

    def to_json(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "robots": list(self.robots),
            "time": self.time,
            "message": self.message,
        }


@dataclass(frozen=True)
class Timings:
    """Wall-clock seconds of each stage of a run (`plan` is the part of `simulate` spent
    inside the planner)."""

    load: float | None = None
    simulate: float | None = None
    plan: float | None = None
    verify: float | None = None
    results: float | None = None

    def to_json(self) -> dict[str, float | None]:
        return {
            "load": self.load,
            "simulate": self.simulate,
            "plan": self.plan,
            "verify": self.verify,
            "results": self.results,
        }


@dataclass(frozen=True)
class Results:
    """A run's results. `violations` is the checker's list (empty: verified).

    `seed`, `time_limit`, `horizon` and `planner_options` are the settings of the run (None
    when the trajectory did not come from a run of robomove); `stats` are the figures of the
    planner's last plan, made at `last_plan_at`.
    """

    scenario: str
    title: str | None
    planner: str
    status: RunStatus
    robots: tuple[RobotResult, ...]
    violations: tuple[Violation, ...]
    end_time: float
    failures: tuple[Failure, ...] = ()
    messages: tuple[str, ...] = ()
    planner_options: Mapping[str, Option] = field(default_factory=dict)
    seed: int | None = None
    time_limit: float | None = None
    horizon: float | None = None
    plan_seconds: float | None = None
    replans: int | None = None
    last_plan_at: float | None = None
    stats: Mapping[str, float | int | str] = field(default_factory=dict)
    timings: Timings = field(default_factory=Timings)

    @property
    def makespan(self) -> float | None:
        """The last arrival time; None when no robot arrived."""
        times = [r.arrived for r in self.robots if r.arrived is not None]
        return max(times) if times else None

    @property
    def sum_of_arrival_times(self) -> float | None:
        """The sum of every arrival time; None when no robot arrived."""
        times = [r.arrived for r in self.robots if r.arrived is not None]
        return math.fsum(times) if times else None

    @property
    def geometric_lower_bound(self) -> float | None:
        """The sum over robots of the fastest time alone (robomove.lowerbound), from `stats`."""
        value = self.stats.get("geometric_lower_bound")
        return None if value is None else float(value)

    @property
    def quality(self) -> float | None:
        """The sum of arrival times over the geometric lower bound (1 is perfect); None unless
        every robot the bound counts arrived."""
        value = self.stats.get("quality")
        return None if value is None else float(value)

    @property
    def verified(self) -> bool:
        return not self.violations

    @property
    def solved(self) -> bool:
        return self.status == "solved"

    @property
    def robot_order(self) -> tuple[str, ...]:
        """The robots' names in the one order every view uses."""
        return tuple(r.name for r in self.robots)

    def to_json(self) -> dict[str, Any]:
        """The ``robomove-results/1`` object: every key always present (null where empty)."""
        return {
            "format": FORMAT,
            "scenario": self.scenario,
            "title": self.title,
            "planner": self.planner,
            "planner_options": dict(self.planner_options),
            "seed": self.seed,
            "time_limit": self.time_limit,
            "horizon": self.horizon,
            "status": self.status,
            "end_time": self.end_time,
            "plan_seconds": self.plan_seconds,
            "replans": self.replans,
            "makespan": self.makespan,
            "sum_of_arrival_times": self.sum_of_arrival_times,
            "robots": [r.to_json() for r in self.robots],
            "violations": [v.to_json() for v in self.violations],
            "verified": self.verified,
            "failures": [f.to_json() for f in self.failures],
            "messages": list(self.messages),
            "last_plan_at": self.last_plan_at,
            "stats": dict(self.stats),
            "timings": self.timings.to_json(),
        }


def _effective(track: Track, end: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The track's breakpoints while present (cut at `left`), and when presence stops."""
    times, xy = track.times, track.xy
    stop = end if track.left is None else float(track.left)
    stop = max(stop, float(times[0]))
    if track.left is None:
        keep = times <= stop
        t, p = times[keep], xy[keep]
    else:
        k = int(np.searchsorted(times, stop, side="left"))
        t, p = times[:k], xy[:k]
        if k < len(times) and k > 0:
            ta, tb = float(times[k - 1]), float(times[k])
            u = (stop - ta) / (tb - ta) if tb > ta else 1.0
            at = xy[k - 1] + u * (xy[k] - xy[k - 1])
        else:
            at = xy[min(k, len(xy)) - 1] if k > 0 else xy[0]
        t, p = np.append(t, stop), np.vstack([p, at[None, :]])
    if t[-1] < stop:
        t, p = np.append(t, stop), np.vstack([p, p[-1:]])
    return t, p, stop


def robot_result(
    robot: Robot, track: Track | None, end: float, *, removed: bool = False
) -> RobotResult:
    """The figures of one robot (`end`: when the run stopped; `removed`: an event removes it)."""
    if track is None or not len(track.times):
        status: RobotStatus = "removed" if removed else "never_entered"
        return RobotResult(robot.name, robot.priority, None, None, 0.0, 0.0, status)
    t, p, _ = _effective(track, end)
    steps = np.diff(p, axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    distance = float(math.fsum(lengths.tolist()))
    arrived = track.arrival(robot.goal)
    durations = np.diff(t)
    still = lengths <= GOAL_TOL
    until = arrived if arrived is not None else float(t[-1])
    before = t[1:] <= until + 1e-12
    waiting = float(math.fsum(durations[still & before].tolist()))
    if arrived is not None:
        status = "arrived"
    elif track.left is not None:
        status = "removed"
    else:
        status = "not_arrived"
    return RobotResult(robot.name, robot.priority, float(t[0]), arrived, distance, waiting, status)


def run_status(
    robots: Iterable[RobotResult],
    violations: Sequence[Violation] = (),
    *,
    simulated: str | None = None,
    deadlock: bool = False,
) -> RunStatus:
    """The run's status from its robots, the checker's findings and what the simulator said
    (`simulated`: its status; `deadlock`: the planner stopped because nobody could move).

    The first of RUN_STATUSES that applies; ``solved`` needs every robot arrived or removed,
    no finding, and a simulator that did not stop early.

    >>> home = RobotResult("a", 0, 0.0, 5.0, 100.0, 0.0, "arrived")
    >>> run_status([home]), run_status([home], simulated="solved")
    ('solved', 'solved')
    >>> clash = Violation("robot-wall", ("a", "w"), 2.0, (10.0, 10.0))
    >>> run_status([home], [clash], simulated="solved")  # arrived, through a wall
    'collided'
    >>> run_status([home, RobotResult("b", 0, None, None, 0.0, 0.0, "never_entered")])
    'incomplete'
    """
    if any(v.kind in COLLISION_KINDS for v in violations):
        return "collided"
    if violations:
        return "invalid"
    if simulated == "timeout":
        return "timeout"
    if deadlock:
        return "deadlock"
    if simulated == "infeasible":
        return "infeasible"
    done = all(r.status in ("arrived", "removed") for r in robots)
    return "solved" if done and simulated in (None, "solved") else "incomplete"


def basic_failures(
    robots: Sequence[RobotResult], violations: Sequence[Violation], end: float
) -> list[Failure]:
    """The failures every run can name: each checker finding, then the robots that did not
    arrive by the end and those that never entered."""
    out = [
        Failure(v.kind, tuple(v.subjects), v.time, v.detail or f"{v.kind}: {', '.join(v.subjects)}")
        for v in violations
    ]
    missing = tuple(r.name for r in robots if r.status == "not_arrived")
    if missing:
        out.append(
            Failure(
                "not-arrived",
                missing,
                None,
                f"not on the goal when the run ended at {end:g} s: {', '.join(missing)}",
            )
        )
    never = tuple(r.name for r in robots if r.status == "never_entered")
    if never:
        out.append(Failure("never-entered", never, None, f"never entered: {', '.join(never)}"))
    return out


def run_end(trajectory: Trajectory) -> float:
    """When the run stopped: the trajectory's end time, or its last breakpoint if later."""
    end = trajectory.end_time
    for tr in trajectory.tracks.values():
        if len(tr.times):
            end = max(end, float(tr.times[-1]))
    return end


def robot_results(scenario: Scenario, trajectory: Trajectory) -> tuple[RobotResult, ...]:
    """Every robot's figures, in the one order (`Scenario.all_robots`)."""
    end = run_end(trajectory)
    removed = {e.action.name for e in scenario.events if isinstance(e.action, RemoveRobot)}
    return tuple(
        robot_result(r, trajectory.tracks.get(r.name), end, removed=r.name in removed)
        for r in scenario.all_robots()
    )


def compute_results(
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    violations: Sequence[Violation] | None = None,
    status: RunStatus | None = None,
    simulated: str | None = None,
    failures: Sequence[Failure] | None = None,
    planner: str | None = None,
    source: str | None = None,
    plan_seconds: float | None = None,
    stats: Mapping[str, Any] | None = None,
    messages: Sequence[str] = (),
    **settings: Any,
) -> Results:
    """The results of `trajectory` in `scenario`.

    `violations` are the checker's findings; when not given the checker runs here.
    `status` is the run's status when the caller decided it; otherwise `run_status` of the
    figures, the findings and `simulated` (the simulator's status). `failures` default to
    `basic_failures`. `planner` defaults to the scenario's planner setting, `source` to the
    scenario's file. `settings` are the other fields of `Results` (seed, time_limit, ...).
    """
    rows = robot_results(scenario, trajectory)
    found = tuple(verify(scenario, trajectory) if violations is None else violations)
    end = run_end(trajectory)
    return Results(
        scenario=scenario.source if source is None else source,
        title=scenario.title,
        planner=planner if planner is not None else scenario.planner,
        status=status if status is not None else run_status(rows, found, simulated=simulated),
        robots=rows,
        violations=found,
        end_time=end,
        failures=tuple(basic_failures(rows, found, end) if failures is None else failures),
        messages=tuple(messages),
        plan_seconds=plan_seconds,
        stats={**dict(stats or {}), **bound_stats(scenario, {r.name: r.arrived for r in rows})},
        **settings,
    )


__all__ = [
    "COLLISION_KINDS",
    "FORMAT",
    "ROBOT_STATUSES",
    "RUN_STATUSES",
    "Failure",
    "Results",
    "RobotResult",
    "RunStatus",
    "Timings",
    "basic_failures",
    "compute_results",
    "robot_result",
    "robot_results",
    "run_end",
    "run_status",
]
