"""Results of a run, read off its Trajectory: arrivals, distances, waiting, makespan.

`compute_results` works from the scenario and trajectory alone (plus what only the caller
knows: the planner's name, status, computing time and figures, and the checker's verdict),
so a trajectory from any planner, or from another tool, gets the same figures. `to_json`
gives the stable layout of docs/results-json (``robomove-results/1``); `results_table` and
`violations_table` are the rich tables the run command and the reports share.

Definitions (all times in seconds from the start of the scenario):

- entered: the robot's first breakpoint time; None if it never entered;
- arrived: the moment it reached its goal and then stayed there until the end of the run or
  its removal; None otherwise;
- distance: Euclidean length of its path while present;
- waiting: time present and not moving, before it arrived (until it left or the run ended if
  it never arrived);
- status: ``arrived``, else ``removed`` (it left), else ``not_arrived``; ``never_entered``
  when it has no breakpoints.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from rich.table import Table

from robomove.lowerbound import bound_stats
from robomove.model import Robot, Scenario
from robomove.trajectory import Track, Trajectory
from robomove.verify import Violation, verify

FORMAT = "robomove-results/1"
GOAL_TOL = 1e-6
"""A robot within this many pixels of its goal (on both axes) is on it."""

RobotStatus = Literal["arrived", "removed", "not_arrived", "never_entered"]
ROBOT_STATUSES: tuple[str, ...] = ("arrived", "removed", "not_arrived", "never_entered")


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


@dataclass
class Results:
    """A run's results. `violations` is the checker's list (empty: verified)."""

    scenario: str
    title: str | None
    planner: str
    status: str
    plan_seconds: float | None
    robots: list[RobotResult]
    violations: list[Violation]
    stats: dict[str, Any] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)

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
    def verified(self) -> bool:
        return not self.violations

    def to_json(self) -> dict[str, Any]:
        """The ``robomove-results/1`` object (keys as in docs; `stats`/`messages` are extras)."""
        out: dict[str, Any] = {
            "format": FORMAT,
            "scenario": self.scenario,
            "title": self.title,
            "planner": self.planner,
            "status": self.status,
            "plan_seconds": self.plan_seconds,
            "makespan": self.makespan,
            "sum_of_arrival_times": self.sum_of_arrival_times,
            "robots": [r.to_json() for r in self.robots],
            "violations": [v.to_json() for v in self.violations],
            "verified": self.verified,
            "stats": dict(self.stats),
        }
        if self.messages:
            out["messages"] = list(self.messages)
        return out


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


def robot_result(robot: Robot, track: Track | None, end: float) -> RobotResult:
    """The figures of one robot (`end`: when the run stopped)."""
    if track is None or not len(track.times):
        return RobotResult(robot.name, robot.priority, None, None, 0.0, 0.0, "never_entered")
    t, p, _ = _effective(track, end)
    steps = np.diff(p, axis=0)
    lengths = np.hypot(steps[:, 0], steps[:, 1])
    distance = float(math.fsum(lengths.tolist()))
    at_goal = np.all(np.abs(p - np.asarray(robot.goal, dtype=np.float64)) <= GOAL_TOL, axis=1)
    arrived: float | None = None
    if at_goal[-1]:
        away = np.flatnonzero(~at_goal)
        arrived = float(t[int(away[-1]) + 1]) if len(away) else float(t[0])
    durations = np.diff(t)
    still = lengths <= GOAL_TOL
    until = arrived if arrived is not None else float(t[-1])
    before = t[1:] <= until + 1e-12
    waiting = float(math.fsum(durations[still & before].tolist()))
    status: RobotStatus
    if arrived is not None:
        status = "arrived"
    elif track.left is not None:
        status = "removed"
    else:
        status = "not_arrived"
    return RobotResult(robot.name, robot.priority, float(t[0]), arrived, distance, waiting, status)


def run_status(robots: Iterable[RobotResult]) -> str:
    """``solved`` when every robot that entered arrived or was removed, else ``incomplete``.

    The simulator decides the final status (it alone knows about time-outs and infeasible
    problems); this is the verdict the robots' figures alone support.
    """
    ok = all(r.status in ("arrived", "removed", "never_entered") for r in robots)
    return "solved" if ok else "incomplete"


def compute_results(
    scenario: Scenario,
    trajectory: Trajectory,
    *,
    violations: Sequence[Violation] | None = None,
    status: str | None = None,
    planner: str | None = None,
    plan_seconds: float | None = None,
    stats: Mapping[str, Any] | None = None,
    messages: Sequence[str] = (),
) -> Results:
    """The results of `trajectory` in `scenario`.

    `violations` are the checker's findings; when not given the checker runs here.
    `status` is the run's status as the simulator decided it (default: `run_status`).
    `planner` defaults to the scenario's planner setting.
    """
    end = trajectory.end_time
    for tr in trajectory.tracks.values():
        if len(tr.times):
            end = max(end, float(tr.times[-1]))
    rows = [robot_result(r, trajectory.tracks.get(r.name), end) for r in scenario.all_robots()]
    found = list(verify(scenario, trajectory) if violations is None else violations)
    return Results(
        scenario=scenario.source,
        title=scenario.title,
        planner=planner if planner is not None else scenario.planner,
        status=status if status is not None else run_status(rows),
        plan_seconds=plan_seconds,
        robots=rows,
        violations=found,
        stats={**dict(stats or {}), **bound_stats(scenario, {r.name: r.arrived for r in rows})},
        messages=list(messages),
    )


# --------------------------------------------------------------------------- tables


def _num(value: float | None, fmt: str = "{:.1f}") -> str:
    return "-" if value is None else fmt.format(value)


def results_table(results: Results, *, title: str | None = None) -> Table:
    """The per-robot results as a rich table, with the run's figures as its caption."""
    table = Table(title=title if title is not None else results.title)
    for col in ("robot", "priority", "entered", "arrived", "distance", "waiting", "status"):
        table.add_column(col, justify="left" if col in ("robot", "status") else "right")
    styles = {"arrived": "green", "removed": "yellow", "not_arrived": "red", "never_entered": "dim"}
    for r in results.robots:
        table.add_row(
            r.name,
            str(r.priority),
            _num(r.entered),
            _num(r.arrived),
            _num(r.distance, "{:.0f}"),
            _num(r.waiting),
            f"[{styles[r.status]}]{r.status.replace('_', ' ')}[/]",
        )
    verdict = "verified" if results.verified else f"{len(results.violations)} violation(s)"
    table.caption = (
        f"{results.planner}: {results.status}; makespan {_num(results.makespan)} s; "
        f"sum of arrival times {_num(results.sum_of_arrival_times)} s; {verdict}"
    )
    return table


def violations_table(violations: Sequence[Violation], *, title: str = "violations") -> Table:
    """The checker's findings as a rich table (kind, subjects, first time, where, detail)."""
    table = Table(title=title)
    for col in ("kind", "subjects", "time", "where", "detail"):
        table.add_column(col, justify="right" if col == "time" else "left")
    for v in violations:
        table.add_row(
            v.kind,
            ", ".join(v.subjects),
            f"{v.time:.3f}",
            f"({v.where[0]:.1f}, {v.where[1]:.1f})",
            v.detail,
        )
    return table


__all__ = [
    "FORMAT",
    "ROBOT_STATUSES",
    "Results",
    "RobotResult",
    "compute_results",
    "results_table",
    "robot_result",
    "run_status",
    "violations_table",
]
