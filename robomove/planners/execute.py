"""From a discrete lattice plan to timed, piecewise-linear tracks.

A plan is (T+1, n) node ids. Execution has three phases:

1. Start legs: robots that are not on a node move straight to the node they were joined to,
   all together over one common interval (every robot at the same fraction of its leg) when
   that is clean, which it always is when the pitch equals the robot size (two squares apart
   along one axis at both ends stay apart along it), else in rounds checked exactly.
2. The lattice plan. With one speed for all, steps are synchronous, each pitch / speed seconds.
   With different speeds, each robot moves at its own speed and the plan's order of visits to
   every node is kept (an action-dependency-graph execution): a robot enters node v only after
   v's previous occupant has finished leaving it, except that a follower moving in the same
   direction as the leader in the same plan step may move with it as long as it starts no
   earlier and arrives no earlier (then it is always at most as far along as the leader and the
   two squares never overlap). Right-angle following (allowed by the plan only when
   pitch >= 2 * size) starts no earlier than the leader and late enough that the leader is
   size / pitch of the way out before the follower is 1 - size / pitch of the way in. Starting
   no earlier than the previous occupant matters for events too: a robot that the simulator
   lets finish its move never ends on a node that someone still holds. Rotations (cycles of
   followers) move in lockstep at the slowest member's speed. Two robots on lattice edges that
   share no node never overlap (pitch >= size), so these rules cover every pair.
3. Goal legs: a robot whose goal is off the lattice leaves its last node once it is there for
   good and no other robot will ever again stand on a node whose square its leg could touch
   (those nodes are reserved for it from then on). Legs that could interfere with one another,
   or with a robot parked nearby, are taken at the end in rounds, each round checked exactly.

Consecutive waits are merged so that trajectories stay small; moving pieces are not merged
across nodes (see `compress`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from robomove import geometry
from robomove.errors import PlanningError
from robomove.mapf.graph import IntArray
from robomove.model import Point
from robomove.planners.roadmap import Lattice

FloatArray = npt.NDArray[np.float64]

__all__ = ["Execution", "compress", "execute_plan"]


@dataclass
class Execution:
    """Per robot (in plan order): breakpoints ``(times, xy)`` from the start time on, the time
    it reached its final point, and the robots left on their last node because their goal leg
    could never be taken safely."""

    tracks: list[tuple[FloatArray, FloatArray]]
    arrival: list[float]
    stuck: list[int] = field(default_factory=list)


def _linf(a: Point, b: Point) -> float:
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]))


def compress(
    times: FloatArray, xy: FloatArray, *, merge_moves: bool = False
) -> tuple[FloatArray, FloatArray]:
    """Drop breakpoints that do not change the motion: repeated instants and joints between two
    waits; with `merge_moves`, also joints between two moving pieces of the same velocity.

    Execution keeps a breakpoint at every lattice node a robot passes (``merge_moves=False``):
    the simulator lets a robot finish the linear piece it is on when an event comes, and
    that is only safe when no piece runs beyond the next node of the plan.

    >>> t, xy = compress(np.array([0., 1, 2, 3]), np.array([[0., 0], [0, 0], [0, 0], [20, 0]]))
    >>> t.tolist(), xy.tolist()
    ([0.0, 2.0, 3.0], [[0.0, 0.0], [0.0, 0.0], [20.0, 0.0]])
    """
    times = np.asarray(times, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(times) <= 1:
        return times.copy(), xy.copy()
    dt = np.diff(times)
    dxy = np.diff(xy, axis=0)
    keep = np.ones(len(times), dtype=bool)
    keep[1:] = ~((dt <= 0) & np.all(dxy == 0, axis=1))  # repeated instants, same place
    times, xy = times[keep], xy[keep]
    if len(times) <= 2:
        return times, xy
    dt = np.diff(times)
    dxy = np.diff(xy, axis=0)
    still = np.all(dxy == 0, axis=1)
    same = still[1:] & still[:-1]
    if merge_moves:
        with np.errstate(divide="ignore", invalid="ignore"):
            vel = dxy / dt[:, None]
        finite = vel[np.isfinite(vel)]
        scale = 1e-9 * max(1.0, float(np.max(np.abs(finite), initial=0.0)))
        same |= np.all(np.abs(vel[1:] - vel[:-1]) <= scale, axis=1) & (dt[1:] > 0) & (dt[:-1] > 0)
    keep = np.ones(len(times), dtype=bool)
    keep[1:-1] = ~same
    return times[keep], xy[keep]


class _Builder:
    """Breakpoints of one robot, appended in time order."""

    def __init__(self, t: float, p: Point) -> None:
        self.t: list[float] = [t]
        self.p: list[Point] = [p]

    def move(self, t0: float, t1: float, p1: Point) -> None:
        """Wait until t0 where it is, then move linearly to p1, arriving at t1."""
        if t0 > self.t[-1]:
            self.t.append(t0)
            self.p.append(self.p[-1])
        self.t.append(t1)
        self.p.append(p1)

    def wait_until(self, t: float) -> None:
        """Stay where it is until t."""
        if t > self.t[-1]:
            self.t.append(t)
            self.p.append(self.p[-1])

    @property
    def now(self) -> float:
        return self.t[-1]

    @property
    def here(self) -> Point:
        return self.p[-1]

    def arrays(self) -> tuple[FloatArray, FloatArray]:
        return compress(np.asarray(self.t), np.asarray(self.p, dtype=np.float64))


def execute_plan(
    lattice: Lattice,
    paths: IntArray,
    *,
    start_time: float,
    speeds: Sequence[float],
    origins: Sequence[Point],
    targets: Sequence[Point | None],
    names: Sequence[str] | None = None,
) -> Execution:
    """Time the plan `paths` (T+1, n) from `start_time`.

    `origins[i]` is where robot i is at `start_time` (its node, or a point joined to it by a
    leg); `targets[i]` is an off-lattice goal to reach after the plan (None: stay on the last
    node). Raises PlanningError when two start legs would collide (possible only when the pitch
    exceeds the robot size); `names` label the robots in that message.
    """
    paths = np.asarray(paths, dtype=np.int64)
    n = paths.shape[1]
    pos = lattice.positions
    p, s = lattice.pitch, lattice.size
    label = list(names) if names is not None else [str(i) for i in range(n)]
    node_xy = [lattice.position(int(v)) for v in paths[0]]
    builders = [_Builder(start_time, tuple(map(float, origins[i]))) for i in range(n)]  # type: ignore[arg-type]

    # 1. start legs, all over one common interval when that is clean, else in rounds
    dest = {i: node_xy[i] for i in range(n) if builders[i].here != node_xy[i]}
    t2, stuck = _legs_in_rounds(builders, dest, speeds, start_time, s, 2 * (p + s))
    if stuck:
        others = [label[j] for j in range(n) if j not in set(stuck)]
        raise PlanningError(
            f"robot {label[stuck[0]]}: its straight leg to the lattice would collide with a "
            f"robot nearby{' (' + ', '.join(others[:3]) + ')' if others else ''}; hint: move "
            "it onto a lattice position, or change `grid`"
        )
    for b in builders:  # nobody starts the plan (or a goal leg) before every leg is done
        b.wait_until(t2)

    # 2. the lattice plan
    leave_log: dict[int, list[tuple[int, float]]] = {}  # node -> [(robot, end of leaving)]
    if len(set(speeds)) <= 1:
        _synchronous(paths, builders, pos, t2, p / speeds[0] if n else 1.0, leave_log)
    else:
        _dependency_graph(lattice, paths, builders, pos, t2, [p / v for v in speeds], leave_log)

    # 3. goal legs
    stuck = _goal_legs(lattice, paths, builders, speeds, targets, leave_log)
    tracks = [b.arrays() for b in builders]
    arrival = [b.now for b in builders]
    return Execution(tracks, arrival, stuck)


def _synchronous(
    paths: IntArray,
    builders: list[_Builder],
    pos: FloatArray,
    t2: float,
    d: float,
    leave_log: dict[int, list[tuple[int, float]]],
) -> None:
    """Every step takes d seconds for everyone."""
    moved = paths[1:] != paths[:-1]
    for i in range(paths.shape[1]):
        b = builders[i]
        for t in np.nonzero(moved[:, i])[0].tolist():
            u, v = int(paths[t, i]), int(paths[t + 1, i])
            b.move(t2 + t * d, t2 + (t + 1) * d, (float(pos[v, 0]), float(pos[v, 1])))
            leave_log.setdefault(u, []).append((i, t2 + (t + 1) * d))


def _dependency_graph(
    lattice: Lattice,
    paths: IntArray,
    builders: list[_Builder],
    pos: FloatArray,
    t2: float,
    dur: list[float],
    leave_log: dict[int, list[tuple[int, float]]],
) -> None:
    """Each robot at its own speed, keeping the plan's order of visits to every node."""
    n = paths.shape[1]
    frac = lattice.size / lattice.pitch
    keys = [int(r * (lattice.graph.shape[1] + 1) + c) for c, r in lattice.graph.cells.tolist()]
    ready = [t2] * n
    last_leave: dict[int, float] = {}
    for t in range(paths.shape[0] - 1):
        row0, row1 = paths[t].tolist(), paths[t + 1].tolist()
        movers = [i for i in range(n) if row0[i] != row1[i]]
        if not movers:
            continue
        times = _step_times(row0, row1, movers, ready, last_leave, dur, keys, frac)
        for i in movers:
            u, v = row0[i], row1[i]
            s0, e0 = times[i]
            builders[i].move(s0, e0, (float(pos[v, 0]), float(pos[v, 1])))
            ready[i] = e0
            last_leave[u] = max(last_leave.get(u, -math.inf), e0)
            leave_log.setdefault(u, []).append((i, e0))


def _step_times(
    row0: list[int],
    row1: list[int],
    movers: list[int],
    ready: list[float],
    last_leave: dict[int, float],
    dur: list[float],
    keys: list[int],
    frac: float,
) -> dict[int, tuple[float, float]]:
    """Start and end of every move of one plan step, leaders before their followers."""
    leaving = {row0[i]: i for i in movers}
    leader = {i: leaving.get(row1[i], -1) for i in movers}
    times: dict[int, tuple[float, float]] = {}

    def base(i: int) -> float:
        # after its own previous move, and after the node's earlier occupants have left it
        return max(ready[i], last_leave.get(row1[i], -math.inf))

    for first in movers:
        if first in times:
            continue
        chain = [first]  # follow leaders until one is scheduled, has none, or closes a cycle
        while True:
            j = leader[chain[-1]]
            if j < 0 or j in times:
                break
            if j in chain:  # a rotation: everyone on it moves together at the slowest speed
                cycle = chain[chain.index(j) :]
                s0 = max(base(k) for k in cycle)
                d = max(dur[k] for k in cycle)
                for k in cycle:
                    times[k] = (s0, s0 + d)
                chain = chain[: chain.index(j)]
                break
            chain.append(j)
        for i in reversed(chain):
            s0 = base(i)
            j = leader[i]
            if j >= 0:
                sj, ej = times[j]
                a, b, c = keys[row0[i]], keys[row1[i]], keys[row1[j]]
                if 2 * b == a + c:  # same direction: start no earlier, arrive no earlier
                    s0 = max(s0, sj, ej - dur[i])
                else:  # right angle (plans for pitch >= 2 size): leader out of reach first
                    s0 = max(s0, sj, sj + frac * (ej - sj) - (1 - frac) * dur[i])
            times[i] = (s0, s0 + dur[i])
    return times


def _touched_nodes(lattice: Lattice, node: int, target: Point) -> set[int]:
    """Nodes (other than `node`) that a robot on them, or moving between two of them, could
    touch while another robot takes the leg from `node` to `target` or stands at `target`."""
    p, s = lattice.pitch, lattice.size
    here = lattice.position(node)
    kx, ky = lattice.nearest_cell(here)
    lo_x, hi_x = min(here[0], target[0]), max(here[0], target[0]) + s
    lo_y, hi_y = min(here[1], target[1]), max(here[1], target[1]) + s
    out: set[int] = set()
    near: list[int] = []
    for dx in range(-2, 3):
        for dy in range(-2, 3):
            u = lattice.node_of_cell(kx + dx, ky + dy)
            if u >= 0 and u != node:
                near.append(u)
                if (
                    geometry.moving_squares_overlap(
                        here, target, lattice.position(u), lattice.position(u), s
                    )
                    is not None
                ):
                    out.add(u)
    if p > s:  # a robot between two nodes sweeps the gap between their squares too
        nbr = lattice.graph.neighbors
        for u in near:
            for w in nbr[u].tolist():
                if w < 0 or (w in out and u in out):
                    continue
                ux, uy = lattice.position(u)
                wx, wy = lattice.position(w)
                bx0, by0 = min(ux, wx), min(uy, wy)
                bx1, by1 = max(ux, wx) + s, max(uy, wy) + s
                if bx0 < hi_x and bx1 > lo_x and by0 < hi_y and by1 > lo_y:
                    out.update(x for x in (u, w) if x != node)
    return out


def _goal_legs(
    lattice: Lattice,
    paths: IntArray,
    builders: list[_Builder],
    speeds: Sequence[float],
    targets: Sequence[Point | None],
    leave_log: dict[int, list[tuple[int, float]]],
) -> list[int]:
    """Take the legs to off-lattice goals (see the module docstring); returns stuck robots."""
    n = paths.shape[1]
    s = lattice.size
    final = paths[-1].tolist()
    final_of = {v: i for i, v in enumerate(final)}
    goal: dict[int, Point] = {}
    for i in range(n):
        tgt = targets[i]
        if tgt is not None and tgt != builders[i].here:
            goal[i] = tgt
    if not goal:
        return []
    touched = {i: _touched_nodes(lattice, final[i], g) for i, g in goal.items()}
    deferred = {i for i in goal if any(u in final_of for u in touched[i])}
    boxes = {
        i: (min(a[0], g[0]), min(a[1], g[1]), max(a[0], g[0]) + s, max(a[1], g[1]) + s)
        for i, g in goal.items()
        for a in (builders[i].here,)
    }
    order = list(goal)
    for k, i in enumerate(order):
        for j in order[k + 1 :]:
            a, b = boxes[i], boxes[j]
            if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                deferred.update((i, j))
    # early legs: once on the last node and every touched node has been left for good
    for i, g in goal.items():
        if i in deferred:
            continue
        t0 = builders[i].now
        for u in touched[i]:
            for j, t_left in leave_log.get(u, ()):
                if j != i:
                    t0 = max(t0, t_left)
        builders[i].move(t0, t0 + _linf(builders[i].here, g) / speeds[i], g)
    # the rest at the end, in rounds that are checked exactly
    pending = {i: goal[i] for i in order if i in deferred}
    _t, stuck = _legs_in_rounds(
        builders, pending, speeds, max(b.now for b in builders), s, 2 * (lattice.pitch + s)
    )
    return stuck


def _legs_in_rounds(
    builders: list[_Builder],
    dest: dict[int, Point],
    speeds: Sequence[float],
    clock: float,
    size: float,
    reach: float,
) -> tuple[float, list[int]]:
    """Move the robots of `dest` straight to their points from `clock` on: all together over
    one common interval when no two squares ever overlap that way, else in rounds of robots
    that can (everyone else standing still). Returns the end time and the robots that could
    not move at all."""
    pending = list(dest)
    while pending:
        here = np.asarray([b.here for b in builders], dtype=np.float64)
        moving: list[int] = []
        if _round_clear(builders, dest, pending, here, size, reach):
            moving = list(pending)
        else:
            for i in pending:
                if _round_clear(builders, dest, [*moving, i], here, size, reach):
                    moving.append(i)
        if not moving:
            return clock, pending
        dur = max(_linf(builders[k].here, dest[k]) / speeds[k] for k in moving)
        for k in moving:
            builders[k].move(clock, clock + dur, dest[k])
        clock += dur
        done = set(moving)
        pending = [i for i in pending if i not in done]
    return clock, []


def _round_clear(
    builders: list[_Builder],
    goal: dict[int, Point],
    moving: list[int],
    here: FloatArray,
    size: float,
    reach: float,
) -> bool:
    """Whether the robots `moving` can all take their goal legs over one common interval while
    everyone else stands still."""
    mset = set(moving)
    for i in moving:
        a0, a1 = builders[i].here, goal[i]
        near = np.nonzero(np.max(np.abs(here - np.asarray(a0)), axis=1) < reach)[0].tolist()
        for j in near:
            if j == i:
                continue
            b0 = builders[j].here
            b1 = goal[j] if j in mset else b0
            if geometry.moving_squares_overlap(a0, a1, b0, b1, size) is not None:
                return False
    return True
