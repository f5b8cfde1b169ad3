"""The scenario model: immutable data that every other part of robomove reads.

Coordinates are pixels with the origin at the top-left and y growing downward. A robot is an
axis-aligned square of side ``robot_size`` whose position is its top-left corner: at (x, y)
it covers [x, x+S] x [y, y+S].

Source positions (``Span``) ride along for diagnostics but never take part in equality, so
``parse(format(s)) == s`` compares meaning, not layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

REL_TOL = 1e-9
"""Relative slack: of the robot size for overlaps and positions, of the run for times, of the
allowed step for speed. The checker (robomove.verify) and validation share it."""


def overlap_tolerance(size: float) -> float:
    """Depth below which an overlap counts as touching: ``1e-9`` of the robot size (of 1 px
    for robots smaller than a pixel). The checker and validation use this one rule.

    >>> overlap_tolerance(20.0)
    2e-08
    >>> overlap_tolerance(0.1)
    1e-09
    """
    return REL_TOL * max(size, 1.0)


Point = tuple[float, float]
Segment = tuple[Point, Point]

PLANNERS: tuple[str, ...] = ("paper", "prioritized", "lacam", "hybrid")
DEFAULT_ROBOT_SIZE = 20.0
DEFAULT_SPEED = 20.0
DEFAULT_PLANNER = "hybrid"
MOTIONS: tuple[str, ...] = ("any-angle", "grid")
DEFAULT_MOTION = "any-angle"


@dataclass(frozen=True)
class Span:
    """Where a statement or a part of it stands in the source (1-based, end exclusive)."""

    line: int
    column: int
    end_line: int
    end_column: int


@dataclass(frozen=True)
class Wall:
    """A boundary line: a straight segment or a polyline of several segments under one name."""

    name: str | None
    points: tuple[Point, ...]
    span: Span | None = field(default=None, compare=False, repr=False)

    def segments(self) -> tuple[Segment, ...]:
        """The straight segments of the polyline, in order."""
        return tuple(zip(self.points, self.points[1:], strict=False))


@dataclass(frozen=True)
class Block:
    """A solid axis-aligned rectangle: top-left corner and (width, height)."""

    name: str | None
    corner: Point
    size: tuple[float, float]
    span: Span | None = field(default=None, compare=False, repr=False)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the rectangle."""
        (x, y), (w, h) = self.corner, self.size
        return (x, y, x + w, y + h)


@dataclass(frozen=True)
class Robot:
    """A robot: its name, start and goal (top-left corners), priority and optional own speed."""

    name: str
    start: Point
    goal: Point
    priority: int = 0
    speed: float | None = None
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class AddRobot:
    robot: Robot


@dataclass(frozen=True)
class AddWall:
    wall: Wall


@dataclass(frozen=True)
class AddBlock:
    block: Block


@dataclass(frozen=True)
class RemoveRobot:
    name: str


@dataclass(frozen=True)
class RemoveObstacle:
    """``remove wall NAME`` (or ``remove block NAME``): removes the wall or block of that name."""

    name: str
    keyword: Literal["wall", "block"] = "wall"


Action = AddRobot | AddWall | AddBlock | RemoveRobot | RemoveObstacle


@dataclass(frozen=True)
class Event:
    """``at TIME action``: happens at `time` seconds."""

    time: float
    action: Action
    span: Span | None = field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Scenario:
    """One scenario. Optional settings are ``None`` when the file did not give them.

    `workspace` lists the polygon's vertices (closed implicitly). When the file used the
    ``workspace W x H`` form, `workspace_size` is (W, H) and `workspace` is that rectangle.
    `events` are stored in time order, events at the same time in file order.
    """

    workspace: tuple[Point, ...]
    walls: tuple[Wall, ...] = ()
    blocks: tuple[Block, ...] = ()
    robots: tuple[Robot, ...] = ()
    events: tuple[Event, ...] = ()
    title: str | None = None
    workspace_size: tuple[float, float] | None = None
    robot_size_setting: float | None = None
    speed_setting: float | None = None
    grid_setting: float | None = None
    planner_setting: str | None = None
    motion_setting: str | None = None
    source: str = field(default="<scenario>", compare=False, repr=False)

    @property
    def robot_size(self) -> float:
        size = self.robot_size_setting
        return size if size is not None else DEFAULT_ROBOT_SIZE

    @property
    def speed(self) -> float:
        return self.speed_setting if self.speed_setting is not None else DEFAULT_SPEED

    @property
    def grid(self) -> float:
        return self.grid_setting if self.grid_setting is not None else self.robot_size

    @property
    def planner(self) -> str:
        return self.planner_setting if self.planner_setting is not None else DEFAULT_PLANNER

    @property
    def motion(self) -> str:
        """``any-angle`` (straight moves at any angle where clear) or ``grid`` (the lattice's
        4-connected moves); robomove.planners.get_planner applies it to lattice planners."""
        return self.motion_setting if self.motion_setting is not None else DEFAULT_MOTION

    def speed_of(self, robot: Robot) -> float:
        """The robot's own speed, or the scenario's default speed."""
        return robot.speed if robot.speed is not None else self.speed

    def all_robots(self) -> tuple[Robot, ...]:
        """Declared robots, then robots added by events, in file order."""
        added = tuple(e.action.robot for e in self.events if isinstance(e.action, AddRobot))
        return self.robots + added

    def entry_time(self, name: str) -> float:
        """When the robot is due to appear: 0 for declared robots, else its event's time."""
        for e in self.events:
            if isinstance(e.action, AddRobot) and e.action.robot.name == name:
                return e.time
        return 0.0

    def priority_order(self) -> tuple[Robot, ...]:
        """All robots, higher priority first; equal priorities keep declaration order."""
        robots = self.all_robots()
        return tuple(sorted(robots, key=lambda r: -r.priority))

    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) bounding box of the workspace polygon."""
        xs = [p[0] for p in self.workspace]
        ys = [p[1] for p in self.workspace]
        return (min(xs), min(ys), max(xs), max(ys))
