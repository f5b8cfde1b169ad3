"""What the result box and the terminal panel say about a run at any time.

A `RunSummary` is built once from the run's `robomove.results.Results` (who arrived, when,
and with which final status: the views never work that out again) and the trajectory (who
is moving at a given moment). `standing(t)` counts the robots arrived, moving, waiting and
not yet arrived at time `t`; `latest(t, k)` lists the last arrivals up to `t`; `slowest(k)`
the robots that arrive last or never. These few lines stay the same height whatever the
number of robots; the complete per-robot table lives in report.md and the results JSON.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.model import Scenario
from robomove.render.tracks import TrackTable
from robomove.results import Results
from robomove.trajectory import Track, Trajectory


@dataclass(frozen=True)
class Arrival:
    """One robot as the views show it: name, priority, arrival (None: never), final status.

    `index` is the robot's position in declaration order (it picks the robot's colour).
    """

    name: str
    priority: int
    arrived: float | None
    status: str
    index: int

    @property
    def flagged(self) -> bool:
        """True when the run ends with this robot present and off its goal."""
        return self.status == "not_arrived"


@dataclass(frozen=True)
class Standing:
    """Counts at one moment: arrived by then, moving, waiting (present and still, not yet
    arrived), not arrived (everyone else, absent ones included); they sum to `total` except
    that moving and waiting are part of not arrived."""

    arrived: int
    moving: int
    waiting: int
    not_arrived: int
    total: int


def moving_at(track: Track, t: float) -> bool | None:
    """True moving, False still, None absent at time `t` (a piece moves when its ends differ).

    >>> tr = Track("a", [0.0, 2.0, 4.0], [[0.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
    >>> moving_at(tr, 1.0), moving_at(tr, 2.0), moving_at(tr, 5.0), moving_at(tr, -1.0)
    (True, False, False, None)
    """
    times = track.times
    if not len(times) or t < times[0] or (track.left is not None and t >= track.left):
        return None
    k = int(np.searchsorted(times, t, side="right"))
    if k >= len(times):
        return False
    return bool(np.any(track.xy[k] != track.xy[k - 1]))


class RunSummary:
    """The run's arrivals in declaration order plus the counting and ranking the views show."""

    def __init__(self, scenario: Scenario, trajectory: Trajectory, results: Results) -> None:
        rows = {r.name: r for r in results.robots}
        out: list[Arrival] = []
        for i, robot in enumerate(scenario.all_robots()):
            row = rows.get(robot.name)
            if row is None:
                out.append(Arrival(robot.name, robot.priority, None, "never_entered", i))
            else:
                out.append(Arrival(row.name, row.priority, row.arrived, row.status, i))
        self.arrivals: tuple[Arrival, ...] = tuple(out)
        self.trajectory = trajectory
        self.end_time = trajectory.end_time
        done = [a for a in out if a.arrived is not None]
        done.sort(key=lambda a: (a.arrived, a.index))
        self._by_arrival: tuple[Arrival, ...] = tuple(done)
        self._arrival_times: npt.NDArray[np.float64] = np.array(
            [a.arrived for a in done], dtype=np.float64
        )
        never = [a for a in out if a.arrived is None and a.status != "removed"]
        self._slowest: tuple[Arrival, ...] = tuple(never) + tuple(reversed(done))
        self.tracks = TrackTable(trajectory, [a.name for a in out])
        self._arrival_or_inf = np.array(
            [np.inf if a.arrived is None else a.arrived for a in out], dtype=np.float64
        )

    @property
    def total(self) -> int:
        return len(self.arrivals)

    def arrived_by(self, t: float) -> int:
        """How many robots have arrived at time `t` (an arrival at exactly `t` counts)."""
        return int(np.searchsorted(self._arrival_times, t, side="right"))

    def standing(self, t: float) -> Standing:
        """The counts at time `t`."""
        arrived = self.arrived_by(t)
        pos = self.tracks.at(t)
        travelling = pos.present & (self._arrival_or_inf > t)
        moving = int(np.count_nonzero(travelling & pos.moving))
        waiting = int(np.count_nonzero(travelling & ~pos.moving))
        return Standing(arrived, moving, waiting, self.total - arrived, self.total)

    def arrived_until(self, t: float) -> tuple[Arrival, ...]:
        """Every arrival up to time `t`, in order of arrival."""
        return self._by_arrival[: self.arrived_by(t)]

    def latest(self, t: float, k: int) -> tuple[Arrival, ...]:
        """The last `k` arrivals up to time `t`, most recent first."""
        n = self.arrived_by(t)
        return tuple(reversed(self._by_arrival[max(0, n - k) : n]))

    def slowest(self, k: int) -> tuple[Arrival, ...]:
        """The `k` robots that arrive last: those that never arrive first, then the latest."""
        return self._slowest[:k]

    def find(self, name: str) -> Arrival | None:
        """The robot named `name`, if there is one."""
        for a in self.arrivals:
            if a.name == name:
                return a
        return None
