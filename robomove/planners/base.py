"""The one small interface every planner implements, the seed method's reproduction included.

The simulator (robomove.simulate) owns the clock and the events. At time 0 and at every event
it builds a `Problem`: a snapshot of the world at that moment, and asks the planner for each
present robot's motion from then on. A robot in the middle of a move finishes it: its
`RobotState` says where it will be (`position`) and when (`ready`), and the planner's track for
it starts there. The simulator splices the answer into the Trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt

from robomove.model import Block, Point, Robot, Scenario, Wall
from robomove.progress import ProgressSink

Status = Literal["solved", "incomplete", "infeasible", "timeout"]


@dataclass(frozen=True)
class RobotState:
    """A present robot at the time of a problem: where it will be free to move, and when."""

    robot: Robot
    position: Point
    ready: float
    speed: float


@dataclass(frozen=True)
class Problem:
    """The world at `time`: what stands, who is present, and until when the run may go on.

    `robots` are in priority order (higher first, then declaration order). `walls` and
    `blocks` are those present now. `horizon` is the simulated time at which the run ends.
    `progress`, when given, receives the planner's progress events (robomove.progress).
    """

    scenario: Scenario
    time: float
    robots: tuple[RobotState, ...]
    walls: tuple[Wall, ...]
    blocks: tuple[Block, ...]
    horizon: float
    # where the planner tells its progress (robomove.progress); None: nobody listens
    progress: ProgressSink | None = field(default=None, compare=False, repr=False)


@dataclass
class PlanResult:
    """A planner's answer: for each robot of the problem its breakpoints from its `ready` on.

    ``tracks[name] = (times, xy)`` with ``times[0] == ready`` and ``xy[0] == position``. A robot
    missing from `tracks` stays where it is. `unplanned` names the robots the planner could not
    bring to their goals; `status` is the honest outcome; `stats` carries planner figures
    (for example ``{"path": "prioritized"}`` or ``{"sum_of_costs": 412}``).
    """

    status: Status
    tracks: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]
    unplanned: tuple[str, ...] = ()
    message: str = ""
    stats: dict[str, float | int | str] = field(default_factory=dict)


class Planner(Protocol):
    """What the simulator calls. `deadline` is a `time.monotonic()` value."""

    name: str

    def plan(
        self, problem: Problem, *, deadline: float, rng: np.random.Generator
    ) -> PlanResult: ...
