"""Every semantic check of the `.rmv` language, reported all at once.

:func:`check` returns one :class:`~robomove.errors.Diagnostic` per problem (file, line,
column, the source line, the width of the caret and a hint); :func:`validate` raises them
together as one :class:`~robomove.errors.ScenarioError`. A Scenario built in code (without a
source) is checked the same way; its diagnostics then point at line 0.

"Present at that time" (docs/language.md): a declared wall or block is present from time 0, one
added by an event from its time; either stays until the first event that removes it (a wall
removed at T is gone at T). A declared robot is present from 0, an added robot from its time,
until removed. A robot's start and goal are checked against the walls and blocks present when
the robot enters; two robots whose presence intervals overlap must not have overlapping start
squares, nor overlapping goal squares.

Touching is allowed, and the comparisons use the checker's rounding rule
(:func:`robomove.model.overlap_tolerance`): a square is shrunk by that depth on every side
before it is tested, so an overlap shallower than ``1e-9`` of the robot size (a robot of
0.1 at 0.2 in a 0.3-wide workspace: 0.2 + 0.1 rounds to 0.30000000000000004) is touching.

:func:`resource_problems` refuses, before any work starts, a scenario whose lattice, distance
tables or times would exceed the limits of :mod:`robomove.limits`; the estimates are
arithmetic on the workspace and settings, nothing is built.

The geometric checks must stay fast on files of 10,000 statements, so squares and obstacles
meet through a uniform grid of buckets (a few dictionary look-ups per square), obstacles that
span many buckets are tested with the vectorised functions of :mod:`robomove.geometry`, and the
exact scalar predicates only run on the few candidate pairs that share a bucket.
"""

from __future__ import annotations

import difflib
import math
import unicodedata
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robomove import geometry, limits
from robomove.errors import Diagnostic, ScenarioError
from robomove.model import (
    MOTIONS,
    PLANNERS,
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Event,
    Point,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
    overlap_tolerance,
)

INF = math.inf
# The smallest robot: the checker's tolerance (1e-9 px at least) must stay far below it.
MIN_ROBOT_SIZE = 1e-6
# Planners that lay out a lattice and distance tables (the paper's method works in the plane).
LATTICE_PLANNERS = ("prioritized", "lacam", "hybrid")
# An obstacle whose bounding box covers more buckets than this is tested against every square
# with the vectorised predicates instead of being put in every bucket.
_MAX_BUCKETS = 64


class Located(Protocol):
    """Anything with a 1-based source position: a model Span or a lark Token."""

    @property
    def line(self) -> int: ...
    @property
    def column(self) -> int: ...
    @property
    def end_line(self) -> int: ...
    @property
    def end_column(self) -> int: ...


@dataclass(frozen=True)
class _Where:
    line: int
    column: int
    end_line: int
    end_column: int


_NOWHERE = _Where(0, 0, 0, 0)


@dataclass(frozen=True)
class Source:
    """Where the parts of a parsed file stand: the lines, and for each statement (keyed by
    its line) the positions of its named parts (``name``, ``start``, ``goal``, ``p0``, ...)."""

    file: str
    lines: tuple[str, ...] = ()
    parts: Mapping[int, Mapping[str, Located]] = field(default_factory=dict)
    settings: Mapping[str, Located] = field(default_factory=dict)


def diagnostic(
    message: str,
    where: Located,
    file: str,
    lines: tuple[str, ...] | list[str],
    hint: str | None = None,
) -> Diagnostic:
    """A Diagnostic at `where`, quoting its source line and sizing the caret to the part."""
    line = where.line
    text = lines[line - 1] if 0 < line <= len(lines) else ""
    if where.end_line == line:
        width = where.end_column - where.column
    else:
        width = len(text) - where.column + 1
    return Diagnostic(
        message=message,
        file=file,
        line=line,
        column=where.column,
        source_line=text,
        width=max(1, width),
        hint=hint,
    )


def num(x: float) -> str:
    """A number as the language writes it (no ``.0`` on integers)."""
    return str(int(x)) if x == int(x) else repr(x)


def pt(p: Point) -> str:
    return f"({num(p[0])},{num(p[1])})"


class _Reporter:
    """Collects diagnostics and resolves statement parts to positions."""

    def __init__(self, scenario: Scenario, source: Source | None) -> None:
        self.source = source or Source(scenario.source)
        self.diagnostics: list[Diagnostic] = []

    def where(self, span: Located | None, part: str | None = None) -> Located:
        if span is None:
            return _NOWHERE
        if part is not None:
            found = self.source.parts.get(span.line, {}).get(part)
            if found is not None:
                return found
        return span

    def between(self, span: Located | None, first: str, last: str) -> Located:
        """The positions from part `first` to part `last` of a statement."""
        a, b = self.where(span, first), self.where(span, last)
        if a is span or b is span:
            return a
        return _Where(a.line, a.column, b.end_line, b.end_column)

    def line_of(self, span: Located | None) -> str:
        return f" (line {span.line})" if span is not None and span.line > 0 else ""

    def add(self, message: str, where: Located, hint: str | None = None) -> None:
        self.diagnostics.append(
            diagnostic(message, where, self.source.file, self.source.lines, hint)
        )


def check(scenario: Scenario, source: Source | None = None) -> list[Diagnostic]:
    """Every semantic problem of `scenario`, in the order of the checks (not sorted)."""
    r = _Reporter(scenario, source)
    _check_settings(scenario, r)
    ws_ok = _check_workspace(scenario, r)
    _check_walls_and_blocks(scenario, r)
    _check_robots(scenario, r)
    _check_events(scenario, r)
    size_ok = scenario.robot_size >= MIN_ROBOT_SIZE
    if size_ok:
        starts, goals = _squares(scenario)
        _check_placements(scenario, r, ws_ok, starts + goals)
        _check_robot_overlaps(scenario, r, starts, goals)
    if size_ok and ws_ok and not r.diagnostics:
        r.diagnostics.extend(resource_problems(scenario, source))
    return r.diagnostics


def validate(scenario: Scenario, source: Source | None = None) -> Scenario:
    """Return `scenario` unchanged if it passes every check, else raise ScenarioError."""
    diags = check(scenario, source)
    if diags:
        diags.sort(key=lambda d: (d.line, d.column))
        raise ScenarioError(diags)
    return scenario


# ------------------------------------------------------------------------------- the checks


def _check_settings(s: Scenario, r: _Reporter) -> None:
    def at(key: str) -> Located:
        return r.source.settings.get(key, _NOWHERE)

    for key, value in (
        ("robot_size", s.robot_size_setting),
        ("speed", s.speed_setting),
        ("grid", s.grid_setting),
    ):
        if value is not None and value <= 0:
            r.add(f"'{key}' must be positive, not {num(value)}", at(key), None)
        elif key == "robot_size" and value is not None and value < MIN_ROBOT_SIZE:
            r.add(
                f"'robot_size' {num(value)} is too small",
                at(key),
                f"a robot is at least {num(MIN_ROBOT_SIZE)} px (the checker's rounding "
                "tolerance must stay far below its size)",
            )
    if (
        s.grid_setting is not None
        and s.grid_setting > 0
        and s.robot_size > 0
        and s.grid_setting < s.robot_size
    ):
        r.add(
            f"'grid' ({num(s.grid_setting)}) is below the robot size ({num(s.robot_size)})",
            at("grid"),
            "the lattice pitch must be at least robot_size, so that robots on neighbouring "
            "lattice points do not overlap",
        )
    if s.title is not None and any(
        ch != "\t" and unicodedata.category(ch) == "Cc" for ch in s.title
    ):
        r.add("the title holds a control character", at("title"), "a title is plain text")
    if s.planner_setting is not None and s.planner_setting not in PLANNERS:
        close = difflib.get_close_matches(s.planner_setting, PLANNERS, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        r.add(
            f"unknown planner '{s.planner_setting}'",
            at("planner"),
            hint + "the planners are: " + ", ".join(PLANNERS),
        )
    if s.motion_setting is not None and s.motion_setting not in MOTIONS:
        near = difflib.get_close_matches(s.motion_setting, MOTIONS, n=1, cutoff=0.3)
        r.add(
            f"unknown motion model '{s.motion_setting}'",
            at("motion"),
            (f"did you mean '{near[0]}'? " if near else "")
            + "the motion models are: "
            + ", ".join(MOTIONS),
        )


def _check_workspace(s: Scenario, r: _Reporter) -> bool:
    """Check the polygon; return whether it is usable for the inside-workspace checks."""
    if not s.workspace:
        return False  # reported by the parser (no workspace statement)
    where = r.source.settings.get("workspace", _NOWHERE)
    if s.workspace_size is not None:
        w, h = s.workspace_size
        if w <= 0 or h <= 0:
            r.add(
                f"the workspace size must be positive, not {num(w)} x {num(h)}",
                where,
                "for example: workspace 640 x 480",
            )
            return False
        return True
    poly = s.workspace
    if len(poly) < 3:
        r.add(
            f"the workspace polygon has {len(poly)} vertices; it needs at least 3",
            where,
            "list the corners in order, for example: workspace (0,0) (640,0) (640,480) (0,480)",
        )
        return False
    if geometry.polygon_signed_area(poly) == 0 and _collinear(poly):
        r.add(
            "the workspace polygon has zero area",
            where,
            "its vertices must not all lie on one line",
        )
        return False
    if not geometry.polygon_is_simple(poly):
        r.add(
            "the workspace polygon crosses itself (or repeats a vertex)",
            where,
            "list the corners in order around the boundary, each once; the polygon is closed "
            "implicitly",
        )
        return False
    return True


def _collinear(points: tuple[Point, ...]) -> bool:
    """Whether all the points lie on one line (or coincide)."""
    a = points[0]
    b = next((p for p in points if p != a), None)
    if b is None:
        return True
    return all((b[0] - a[0]) * (p[1] - a[1]) == (b[1] - a[1]) * (p[0] - a[0]) for p in points)


def _named_obstacles(s: Scenario) -> list[tuple[Wall | Block, Event | None]]:
    out: list[tuple[Wall | Block, Event | None]] = [(w, None) for w in s.walls]
    out.extend((b, None) for b in s.blocks)
    out.sort(key=lambda item: item[0].span.line if item[0].span is not None else 0)
    for e in s.events:
        if isinstance(e.action, AddWall):
            out.append((e.action.wall, e))
        elif isinstance(e.action, AddBlock):
            out.append((e.action.block, e))
    return out


def _check_walls_and_blocks(s: Scenario, r: _Reporter) -> None:
    seen: dict[str, Wall | Block] = {}
    for obstacle, _event in _named_obstacles(s):
        kind = "wall" if isinstance(obstacle, Wall) else "block"
        if obstacle.name is not None:
            first = seen.get(obstacle.name)
            if first is not None:
                r.add(
                    f"the name '{obstacle.name}' is already used by a "
                    f"{'wall' if isinstance(first, Wall) else 'block'}{r.line_of(first.span)}",
                    r.where(obstacle.span, "name"),
                    "walls and blocks share one set of names; pick another name",
                )
            else:
                seen[obstacle.name] = obstacle
        if isinstance(obstacle, Wall):
            if len(obstacle.points) < 2:
                r.add("a wall needs at least two points", r.where(obstacle.span), None)
            for i, (a, b) in enumerate(obstacle.segments()):
                if a == b:
                    r.add(
                        f"this {kind} segment has zero length: it starts and ends at {pt(a)}",
                        r.between(obstacle.span, f"p{i}", f"p{i + 1}"),
                        "give the two ends of the segment different points",
                    )
        else:
            w, h = obstacle.size
            if w <= 0 or h <= 0:
                r.add(
                    f"a block's size must be positive, not {num(w)} x {num(h)}",
                    r.where(obstacle.span, "size"),
                    "a block is its top-left corner and then W x H, for example (200,200) 80 x 40",
                )


def _check_robots(s: Scenario, r: _Reporter) -> None:
    seen: dict[str, Robot] = {}
    for robot in s.all_robots():
        first = seen.get(robot.name)
        if first is not None:
            r.add(
                f"the robot name '{robot.name}' is already used{r.line_of(first.span)}",
                r.where(robot.span, "name"),
                "every robot needs its own name",
            )
        else:
            seen[robot.name] = robot
        if robot.speed is not None and robot.speed <= 0:
            r.add(
                f"a robot's speed must be positive, not {num(robot.speed)}",
                r.where(robot.span, "speed"),
                None,
            )


def _check_events(s: Scenario, r: _Reporter) -> None:
    # Presence, replayed in event order (time, then file order).
    robots: dict[str, str] = {rb.name: "present" for rb in s.robots}
    declared: list[Wall | Block] = [*s.walls, *s.blocks]
    obstacles: dict[str, str] = {o.name: "present" for o in declared if o.name is not None}
    added_later_robot = {e.action.robot.name: e for e in s.events if isinstance(e.action, AddRobot)}
    added_later_obstacle: dict[str, Event] = {}
    for e in s.events:
        if isinstance(e.action, AddWall) and e.action.wall.name is not None:
            added_later_obstacle.setdefault(e.action.wall.name, e)
        elif isinstance(e.action, AddBlock) and e.action.block.name is not None:
            added_later_obstacle.setdefault(e.action.block.name, e)
    for e in s.events:
        if e.time < 0:
            r.add(
                f"an event time must be 0 or later, not {num(e.time)}",
                r.where(e.span, "time"),
                "times count seconds from the start of the scenario",
            )
        a = e.action
        if isinstance(a, AddRobot):
            robots.setdefault(a.robot.name, "present")
        elif isinstance(a, AddWall) and a.wall.name is not None:
            obstacles.setdefault(a.wall.name, "present")
        elif isinstance(a, AddBlock) and a.block.name is not None:
            obstacles.setdefault(a.block.name, "present")
        elif isinstance(a, RemoveRobot):
            _check_removal(r, e, a.name, "robot", robots, added_later_robot)
        elif isinstance(a, RemoveObstacle):
            _check_removal(r, e, a.name, a.keyword, obstacles, added_later_obstacle)


def _check_removal(
    r: _Reporter,
    e: Event,
    name: str,
    kind: str,
    state: dict[str, str],
    added: Mapping[str, Event],
) -> None:
    where = r.where(e.span, "name")
    status = state.get(name)
    if status == "present":
        state[name] = "removed"
        return
    if status == "removed":
        r.add(f"the {kind} '{name}' is already removed by then", where, None)
        return
    later = added.get(name)
    if later is not None:
        r.add(
            f"the {kind} '{name}' is only added at {num(later.time)}{r.line_of(later.span)}, "
            "after this event",
            where,
            "an event can only remove what was declared or added before it",
        )
        return
    names = [n for n in state]
    close = difflib.get_close_matches(name, names, n=1)
    what = "wall or block" if kind in ("wall", "block") else "robot"
    hint = f"did you mean '{close[0]}'?" if close else None
    r.add(f"no {what} is named '{name}'", where, hint)


# --------------------------------------------------------------------------- the geometry


@dataclass
class _Obstacle:
    """A wall segment or a block, with the interval [added, removed) when it is present."""

    label: str  # "wall w1 (line 4)"
    added: float
    removed: float
    segment: tuple[float, float, float, float] | None = None
    rect: tuple[float, float, float, float] | None = None

    def bbox(self) -> tuple[float, float, float, float]:
        if self.segment is not None:
            ax, ay, bx, by = self.segment
            return (min(ax, bx), min(ay, by), max(ax, bx), max(ay, by))
        assert self.rect is not None
        return self.rect

    def meets(self, p: Point, size: float) -> bool:
        if self.segment is not None:
            ax, ay, bx, by = self.segment
            return geometry.square_meets_segment(p, size, (ax, ay), (bx, by))
        assert self.rect is not None
        return geometry.square_meets_rect(p, size, self.rect)


def _label(kind: str, name: str | None, span: Located | None) -> str:
    named = f"{kind} '{name}'" if name is not None else f"a {kind}"
    return named + (f" (line {span.line})" if span is not None and span.line > 0 else "")


def _obstacles(s: Scenario) -> list[_Obstacle]:
    """Every wall segment and block with its presence interval."""
    removed_at: dict[str, list[float]] = defaultdict(list)
    for e in s.events:
        if isinstance(e.action, RemoveObstacle):
            removed_at[e.action.name].append(e.time)

    def until(name: str | None, since: float) -> float:
        if name is None:
            return INF
        return min((t for t in removed_at.get(name, ()) if t >= since), default=INF)

    out: list[_Obstacle] = []

    def add(item: Wall | Block, since: float) -> None:
        end = until(item.name, since)
        if isinstance(item, Wall):
            label = _label("wall", item.name, item.span)
            for (ax, ay), (bx, by) in item.segments():
                out.append(_Obstacle(label, since, end, segment=(ax, ay, bx, by)))
        else:
            x0, y0, x1, y1 = item.bounds
            if x1 > x0 and y1 > y0:
                out.append(
                    _Obstacle(_label("block", item.name, item.span), since, end, rect=item.bounds)
                )

    for w in s.walls:
        add(w, 0.0)
    for b in s.blocks:
        add(b, 0.0)
    for e in s.events:
        if isinstance(e.action, AddWall):
            add(e.action.wall, e.time)
        elif isinstance(e.action, AddBlock):
            add(e.action.block, e.time)
    return out


@dataclass
class _Square:
    """A start or goal square of a robot, with the robot's presence interval."""

    robot: Robot
    which: str  # "start" or "goal"
    p: Point
    entered: float
    left: float


def _squares(s: Scenario) -> tuple[list[_Square], list[_Square]]:
    """(start squares, goal squares) of every robot, declared robots first."""
    removed_at: dict[str, list[float]] = defaultdict(list)
    for e in s.events:
        if isinstance(e.action, RemoveRobot):
            removed_at[e.action.name].append(e.time)
    entries: list[tuple[Robot, float]] = [(rb, 0.0) for rb in s.robots]
    entries.extend((e.action.robot, e.time) for e in s.events if isinstance(e.action, AddRobot))
    starts: list[_Square] = []
    goals: list[_Square] = []
    for rb, t in entries:
        end = min((x for x in removed_at.get(rb.name, ()) if x >= t), default=INF)
        # A robot may leave its start at once: its start square is held beyond the moment of
        # entry only by a robot whose goal is its start (it never moves away).
        starts.append(_Square(rb, "start", rb.start, t, end if rb.start == rb.goal else t))
        goals.append(_Square(rb, "goal", rb.goal, t, end))
    return starts, goals


def _together(a: _Square, b: _Square) -> bool:
    """Whether both squares are held at one moment: both robots enter at the same moment, or
    the intervals [entered, left) meet.

    >>> robot = Robot("r", (0.0, 0.0), (0.0, 0.0))
    >>> _together(_Square(robot, "start", (0, 0), 0, 0), _Square(robot, "start", (0, 0), 0, 0))
    True
    >>> _together(_Square(robot, "start", (0, 0), 0, 0), _Square(robot, "start", (0, 0), 2, 2))
    False
    >>> _together(_Square(robot, "goal", (0, 0), 0, 5), _Square(robot, "goal", (0, 0), 5, 9))
    False
    """
    return a.entered == b.entered or (a.entered < b.left and b.entered < a.left)


def _cells(lo: float, hi: float, cell: float) -> range:
    return range(math.floor(lo / cell), math.floor(hi / cell) + 1)


def _check_placements(
    s: Scenario, r: _Reporter, workspace_ok: bool, squares: list[_Square]
) -> None:
    """Start and goal squares inside the workspace and clear of walls and blocks."""
    size = s.robot_size
    if not squares:
        return
    hint_wall = (
        f"a robot at (x,y) covers the square [x, x+{num(size)}] x [y, y+{num(size)}]; a wall "
        "may touch its edges but not cross it"
    )
    # squares shrunk by the checker's tolerance: shallower overlaps are touching
    eps = overlap_tolerance(size)
    inner = size - 2 * eps
    if workspace_ok:
        pts = np.array([sq.p for sq in squares], dtype=np.float64) + eps
        inside = geometry.squares_in_polygon(pts, inner, s.workspace)
        for sq, ok in zip(squares, inside.tolist(), strict=True):
            if not ok:
                r.add(
                    f"the {sq.which} square of robot '{sq.robot.name}' at {pt(sq.p)} is not "
                    "inside the workspace",
                    r.where(sq.robot.span, sq.which),
                    f"a robot at (x,y) covers [x, x+{num(size)}] x [y, y+{num(size)}]; the "
                    "whole square must lie in the workspace (its edges may touch the boundary)",
                )
    obstacles = _obstacles(s)
    if not obstacles:
        return
    x0, y0, x1, y1 = s.bounds() if s.workspace else (0.0, 0.0, size, size)
    extent = max(x1 - x0, y1 - y0, size)
    cell = max(size, extent / 256)
    buckets: dict[tuple[int, int], list[int]] = defaultdict(list)
    big: list[int] = []
    for i, ob in enumerate(obstacles):
        bx0, by0, bx1, by1 = ob.bbox()
        xs, ys = _cells(bx0, bx1, cell), _cells(by0, by1, cell)
        if len(xs) * len(ys) > _MAX_BUCKETS:
            big.append(i)
            continue
        for cx in xs:
            for cy in ys:
                buckets[(cx, cy)].append(i)
    boxes = [ob.bbox() for ob in obstacles]
    hits: dict[int, int] = {}  # square index -> first obstacle it meets
    floor = math.floor
    # Only squares with an obstacle in one of their (at most four) buckets need a closer look;
    # find them with numpy (bucket keys as complex numbers: exact for these integers).
    pts = np.array([sq.p for sq in squares], dtype=np.float64)
    occupied = np.array([complex(cx, cy) for cx, cy in buckets], dtype=np.complex128)
    fx = (np.floor(pts[:, 0] / cell), np.floor((pts[:, 0] + size) / cell))
    fy = (np.floor(pts[:, 1] / cell), np.floor((pts[:, 1] + size) / cell))
    near = np.zeros(len(squares), dtype=np.bool_)
    for kx in fx:
        for ky in fy:
            near |= np.isin(kx + 1j * ky, occupied)
    for k in np.flatnonzero(near).tolist():
        sq = squares[k]
        x, y = sq.p
        x1, y1 = x + size, y + size
        # cell >= size, so a square spans at most two buckets along each axis
        cxs = {floor(x / cell), floor(x1 / cell)}
        cys = {floor(y / cell), floor(y1 / cell)}
        found: set[int] = set()
        for cx in cxs:
            for cy in cys:
                b = buckets.get((cx, cy))
                if b:
                    found.update(b)
        for i in sorted(found):
            bx0, by0, bx1, by1 = boxes[i]
            if bx0 >= x1 or bx1 <= x or by0 >= y1 or by1 <= y:
                continue  # the bounding boxes at most touch: no wall crosses the interior
            ob = obstacles[i]
            if ob.added <= sq.entered < ob.removed and ob.meets((x + eps, y + eps), inner):
                hits[k] = i
                break
    if big:
        pts = np.array([sq.p for sq in squares], dtype=np.float64) + eps
        entered = np.array([sq.entered for sq in squares], dtype=np.float64)
        for i in big:
            ob = obstacles[i]
            if ob.segment is not None:
                meets = geometry.squares_meet_segments(pts, inner, np.array([ob.segment]))
            else:
                meets = geometry.squares_meet_rects(pts, inner, np.array([ob.rect]))
            meets &= (ob.added <= entered) & (entered < ob.removed)
            for k in np.flatnonzero(meets).tolist():
                if k not in hits or hits[k] > i:
                    hits[k] = i
    for k in sorted(hits):
        sq, ob = squares[k], obstacles[hits[k]]
        when = "" if sq.entered == 0 else f" when it enters at {num(sq.entered)}"
        r.add(
            f"the {sq.which} square of robot '{sq.robot.name}' at {pt(sq.p)} meets {ob.label}"
            f"{when}",
            r.where(sq.robot.span, sq.which),
            hint_wall,
        )


def _first_overlaps(squares: list[_Square], size: float) -> dict[int, int]:
    """For each square, the first earlier square (lower index) that overlaps it with positive
    area while both are held (`_together`); squares with no such partner are left out.

    Buckets of side `size`: overlapping squares sit in the same or neighbouring buckets, so
    each square looks at nine buckets of earlier squares and stops at its first partner (a
    file with all robots on one spot costs O(n), not O(n^2) reports).
    """
    found: dict[int, int] = {}
    bound = size - overlap_tolerance(size)  # deeper than the tolerance: an overlap
    pts = np.array([sq.p for sq in squares], dtype=np.float64).reshape(-1, 2)
    if np.all(np.mod(pts, size) == 0):
        # Fast path: on the lattice of pitch `size`, squares overlap only when they coincide.
        by_position: dict[Point, list[int]] = {}
        for j, b in enumerate(squares):
            earlier = by_position.setdefault(b.p, [])
            for i in earlier:
                a = squares[i]
                if _together(a, b):
                    found[j] = i
                    break
            earlier.append(j)
        return found
    buckets: dict[tuple[int, int], list[int]] = defaultdict(list)
    floor = math.floor
    for j, b in enumerate(squares):
        bx, by = b.p
        cx, cy = floor(bx / size), floor(by / size)
        best: int | None = None
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for i in buckets.get((cx + dx, cy + dy), ()):
                    if best is not None and i >= best:
                        break
                    a = squares[i]
                    ax, ay = a.p
                    if abs(ax - bx) < bound and abs(ay - by) < bound and _together(a, b):
                        best = i
                        break
        if best is not None:
            found[j] = best
        buckets[(cx, cy)].append(j)
    return found


def _check_robot_overlaps(
    s: Scenario, r: _Reporter, starts: list[_Square], goals: list[_Square]
) -> None:
    size = s.robot_size
    for squares in (starts, goals):
        for j, i in sorted(_first_overlaps(squares, size).items()):
            a, b = squares[i], squares[j]
            r.add(
                f"the {b.which} square of robot '{b.robot.name}' at {pt(b.p)} overlaps the "
                f"{a.which} of robot '{a.robot.name}' at {pt(a.p)}{r.line_of(a.robot.span)}",
                r.where(b.robot.span, b.which),
                f"robots are {num(size)} x {num(size)} squares; robots that enter at the same "
                "moment need start squares that do not overlap, and robots present together "
                "need goal squares that do not overlap (a robot added later whose start is "
                "taken waits until it is clear)",
            )


# --------------------------------------------------------------------------- resources


def lattice_extent(scenario: Scenario) -> tuple[float, float]:
    """(columns, rows) of the lattice a lattice planner would lay out, from the workspace's
    bounding box, the pitch and the robot size alone (as floats: nothing is built, and a
    billion-pixel workspace does not overflow).

    >>> s = Scenario(workspace=((0, 0), (1_000_000, 0), (1_000_000, 1_000_000), (0, 1_000_000)))
    >>> lattice_extent(s)
    (50000.0, 50000.0)
    """
    x0, y0, x1, y1 = scenario.bounds()
    pitch, size = scenario.grid, scenario.robot_size
    cols = max(0.0, math.floor((x1 - size) / pitch) - math.ceil(x0 / pitch) + 1.0)
    rows = max(0.0, math.floor((y1 - size) / pitch) - math.ceil(y0 / pitch) + 1.0)
    return float(cols), float(rows)


def resource_problems(
    scenario: Scenario, source: Source | None = None, *, planner: str | None = None
) -> list[Diagnostic]:
    """The limits of :mod:`robomove.limits` this scenario would exceed under `planner` (the
    scenario's own by default): the lattice's size, the distance tables (robots x lattice
    cells) and the time a robot needs to cross the workspace. Arithmetic only: it answers at
    once for any size."""
    r = _Reporter(scenario, source)
    if not scenario.workspace:
        return []
    _check_lattice(scenario, r, planner=planner, robots=len(scenario.all_robots()))
    _check_times(scenario, r)
    return r.diagnostics


def lattice_problems(
    scenario: Scenario, source: Source | None = None, *, robots: int, planner: str | None = None
) -> list[Diagnostic]:
    """The lattice and distance-table limits for `robots` robots on the scenario's workspace
    and settings (the robots themselves need not be parsed yet: the parser asks this first on
    a big file, so that it is refused at once)."""
    r = _Reporter(scenario, source)
    if scenario.workspace:
        _check_lattice(scenario, r, planner=planner, robots=robots)
    return r.diagnostics


def _check_lattice(s: Scenario, r: _Reporter, *, planner: str | None, robots: int) -> None:
    scenario = s
    ws_at = r.source.settings.get("workspace", _NOWHERE)
    grid_at = r.source.settings.get("grid", ws_at)
    chosen = planner or scenario.planner
    if chosen in LATTICE_PLANNERS and scenario.grid > 0 and scenario.robot_size > 0:
        cols, rows = lattice_extent(scenario)
        nodes = cols * rows
        most = limits.max_lattice_nodes()
        if nodes > most:
            r.add(
                f"the lattice would have {nodes:.2g} nodes ({cols:.0f} x {rows:.0f}), more "
                f"than the limit of {most:.2g}",
                grid_at,
                "raise `grid` or shrink the workspace (or set ROBOMOVE_MAX_LATTICE_NODES)",
            )
        elif robots * nodes > limits.max_distance_entries():
            r.add(
                f"the distance tables would have {robots * nodes:.2g} entries ({robots} robots "
                f"x {nodes:.2g} lattice nodes), more than the limit of "
                f"{limits.max_distance_entries():.2g}",
                grid_at,
                "use fewer robots, raise `grid` or shrink the workspace (or set "
                "ROBOMOVE_MAX_DISTANCE_ENTRIES)",
            )


def _check_times(s: Scenario, r: _Reporter) -> None:
    """Each robot must cross the workspace's box within the time limit, and events fall in it."""
    x0, y0, x1, y1 = s.bounds()
    span = (x1 - x0) + (y1 - y0)
    most = limits.max_time()
    slowest: Robot | None = None
    for robot in s.all_robots():
        speed = s.speed_of(robot)
        if speed > 0 and span / speed > most:
            slowest = robot
            break
    if slowest is not None:
        speed = s.speed_of(slowest)
        own = slowest.speed is not None
        where = (
            r.where(slowest.span, "speed")
            if own
            else r.source.settings.get("speed", r.where(slowest.span))
        )
        r.add(
            f"at {num(speed)} px/s robot '{slowest.name}' needs {span / speed:.2g} s to cross the "
            f"workspace, more than the time limit of {most:.2g} s",
            where,
            "raise the speed or shrink the workspace (or set ROBOMOVE_MAX_TIME)",
        )
    for e in s.events:
        if e.time > most:
            r.add(
                f"this event at {num(e.time)} s is after the time limit of {most:.2g} s",
                r.where(e.span, "time"),
                "set ROBOMOVE_MAX_TIME to allow later events",
            )
            break
