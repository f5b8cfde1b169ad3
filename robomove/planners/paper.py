"""The seed method, reproduced faithfully: section III of "Motion of Robots in a Non Rectangular
Workspace".

Every robot walks a straight line towards its current target in steps: X_inc = S (the robot
size, 20 px in the paper) towards the target in x and Y_inc = (Y_f - Y_i) / L_move in y with
L_move = (X_f - X_i) / S; a step that would pass the target ends on it. Before each step the DC
(Detect Collision) check compares the new square with the other robots' positions by two
corners only, with inclusive bounds; on a collision the robot stays where it is. When the
straight path to the target meets a boundary line, a waypoint next to the line's end is set by
the paper's four offset rules and the robot heads for it, then again for its destination.
Robots are considered in priority order; each step takes S / speed seconds.

docs/paper.md lists, rule by rule, how this follows the paper and every reading chosen where
the paper is silent or breaks (steep lines, waypoints outside the workspace, blocks, walls at
other angles, deadlocks). The two-corner DC check can miss overlaps on purpose: it is the
paper's check; the independent checker (robomove.verify) reports what it lets through.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robomove import geometry
from robomove.model import Point
from robomove.planners.base import PlanResult, Problem, Status

EPS = 1e-9
MAX_NESTED_WAYPOINTS = 16
"""How many waypoints one leg may stack when the way to a waypoint meets another line."""

_BISECT_STEPS = 40


# --------------------------------------------------------------------------- the formulas


def paper_step(pos: Point, target: Point, size: float) -> Point:
    """Where one step of section III takes a robot at `pos` heading for `target`.

    X_inc = S towards the target in x, L_move = |X_f - X_i| / S, Y_inc = |Y_f - Y_i| / L_move
    in the direction of the target in y (forward/backward x upward/downward are the paper's
    four directions, so the signs come from the direction). A step that would pass the target
    ends on it. When the line is steeper than 45 degrees (and when X_f == X_i, where L_move is
    0) the roles of x and y swap: S in y, the proportional increment in x. Either way every
    step moves at most S along each axis, so with speed measured per axis it takes S / speed.

    >>> paper_step((0, 0), (100, 40), 20)
    (20.0, 8.0)
    >>> paper_step((100, 100), (0, 60), 20)
    (80.0, 92.0)
    >>> paper_step((90, 36), (100, 40), 20)   # would pass the target: ends on it
    (100.0, 40.0)
    >>> paper_step((0, 0), (0, 60), 20)       # X_f == X_i: 20 px along y
    (0.0, 20.0)
    """
    x, y = float(pos[0]), float(pos[1])
    tx, ty = float(target[0]), float(target[1])
    dx, dy = tx - x, ty - y
    if abs(dx) >= abs(dy):
        if abs(dx) <= size:
            return (tx, ty)
        l_move = abs(dx) / size
        return (x + math.copysign(size, dx), y + dy / l_move)
    if abs(dy) <= size:
        return (tx, ty)
    l_move = abs(dy) / size
    return (x + dx / l_move, y + math.copysign(size, dy))


def dc_collision(new: Point, other: Point, size: float) -> bool:
    """The paper's DC check of a robot's new square against one other robot's position.

    The new square is [x, ex] x [y, ey] with ex = x + S, ey = y + S; the other robot's corners
    (nx, ny) and (enx, eny) = (nx + S, ny + S) are tested, each "between or equal to" the
    bounds. Only those two corners are tested, so a robot offset diagonally the other way
    (its top-right or bottom-left corner inside) overlaps unseen, and touching counts.

    >>> dc_collision((40, 20), (50, 30), 20)      # other's top-left corner inside
    True
    >>> dc_collision((40, 20), (60, 20), 20)      # touching edges: inclusive bounds
    True
    >>> dc_collision((40, 20), (50, 10), 20)      # overlaps 10 x 10, corners outside: missed
    False
    """
    x, y = new
    ex, ey = x + size, y + size
    nx, ny = other
    enx, eny = nx + size, ny + size
    return (x <= nx <= ex and y <= ny <= ey) or (x <= enx <= ex and y <= eny <= ey)


# --------------------------------------------------------------------------- boundary lines


LineKey = tuple[Point, Point]


@dataclass(frozen=True)
class Line:
    """A boundary line: a wall segment, an edge of a block or an edge of the workspace."""

    a: Point
    b: Point

    @property
    def key(self) -> LineKey:
        return (self.a, self.b) if self.a <= self.b else (self.b, self.a)

    @property
    def vertical(self) -> bool:
        """Whether the vertical-line rules apply (steeper than 45 degrees)."""
        return abs(self.b[1] - self.a[1]) > abs(self.b[0] - self.a[0])


def boundary_lines(problem: Problem) -> list[Line]:
    """Every line a path can meet: walls present now, block edges, workspace edges."""
    lines: list[Line] = []
    for wall in problem.walls:
        lines.extend(Line(a, b) for a, b in wall.segments())
    for block in problem.blocks:
        x0, y0, x1, y1 = block.bounds
        lines += [
            Line((x0, y0), (x1, y0)),
            Line((x1, y0), (x1, y1)),
            Line((x0, y1), (x1, y1)),
            Line((x0, y0), (x0, y1)),
        ]
    ws = problem.scenario.workspace
    lines.extend(Line(ws[i], ws[(i + 1) % len(ws)]) for i in range(len(ws)))
    return lines


def waypoint_candidates(line: Line, pos: Point, target: Point, size: float) -> list[Point]:
    """The waypoints for a path from `pos` to `target` that meets `line`, best first.

    The first candidate is the paper's rule, by direction (forward = towards larger x):
    forward into a vertical line -> (top x - 20, top y - 20); backward into a vertical line ->
    (top x, top y - 20); forward into a horizontal line -> (right x, y - 20); backward into a
    horizontal line -> (left x - 20, y - 20). The others are the extensions of docs/paper.md:
    a vertical line's bottom end on the same side, a horizontal line's mirror image below it
    (first, when the robot is below the line) and its other end. 20 px is S.

    >>> waypoint_candidates(Line((100, 100), (100, 300)), (20, 200), (200, 200), 20)[0]
    (80.0, 80.0)
    >>> waypoint_candidates(Line((100, 300), (400, 300)), (150, 200), (300, 400), 20)[0]
    (400.0, 280.0)
    """
    s = float(size)
    dx = target[0] - pos[0]
    if line.vertical:
        top, bottom = sorted((line.a, line.b), key=lambda p: p[1])
        forward = dx > 0 or (dx == 0 and pos[0] + s / 2 <= top[0])
        if forward:
            return [(top[0] - s, top[1] - s), (bottom[0] - s, float(bottom[1]))]
        return [(float(top[0]), top[1] - s), (float(bottom[0]), float(bottom[1]))]
    left, right = sorted((line.a, line.b), key=lambda p: (p[0], p[1]))
    forward = dx >= 0
    # which side of the line the robot is on, measured at its centre
    cx = pos[0] + s / 2
    if right[0] != left[0]:
        u = min(1.0, max(0.0, (cx - left[0]) / (right[0] - left[0])))
        line_y = left[1] + u * (right[1] - left[1])
    else:
        line_y = left[1]
    below = pos[1] + s / 2 > line_y
    near, far = (right, left) if forward else (left, right)

    def at(end: Point, up: bool) -> Point:
        x = float(end[0]) if end is right else end[0] - s
        return (x, end[1] - s if up else float(end[1]))

    first_up = not below
    return [at(near, first_up), at(near, not first_up), at(far, first_up), at(far, not first_up)]


# --------------------------------------------------------------------------- the walkers


@dataclass(frozen=True)
class _Leg:
    """What a robot is heading for: a waypoint (with the line it detours) or its goal.

    `passed` are the lines of the waypoints it has reached (never detoured again), `used`
    those waypoints (never chosen again).
    """

    target: Point
    line: LineKey | None
    passed: frozenset[LineKey]
    used: frozenset[Point]


@dataclass
class _Walker:
    name: str
    rank: int
    goal: Point
    dt: float
    pos: Point
    leg: _Leg
    times: list[float] = field(default_factory=list)
    xy: list[Point] = field(default_factory=list)
    arrived: bool = False
    done: bool = False
    failed: bool = False


class PaperPlanner:
    """The paper's method as a planner: simulates its steps from each problem to the horizon.

    The planner remembers each robot's virtual path (current waypoint, lines already passed,
    waypoints already used) across replans, so an event does not make a robot forget the
    detour it is on.
    """

    name = "paper"

    def __init__(self) -> None:
        self._legs: dict[str, list[tuple[float, _Leg]]] = {}

    # ----- virtual path

    def _first_line(
        self,
        pos: Point,
        target: Point,
        size: float,
        lines: Sequence[Line],
        passed: frozenset[LineKey],
    ) -> Line | None:
        """The line the straight path meets first (the robot's square sweeping it)."""
        if pos == target:
            return None
        lo_x, hi_x = min(pos[0], target[0]), max(pos[0], target[0]) + size
        lo_y, hi_y = min(pos[1], target[1]), max(pos[1], target[1]) + size
        best: tuple[float, Line] | None = None
        for line in lines:
            (ax, ay), (bx, by) = line.a, line.b
            if max(ax, bx) < lo_x or min(ax, bx) > hi_x or max(ay, by) < lo_y or min(ay, by) > hi_y:
                continue
            if line.key in passed:
                continue
            if not geometry.swept_square_meets_segment(pos, target, size, line.a, line.b):
                continue
            lo, hi = 0.0, 1.0  # first contact: bisection on the length of the path prefix
            for _ in range(_BISECT_STEPS):
                mid = 0.5 * (lo + hi)
                q = (pos[0] + mid * (target[0] - pos[0]), pos[1] + mid * (target[1] - pos[1]))
                if geometry.swept_square_meets_segment(pos, q, size, line.a, line.b):
                    hi = mid
                else:
                    lo = mid
            if best is None or hi < best[0]:
                best = (hi, line)
        return None if best is None else best[1]

    def _usable(self, wp: Point, pos: Point, used: frozenset[Point], problem: Problem) -> bool:
        size = problem.scenario.robot_size
        if abs(wp[0] - pos[0]) <= EPS and abs(wp[1] - pos[1]) <= EPS:
            return False
        if wp in used:
            return False
        if not geometry.square_in_polygon(wp, size, problem.scenario.workspace):
            return False
        for wall in problem.walls:
            for a, b in wall.segments():
                if geometry.square_meets_segment(wp, size, a, b):
                    return False
        return not any(geometry.square_meets_rect(wp, size, blk.bounds) for blk in problem.blocks)

    def _route(self, pos: Point, leg: _Leg, lines: Sequence[Line], problem: Problem) -> _Leg:
        """Set the next waypoint while the straight path to the target meets a line."""
        size = problem.scenario.robot_size
        chain = set(leg.used)  # reached before, or chosen earlier in this chain
        if leg.line is not None:
            chain.add(leg.target)
        for _ in range(MAX_NESTED_WAYPOINTS):
            line = self._first_line(pos, leg.target, size, lines, leg.passed)
            if line is None:
                return leg
            for wp in waypoint_candidates(line, pos, leg.target, size):
                if self._usable(wp, pos, frozenset(chain), problem):
                    leg = _Leg(wp, line.key, leg.passed, leg.used)
                    chain.add(wp)
                    break
            else:
                return leg  # no usable waypoint: head straight on (docs/paper.md)
        return leg

    # ----- planning

    def _start_leg(self, name: str, ready: float, goal: Point, lines: Sequence[Line]) -> _Leg:
        """The virtual path the robot is on at `ready`, as remembered from earlier plans.

        A waypoint whose line has been removed since is dropped: the robot heads for its goal.
        """
        history = self._legs.setdefault(name, [])
        while history and history[-1][0] > ready + EPS:
            history.pop()  # that part of the old plan was cut by the replan
        if not history:
            return _Leg(goal, None, frozenset(), frozenset())
        leg = history[-1][1]
        if leg.line is not None and leg.line not in {ln.key for ln in lines}:
            return _Leg(goal, None, leg.passed, leg.used)
        return leg

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        """Simulate the method's steps from `problem` until every robot arrived, nobody can move
        (a deadlock the method never leaves), or the next step would end after the horizon."""
        del rng  # the method is deterministic
        size = problem.scenario.robot_size
        lines = boundary_lines(problem)
        walkers: dict[str, _Walker] = {}
        heap: list[tuple[float, int, str]] = []
        for rank, st in enumerate(problem.robots):
            name = st.robot.name
            pos = (float(st.position[0]), float(st.position[1]))
            leg = self._start_leg(name, st.ready, st.robot.goal, lines)
            leg = self._route(pos, leg, lines, problem)
            self._legs[name].append((st.ready, leg))
            w = _Walker(name, rank, st.robot.goal, size / st.speed, pos, leg, [st.ready], [pos])
            walkers[name] = w
            if self._at(pos, st.robot.goal):
                w.arrived = w.done = True
            else:
                heapq.heappush(heap, (st.ready, rank, name))
        steps = stays = 0
        stuck_at: float | None = None
        horizon_hit = False
        while heap:
            t, _rank, name = heapq.heappop(heap)
            w = walkers[name]
            if t + w.dt > problem.horizon + EPS:
                w.done = True
                horizon_hit = True
                continue
            steps += 1
            if steps % 256 == 0 and time.monotonic() > deadline:
                return PlanResult("timeout", {}, tuple(walkers), "time limit reached", {})
            new = paper_step(w.pos, w.leg.target, size)
            blocked = any(dc_collision(new, o.pos, size) for o in walkers.values() if o is not w)
            t1 = t + w.dt
            if blocked:
                stays += 1
                w.times.append(t1)
                w.xy.append(w.pos)
                w.failed = True
            else:
                w.pos = new
                w.times.append(t1)
                w.xy.append(new)
                for o in walkers.values():
                    o.failed = False
                if self._at(new, w.leg.target):
                    if w.leg.line is not None:  # reached a waypoint: again head for the goal
                        passed = w.leg.passed | {w.leg.line}
                        leg = _Leg(w.goal, None, passed, w.leg.used | {w.leg.target})
                        w.leg = self._route(new, leg, lines, problem)
                        self._legs[name].append((t1, w.leg))
                    if self._at(new, w.goal):
                        w.arrived = w.done = True
                        continue
            heapq.heappush(heap, (t1, w.rank, name))
            active = [o for o in walkers.values() if not o.done]
            if active and all(o.failed for o in active):
                stuck_at = max(o.times[-1] for o in active)
                break
        tracks = {
            w.name: (np.asarray(w.times, dtype=np.float64), np.asarray(w.xy, dtype=np.float64))
            for w in walkers.values()
        }
        unplanned = tuple(w.name for w in walkers.values() if not w.arrived)
        stats: dict[str, float | int | str] = {"steps": steps, "stays": stays}
        message = ""
        status: Status = "solved"
        if unplanned:
            status = "incomplete"
            if stuck_at is not None:
                message = (
                    f"deadlock at {stuck_at:g}: the DC check stops every step of "
                    f"{', '.join(unplanned)}"
                )
                stats["deadlock_at"] = stuck_at
            elif horizon_hit:
                who = ", ".join(unplanned)
                message = f"horizon {problem.horizon:g} reached before {who} arrived"
        return PlanResult(status, tracks, unplanned, message, stats)

    @staticmethod
    def _at(p: Point, q: Point) -> bool:
        return abs(p[0] - q[0]) <= EPS and abs(p[1] - q[1]) <= EPS
