"""The independent continuous-time checker: judges a Trajectory against its Scenario.

It trusts no planner and not even robomove.geometry: it imports only the model and the
trajectory and re-derives its own overlap math here, in a different formulation (time slabs,
critical times and Liang-Barsky clipping instead of separating axes), so that one bug cannot
pass both. It never uses ``assert``. Semantics in docs/checker.md; in short:

- motion is piecewise linear between breakpoints and held after the last one until the robot
  leaves (``track.left``) or the run ends;
- on every common sub-interval of two robots' linear pieces it solves exactly when their
  squares overlap (open-interval overlap of both projections), so nothing between samples is
  missed; walls, blocks and the workspace boundary are tested against the square swept along
  each piece;
- touching (edge to edge, corner to corner, an edge along a wall) is clean; overlaps shallower
  than ``1e-9`` times the robot size count as touching, to absorb floating-point rounding;
- speed is bounded per axis (L-infinity): ``max(|dx|, |dy|) <= speed * dt`` with ``1e-9``
  relative slack;
- with ``goals=True`` (``robomove verify``), a robot present at the end (not removed by an
  event) must end on its goal, and an event robot due before the end must have entered:
  "not-at-goal" otherwise;
- the final instant counts: each robot present at the end is also tested, as it stands at the
  end, against the other robots and the walls and blocks then standing; a jump (two
  breakpoints at one time) is tested as the square swept along it at that instant;
- each (kind, subjects) is reported once, at the first moment it happens.

Scale: pieces are bucketed in space and time (a grid hash over (t, x, y) cells) and only
pieces sharing a cell are tested, all of it vectorised with numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from robomove.errors import RobomoveError
from robomove.model import (
    REL_TOL,
    AddBlock,
    AddWall,
    Block,
    RemoveObstacle,
    RemoveRobot,
    Scenario,
    Wall,
    overlap_tolerance,
)
from robomove.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

KINDS: tuple[str, ...] = (
    "robot-robot",
    "robot-wall",
    "robot-block",
    "outside-workspace",
    "too-fast",
    "wrong-start",
    "presence",
    "not-at-goal",
)

_MAX_ENTRIES = 6_000_000  # cap on grid-hash entries before the cells are coarsened
# Cap on candidate pairs of one join. A valid plan has a few per piece (squares that do not
# overlap cannot crowd a cell); only a trajectory with thousands of robots stacked on one
# spot reaches it, and that one is refused rather than checked for hours.
_MAX_PAIRS = 50_000_000


class CheckTooLarge(RobomoveError):
    """The trajectory needs more work than the checker's limits allow (docs/checker.md)."""


@dataclass(frozen=True)
class Violation:
    """One broken rule: its kind, the robots / walls / blocks involved, when it first happened
    and where (the centre of the robot's square, or the midpoint between two robots' centres).

    `detail` says in words what went wrong; it is for people and not part of the JSON form.
    """

    kind: str
    subjects: tuple[str, ...]
    time: float
    where: tuple[float, float]
    detail: str = field(default="", compare=False, repr=False)

    def to_json(self) -> dict[str, Any]:
        """``{"kind", "subjects", "time", "where"}`` as in the results JSON."""
        return {
            "kind": self.kind,
            "subjects": list(self.subjects),
            "time": float(self.time),
            "where": [float(self.where[0]), float(self.where[1])],
        }


class _Collector:
    """Keeps, for each (kind, subjects), the violation with the earliest time."""

    def __init__(self) -> None:
        self.found: dict[tuple[str, tuple[str, ...]], Violation] = {}

    def add(
        self,
        kind: str,
        subjects: tuple[str, ...],
        time: float,
        where: tuple[float, float],
        detail: str = "",
    ) -> None:
        key = (kind, subjects)
        old = self.found.get(key)
        if old is None or time < old.time:
            self.found[key] = Violation(
                kind, subjects, float(time), (float(where[0]), float(where[1])), detail
            )

    def result(self) -> list[Violation]:
        order = {k: i for i, k in enumerate(KINDS)}
        return sorted(
            self.found.values(), key=lambda v: (v.time, order.get(v.kind, 99), v.subjects)
        )


# --------------------------------------------------------------------------- pieces


@dataclass
class _Pieces:
    """Every present robot's linear pieces, one row each (zero-duration rows are jumps)."""

    robot: IntArray
    t0: FloatArray
    t1: FloatArray
    x0: FloatArray
    y0: FloatArray
    x1: FloatArray
    y1: FloatArray
    gone: BoolArray  # the robot leaves at this piece's end (it is absent at t1)

    def __len__(self) -> int:
        return len(self.robot)

    def at(self, idx: IntArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Positions of pieces `idx` at times `t` (within their spans)."""
        dt = self.t1[idx] - self.t0[idx]
        u = np.where(dt > 0, (t - self.t0[idx]) / np.where(dt > 0, dt, 1.0), 0.0)
        x = self.x0[idx] + u * (self.x1[idx] - self.x0[idx])
        y = self.y0[idx] + u * (self.y1[idx] - self.y0[idx])
        return x, y


@dataclass
class _Obstacle:
    """A wall or block with the intervals during which it actually stands."""

    label: str
    wall: Wall | None
    block: Block | None
    intervals: list[tuple[float, float]]
    raised_by_event: bool  # True when a raise after time 0 must avoid present robots


def _interp(times: FloatArray, xy: FloatArray, t: float) -> tuple[float, float]:
    """Position at `t` on a track, robust to repeated times (the earliest point at `t`)."""
    k = int(np.searchsorted(times, t, side="left"))
    if k <= 0:
        return (float(xy[0, 0]), float(xy[0, 1]))
    if k >= len(times):
        return (float(xy[-1, 0]), float(xy[-1, 1]))
    ta, tb = float(times[k - 1]), float(times[k])
    u = (t - ta) / (tb - ta) if tb > ta else 1.0
    return (
        float(xy[k - 1, 0] + u * (xy[k, 0] - xy[k - 1, 0])),
        float(xy[k - 1, 1] + u * (xy[k, 1] - xy[k - 1, 1])),
    )


# --------------------------------------------------------------------------- grid hash


def _cells(lo: FloatArray, hi: FloatArray, c: float, *, closed: bool) -> tuple[IntArray, IntArray]:
    """Inclusive cell index range covering (lo, hi) (open) or [lo, hi] (closed)."""
    ilo = np.floor(lo / c).astype(np.int64)
    ihi = (np.floor(hi / c) if closed else np.ceil(hi / c) - 1).astype(np.int64)
    return ilo, np.maximum(ihi, ilo)


def _expand(los: Sequence[IntArray], his: Sequence[IntArray]) -> tuple[IntArray, list[IntArray]]:
    """Replicate each box into every cell of its range: (owner of each entry, cell coords)."""
    n = len(los[0])
    spans = [hi - lo + 1 for lo, hi in zip(los, his, strict=True)]
    count = np.ones(n, dtype=np.int64)
    for s in spans:
        count *= s
    owner = np.repeat(np.arange(n, dtype=np.int64), count)
    local = np.arange(int(count.sum()), dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    comps: list[IntArray] = [np.empty(0, dtype=np.int64)] * len(los)
    for d in range(len(los) - 1, -1, -1):
        span = spans[d][owner]
        comps[d] = los[d][owner] + local % span
        local = local // span
    return owner, comps


def _keys(comps: Sequence[IntArray], base: Sequence[int], size: Sequence[int]) -> IntArray:
    """One integer per cell: mixed-radix when it fits in 62 bits, else a dense relabelling."""
    if math.prod(size) < 2**62:
        key = np.zeros(len(comps[0]), dtype=np.int64)
        for c, b, s in zip(comps, base, size, strict=True):
            key = key * s + (c - b)
        return key
    _, inverse = np.unique(np.stack(comps, axis=1), axis=0, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64)


def _first_common_cell(
    cell: Sequence[IntArray], lo_a: Sequence[IntArray], lo_b: Sequence[IntArray]
) -> BoolArray:
    """Whether `cell` is the first cell two boxes share (the maximum of their low corners),
    so that a pair found in several shared cells is kept once."""
    keep = np.ones(len(cell[0]), dtype=np.bool_)
    for c, a, b in zip(cell, lo_a, lo_b, strict=True):
        keep &= c == np.maximum(a, b)
    return keep


def _self_join(los: list[IntArray], his: list[IntArray]) -> tuple[IntArray, IntArray]:
    """Pairs (i < j by entry order) of boxes that share a cell, each pair once."""
    if len(los[0]) < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    base = [int(lo.min()) for lo in los]
    size = [int(hi.max()) - b + 1 for hi, b in zip(his, base, strict=True)]
    owner, comps = _expand(los, his)
    keys = _keys(comps, base, size)
    order = np.argsort(keys, kind="stable")
    k, o = keys[order], owner[order]
    n = len(k)
    ends = np.append(np.flatnonzero(k[1:] != k[:-1]) + 1, n)
    lengths = np.diff(np.concatenate(([0], ends)))
    end_of = np.repeat(ends, lengths)
    count = end_of - np.arange(n) - 1
    _check_pairs(int(count.sum()))
    first = np.repeat(np.arange(n, dtype=np.int64), count)
    second = (
        first
        + 1
        + (np.arange(len(first), dtype=np.int64) - np.repeat(np.cumsum(count) - count, count))
    )
    a, b = o[first], o[second]
    cell = [c[order][first] for c in comps]
    keep = _first_common_cell(cell, [lo[a] for lo in los], [lo[b] for lo in los])
    return a[keep], b[keep]


def _cross_join(
    a_los: list[IntArray], a_his: list[IntArray], b_los: list[IntArray], b_his: list[IntArray]
) -> tuple[IntArray, IntArray]:
    """Pairs (i from A, j from B) of boxes that share a cell, each pair once."""
    if not len(a_los[0]) or not len(b_los[0]):
        return np.empty(0, np.int64), np.empty(0, np.int64)
    base = [min(int(x.min()), int(y.min())) for x, y in zip(a_los, b_los, strict=True)]
    size = [
        max(int(x.max()), int(y.max())) - bb + 1
        for x, y, bb in zip(a_his, b_his, base, strict=True)
    ]
    a_owner, a_comps = _expand(a_los, a_his)
    b_owner, b_comps = _expand(b_los, b_his)
    n_a = len(a_owner)
    both = _keys(
        [np.concatenate((x, y)) for x, y in zip(a_comps, b_comps, strict=True)], base, size
    )
    a_keys, b_keys = both[:n_a], both[n_a:]
    order = np.argsort(a_keys, kind="stable")
    a_sorted, a_own = a_keys[order], a_owner[order]
    start = np.searchsorted(a_sorted, b_keys, side="left")
    stop = np.searchsorted(a_sorted, b_keys, side="right")
    count = stop - start
    _check_pairs(int(count.sum()))
    jb = np.repeat(np.arange(len(b_keys), dtype=np.int64), count)
    pos = np.repeat(start, count) + (
        np.arange(len(jb), dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    )
    ia, ib = a_own[pos], b_owner[jb]
    cell = [c[jb] for c in b_comps]
    keep = _first_common_cell(cell, [x[ia] for x in a_los], [y[ib] for y in b_los])
    return ia[keep], ib[keep]


def _check_pairs(n: int) -> None:
    if n > _MAX_PAIRS:
        raise CheckTooLarge(
            f"the trajectory has {n:,} candidate pairs of pieces in one place and time, more "
            f"than the checker's limit of {_MAX_PAIRS:,}: thousands of robots stacked together"
        )


def _first_per_key(keys: IntArray, times: FloatArray) -> IntArray:
    """Indices of the earliest entry of each distinct key."""
    if not len(keys):
        return np.empty(0, np.int64)
    order = np.lexsort((times, keys))
    k = keys[order]
    first = np.concatenate(([True], k[1:] != k[:-1]))
    return order[first]


# --------------------------------------------------------------------------- exact tests


def _slab(
    r0: FloatArray, w: FloatArray, lo: float | FloatArray, hi: float | FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Open parameter interval where ``r0 + u * w`` lies strictly in (lo, hi)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lo - r0) / w
        b = (hi - r0) / w
    moving = w != 0
    inside = (r0 > lo) & (r0 < hi)
    u_lo = np.where(moving, np.minimum(a, b), np.where(inside, -np.inf, np.inf))
    u_hi = np.where(moving, np.maximum(a, b), np.where(inside, np.inf, -np.inf))
    return u_lo, u_hi


def _segment_in_open_square(
    px: FloatArray,
    py: FloatArray,
    s: float,
    eps: float,
    ax: FloatArray,
    ay: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
) -> BoolArray:
    """Liang-Barsky: does segment a + w e, w in [0, 1], meet the open square (shrunk by eps)?"""
    wlo_x, whi_x = _slab(ax, ex, px + eps, px + s - eps)
    wlo_y, whi_y = _slab(ay, ey, py + eps, py + s - eps)
    lo = np.maximum(np.maximum(wlo_x, wlo_y), 0.0)
    hi = np.minimum(np.minimum(whi_x, whi_y), 1.0)
    return lo < hi


def _first_segment_hit(
    qx0: FloatArray,
    qy0: FloatArray,
    qx1: FloatArray,
    qy1: FloatArray,
    s: float,
    eps: float,
    ax: FloatArray,
    ay: FloatArray,
    bx: FloatArray,
    by: FloatArray,
) -> tuple[BoolArray, FloatArray]:
    """For squares sweeping q0 -> q1 (u in [0, 1]): whether each meets its segment a-b in the
    open interior, and the first u it does.

    The set of such u is an interval whose ends are critical moments: a segment end crossing
    a side line of the square, or a corner of the square crossing the segment's line. Between
    consecutive critical moments nothing changes, so testing each gap's midpoint is exact.
    """
    mx, my = qx1 - qx0, qy1 - qy0
    ex, ey = bx - ax, by - ay
    crit: list[FloatArray] = [np.zeros_like(qx0), np.ones_like(qx0)]
    with np.errstate(divide="ignore", invalid="ignore"):
        for qx, qy in ((ax, ay), (bx, by)):
            for off in (eps, s - eps):
                crit.append((qx - off - qx0) / mx)
                crit.append((qy - off - qy0) / my)
        denom = ex * my - ey * mx
        for ox in (eps, s - eps):
            for oy in (eps, s - eps):
                num = ex * (qy0 + oy - ay) - ey * (qx0 + ox - ax)
                crit.append(-num / denom)
    k = np.stack(crit, axis=1)
    k = np.where(np.isfinite(k), k, 0.0)
    k = np.sort(np.clip(k, 0.0, 1.0), axis=1)
    mid = (k[:, 1:] + k[:, :-1]) / 2
    px = qx0[:, None] + mid * mx[:, None]
    py = qy0[:, None] + mid * my[:, None]
    meets = _segment_in_open_square(
        px, py, s, eps, ax[:, None], ay[:, None], ex[:, None], ey[:, None]
    )
    hit: BoolArray = np.any(meets, axis=1)
    j = np.argmax(meets, axis=1)
    u = k[np.arange(len(k)), j]
    return hit, u


def _point_in_polygon(
    cx: FloatArray, cy: FloatArray, polygon: Sequence[tuple[float, float]]
) -> BoolArray:
    """Crossing-number test for points known not to lie on the boundary."""
    inside = np.zeros(cx.shape, dtype=np.bool_)
    n = len(polygon)
    for i in range(n):
        (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % n]
        if y1 == y2:
            continue
        straddle = (y1 > cy) != (y2 > cy)
        xcross = x1 + (cy - y1) * (x2 - x1) / (y2 - y1)
        inside ^= straddle & (cx < xcross)
    return inside


# --------------------------------------------------------------------------- the checker


class _Checker:
    def __init__(self, scenario: Scenario, trajectory: Trajectory, *, goals: bool) -> None:
        self.goals = goals
        self.sc = scenario
        self.tr = trajectory
        self.out = _Collector()
        self.s = float(scenario.robot_size)
        self.eps = overlap_tolerance(self.s)
        self.robots = scenario.all_robots()
        self.index = {r.name: i for i, r in enumerate(self.robots)}
        self.declared = {r.name for r in scenario.robots}
        self.entry: dict[str, float] = {}
        for e in scenario.events:
            if isinstance(e.action, AddBlock | AddWall | RemoveObstacle | RemoveRobot):
                continue
            self.entry.setdefault(e.action.robot.name, e.time)
        ends = [trajectory.end_time]
        for track in trajectory.tracks.values():
            if len(track.times):
                ends.append(float(track.times[-1]))
            if track.left is not None:
                ends.append(float(track.left))
        self.t_end = max(ends)
        self.t_tol = REL_TOL * max(1.0, self.t_end)
        self.pos_tol = REL_TOL * max(1.0, *(abs(v) for p in scenario.workspace for v in p))
        # Space the grid hash covers: the workspace's box with a margin of one robot. Cell
        # ranges are clipped to it (a monotone map, so boxes that meet still share a cell), and
        # a robot far outside costs no more cells than one at the boundary.
        if scenario.workspace:
            x0, y0, x1, y1 = scenario.bounds()
        else:
            x0 = y0 = x1 = y1 = 0.0
        margin = 2 * max(self.s, 1.0)
        self.box = (x0 - margin, y0 - margin, x1 + margin, y1 + margin)

    def clip_x(self, v: FloatArray) -> FloatArray:
        return np.clip(v, self.box[0], self.box[2])

    def clip_y(self, v: FloatArray) -> FloatArray:
        return np.clip(v, self.box[1], self.box[3])

    # ---------------------------------------------------------------- helpers

    def centre(self, x: float, y: float) -> tuple[float, float]:
        return (x + self.s / 2, y + self.s / 2)

    # ---------------------------------------------------------------- robots

    def robot_pieces(self) -> _Pieces:
        """Build the piece table and check starts, entry times, removals and motion after it."""
        removals: dict[str, float] = {}
        for e in self.sc.events:
            if isinstance(e.action, RemoveRobot):
                removals.setdefault(e.action.name, e.time)
        cols: list[list[FloatArray]] = [[] for _ in range(6)]
        owners: list[IntArray] = []
        gones: list[BoolArray] = []
        for name, track in self.tr.tracks.items():
            times, xy = track.times, track.xy
            if name not in self.index:
                if len(times):
                    self.out.add(
                        "presence",
                        (name,),
                        float(times[0]),
                        self.centre(*xy[0]),
                        f"robot {name} is not in the scenario",
                    )
                continue
            if not len(times):
                if track.left is not None:
                    start = self.robots[self.index[name]].start
                    self.out.add(
                        "presence",
                        (name,),
                        float(track.left),
                        self.centre(*start),
                        f"robot {name} leaves but never entered",
                    )
                continue
            robot = self.robots[self.index[name]]
            enter = float(times[0])
            due = self.entry.get(name, 0.0)
            sx, sy = robot.start
            if abs(xy[0, 0] - sx) > self.pos_tol or abs(xy[0, 1] - sy) > self.pos_tol:
                self.out.add(
                    "wrong-start",
                    (name,),
                    enter,
                    self.centre(*xy[0]),
                    f"robot {name} enters at ({xy[0, 0]:g}, {xy[0, 1]:g}), "
                    f"not at its start ({sx:g}, {sy:g})",
                )
            elif enter < due - self.t_tol:
                self.out.add(
                    "wrong-start",
                    (name,),
                    enter,
                    self.centre(*xy[0]),
                    f"robot {name} enters at {enter:g} s, before its event at {due:g} s",
                )
            elif name in self.declared and enter > self.t_tol:
                # a declared robot stands on its start at 0: validation keeps that square clear
                self.out.add(
                    "wrong-start",
                    (name,),
                    enter,
                    self.centre(*xy[0]),
                    f"robot {name} is declared but enters only at {enter:g} s",
                )
            stop = self.t_end if track.left is None else float(track.left)
            self.check_removal(name, track.left, enter, removals.get(name), times, xy)
            if stop < enter:
                continue
            gone = track.left is not None
            if track.left is None:
                if self.goals and name not in removals:
                    self.check_goal(robot.name, robot.goal, xy[-1])
                # held after the last breakpoint until the end, then the end itself as an
                # instant (a zero-length piece), so that what holds only then is judged too
                bt = np.append(times, [stop, stop]) if stop > times[-1] else np.append(times, stop)
                bxy = np.vstack([xy, np.repeat(xy[-1:], len(bt) - len(times), axis=0)])
            else:
                k = int(np.searchsorted(times, stop, side="left"))
                stop_xy = _interp(times, xy, stop)
                if k < len(times):
                    self.motion_after_left(name, stop, stop_xy, times[k:], xy[k:])
                bt = np.append(times[:k], stop)
                bxy = np.vstack([xy[:k], np.array([stop_xy])])
            if len(bt) < 2:
                bt = np.array([bt[0], bt[0]])
                bxy = np.array([bxy[0], bxy[0]])
            cols[0].append(bt[:-1])
            cols[1].append(bt[1:])
            cols[2].append(bxy[:-1, 0])
            cols[3].append(bxy[:-1, 1])
            cols[4].append(bxy[1:, 0])
            cols[5].append(bxy[1:, 1])
            owners.append(np.full(len(bt) - 1, self.index[name], dtype=np.int64))
            flags = np.zeros(len(bt) - 1, dtype=np.bool_)
            flags[-1] = gone
            gones.append(flags)
        # a declared robot is in the workspace from 0 (unless removed at 0): a plan that leaves
        # it out is not a plan for this scenario; absent event robots never entered, which is
        # a result, not a violation
        for robot in self.sc.robots:
            declared = self.tr.tracks.get(robot.name)
            absent = declared is None or not len(declared.times)
            if absent and removals.get(robot.name, 1.0) > 0.0:
                self.out.add(
                    "presence",
                    (robot.name,),
                    0.0,
                    self.centre(*robot.start),
                    f"robot {robot.name} is declared but absent from the trajectory",
                )
        if self.goals:
            self.check_never_entered(removals)
        # robots removed by an event but never present before it are fine
        if not owners:
            empty = np.empty(0)
            return _Pieces(
                np.empty(0, np.int64), empty, empty, empty, empty, empty, empty, np.empty(0, bool)
            )
        c = [np.concatenate(col).astype(np.float64) for col in cols]
        return _Pieces(
            np.concatenate(owners), c[0], c[1], c[2], c[3], c[4], c[5], np.concatenate(gones)
        )

    def check_goal(self, name: str, goal: tuple[float, float], last: FloatArray) -> None:
        """A robot present at the end must stand on its goal then."""
        x, y = float(last[0]), float(last[1])
        if abs(x - goal[0]) > self.pos_tol or abs(y - goal[1]) > self.pos_tol:
            self.out.add(
                "not-at-goal",
                (name,),
                self.t_end,
                self.centre(x, y),
                f"robot {name} ends at ({x:g}, {y:g}), not on its goal ({goal[0]:g}, {goal[1]:g})",
            )

    def check_never_entered(self, removals: dict[str, float]) -> None:
        """An event robot due by the end, and not removed, that never entered is not at its
        goal (a declared one absent is a presence violation instead)."""
        for robot in self.robots:
            if robot.name in self.declared or robot.name in removals:
                continue
            due = self.entry.get(robot.name, 0.0)
            track = self.tr.tracks.get(robot.name)
            if due <= self.t_end and (track is None or not len(track.times)):
                self.out.add(
                    "not-at-goal",
                    (robot.name,),
                    self.t_end,
                    self.centre(*robot.start),
                    f"robot {robot.name} is due at {due:g} s but never enters",
                )

    def motion_after_left(
        self,
        name: str,
        stop: float,
        stop_xy: tuple[float, float],
        times: FloatArray,
        xy: FloatArray,
    ) -> None:
        """Breakpoints at or after the robot left must not move it."""
        after = np.vstack([np.array([stop_xy]), xy])
        moved = np.flatnonzero(np.abs(np.diff(after, axis=0)).max(axis=1) > self.pos_tol)
        if len(moved):
            i = int(moved[0])
            t_move = stop if i == 0 else float(times[i - 1])
            self.out.add(
                "presence",
                (name,),
                t_move,
                self.centre(*after[i]),
                f"robot {name} moves after it left at {stop:g} s",
            )

    def check_removal(
        self,
        name: str,
        left: float | None,
        enter: float,
        due: float | None,
        times: FloatArray,
        xy: FloatArray,
    ) -> None:
        """A robot leaves exactly when an event removes it, and at no other time."""
        if due is None:
            if left is not None:
                self.out.add(
                    "presence",
                    (name,),
                    left,
                    self.centre(*_interp(times, xy, left)),
                    f"robot {name} leaves at {left:g} s but no event removes it",
                )
            return
        if enter > due + self.t_tol:
            self.out.add(
                "presence",
                (name,),
                enter,
                self.centre(*xy[0]),
                f"robot {name} enters at {enter:g} s, after its removal at {due:g} s",
            )
            return
        if left is None:
            if due > self.t_end + self.t_tol:
                return  # the run ended first (a time limit): that event never came
            self.out.add(
                "presence",
                (name,),
                due,
                self.centre(*_interp(times, xy, due)),
                f"robot {name} is not removed at {due:g} s",
            )
        elif abs(left - due) > self.t_tol:
            t = min(left, due)
            self.out.add(
                "presence",
                (name,),
                t,
                self.centre(*_interp(times, xy, t)),
                f"robot {name} leaves at {left:g} s, its removal is at {due:g} s",
            )

    def check_speed(self, pc: _Pieces) -> None:
        speeds = np.array([self.sc.speed_of(r) for r in self.robots], dtype=np.float64)
        dt = pc.t1 - pc.t0
        step = np.maximum(np.abs(pc.x1 - pc.x0), np.abs(pc.y1 - pc.y0))
        allowed = speeds[pc.robot] * dt
        bad = np.flatnonzero(step > allowed * (1 + REL_TOL) + self.eps)
        for i in bad[_first_per_key(pc.robot[bad], pc.t0[bad])]:
            r = self.robots[int(pc.robot[i])]
            rate = "an instant jump" if dt[i] <= 0 else f"{step[i] / dt[i]:g} px/s"
            self.out.add(
                "too-fast",
                (r.name,),
                float(pc.t0[i]),
                self.centre(float(pc.x0[i]), float(pc.y0[i])),
                f"robot {r.name} moves at {rate}, its speed is {speeds[pc.robot[i]]:g} px/s",
            )

    def check_entry_inside(self, pc: _Pieces) -> None:
        """The workspace test at each robot's entry (afterwards the boundary sweep covers it)."""
        if not len(pc):
            return
        first = np.concatenate(([True], pc.robot[1:] != pc.robot[:-1]))
        idx = np.flatnonzero(first)
        cx, cy = pc.x0[idx] + self.s / 2, pc.y0[idx] + self.s / 2
        inside = _point_in_polygon(cx, cy, self.sc.workspace)
        for i in idx[~inside]:
            name = self.robots[int(pc.robot[i])].name
            self.out.add(
                "outside-workspace",
                (name,),
                float(pc.t0[i]),
                self.centre(float(pc.x0[i]), float(pc.y0[i])),
                f"robot {name} enters outside the workspace",
            )

    # ---------------------------------------------------------------- robot vs robot

    def piece_box(self, pc: _Pieces) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(x lo, x hi, y lo, y hi) of each piece's swept square, clipped to the hashed space."""
        s = self.s
        return (
            self.clip_x(np.minimum(pc.x0, pc.x1)),
            self.clip_x(np.maximum(pc.x0, pc.x1) + s),
            self.clip_y(np.minimum(pc.y0, pc.y1)),
            self.clip_y(np.maximum(pc.y0, pc.y1) + s),
        )

    def grid(
        self,
        pc: _Pieces,
        extra: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
    ) -> tuple[float, float]:
        """Cell size (pixels) and base time bucket (seconds) for the grid hash.

        The cell starts at the robot size and doubles until the pieces' boxes (and the
        `extra` boxes: walls, blocks) replicate into a bounded number of cells. The time
        bucket is the median piece duration, at least 2^-40 of the horizon, so that cell
        indices stay far inside int64.
        """
        c = max(self.s, 1e-9)
        dt = pc.t1 - pc.t0
        pos = dt[dt > 0]
        b = float(np.median(pos)) if len(pos) else 1.0
        b = max(b, self.t_end * 2.0**-40, 1e-12)
        xlo, xhi, ylo, yhi = self.piece_box(pc)
        if extra is not None:
            xlo, xhi = np.concatenate((xlo, extra[0])), np.concatenate((xhi, extra[1]))
            ylo, yhi = np.concatenate((ylo, extra[2])), np.concatenate((yhi, extra[3]))
        for _ in range(200):  # coarsen until the replicated entries fit (a bounded number)
            nx = np.ceil(xhi / c) - np.floor(xlo / c)
            ny = np.ceil(yhi / c) - np.floor(ylo / c)
            if 2.0 * float(np.sum(nx * ny)) <= _MAX_ENTRIES:
                break
            c *= 2
        return c, b

    def candidate_pairs(self, pc: _Pieces, idx: IntArray) -> tuple[IntArray, IntArray]:
        """Pairs of pieces (rows of `pc` among `idx`) whose (t, x, y) boxes share a cell.

        A hierarchical grid: a piece lives at the level whose time bucket (the base bucket
        times 4 to the level) is at least its duration, so it spans at most two buckets there.
        Each level is joined with itself and with every finer piece re-bucketed at that level,
        so a long wait is neither replicated over thousands of buckets nor compared with
        everything.
        """
        c, b = self.grid(pc)
        t0, t1 = pc.t0[idx], pc.t1[idx]
        # an instant at t also lands in the bucket before t, where a piece ending at t is
        t0 = np.where(t1 > t0, t0, t0 - b / 2)
        xlo, xhi, ylo, yhi = (v[idx] for v in self.piece_box(pc))
        cx = _cells(xlo, xhi, c, closed=False)
        cy = _cells(ylo, yhi, c, closed=False)
        ratio = np.maximum((t1 - t0) / b, 1.0)
        level = np.ceil(np.log(ratio) / math.log(4.0) - 1e-9).astype(np.int64)
        level = np.maximum(level, 0)
        level += (t1 - t0) > b * 4.0**level
        out_a: list[IntArray] = []
        out_b: list[IntArray] = []
        for lev in np.unique(level).tolist():
            bucket = b * 4.0**lev
            here = np.flatnonzero(level == lev)
            th = _cells(t0[here], t1[here], bucket, closed=False)
            ia, ib = _self_join(
                [th[0], cx[0][here], cy[0][here]], [th[1], cx[1][here], cy[1][here]]
            )
            out_a.append(here[ia])
            out_b.append(here[ib])
            finer = np.flatnonzero(level < lev)
            if len(finer):
                tf = _cells(t0[finer], t1[finer], bucket, closed=False)
                # the coarse side is the smaller one: it is sorted, the finer side searched
                jc, jf = _cross_join(
                    [th[0], cx[0][here], cy[0][here]],
                    [th[1], cx[1][here], cy[1][here]],
                    [tf[0], cx[0][finer], cy[0][finer]],
                    [tf[1], cx[1][finer], cy[1][finer]],
                )
                out_a.append(here[jc])
                out_b.append(finer[jf])
        a = np.concatenate(out_a) if out_a else np.empty(0, np.int64)
        bb = np.concatenate(out_b) if out_b else np.empty(0, np.int64)
        return idx[a], idx[bb]

    def robot_robot(self, pc: _Pieces) -> None:
        """Pairs of robots whose squares overlap, on common moving intervals and at instants
        (jumps and the end), each pair reported at its first overlap."""
        moving = pc.t1 > pc.t0
        shift = np.maximum(np.abs(pc.x1 - pc.x0), np.abs(pc.y1 - pc.y0))
        instant = ~moving & ((shift > self.pos_tol) | (pc.t0 >= self.t_end - self.t_tol))
        chosen = np.flatnonzero(moving | instant)
        if len(chosen) < 2:
            return
        i, j = self.candidate_pairs(pc, chosen)
        keep = pc.robot[i] != pc.robot[j]
        i, j = i[keep], j[keep]
        both_moving = moving[i] & moving[j]
        self.moving_pairs(pc, i[both_moving], j[both_moving])
        # each instant against the other piece; two instants both ways
        ii, jj = i[~both_moving], j[~both_moving]
        first = instant[ii]
        second = instant[jj]
        a = np.concatenate((ii[first], jj[second]))
        o = np.concatenate((jj[first], ii[second]))
        self.instant_pairs(pc, a, o)

    def report_pairs(
        self,
        pc: _Pieces,
        i: IntArray,
        j: IntArray,
        t_hit: FloatArray,
        mid_x: FloatArray,
        mid_y: FloatArray,
    ) -> None:
        """Report the first overlap of each robot pair among the hits (i, j) at t_hit, with the
        midpoint of the two top-left corners (mid_x, mid_y)."""
        s = self.s
        ri, rj = pc.robot[i], pc.robot[j]
        a, bb = np.minimum(ri, rj), np.maximum(ri, rj)
        keys = a * len(self.robots) + bb
        for k in _first_per_key(keys, t_hit):
            na, nb = self.robots[int(a[k])].name, self.robots[int(bb[k])].name
            self.out.add(
                "robot-robot",
                (na, nb),
                float(t_hit[k]),
                (float(mid_x[k]) + s / 2, float(mid_y[k]) + s / 2),
                f"robots {na} and {nb} overlap",
            )

    def moving_pairs(self, pc: _Pieces, i: IntArray, j: IntArray) -> None:
        """Overlaps of two moving pieces on their common open interval (relative slabs)."""
        lo = np.maximum(pc.t0[i], pc.t0[j])
        hi = np.minimum(pc.t1[i], pc.t1[j])
        keep = hi > lo
        i, j, lo, hi = i[keep], j[keep], lo[keep], hi[keep]
        if not len(i):
            return
        dti, dtj = pc.t1[i] - pc.t0[i], pc.t1[j] - pc.t0[j]
        vxi, vyi = (pc.x1[i] - pc.x0[i]) / dti, (pc.y1[i] - pc.y0[i]) / dti
        vxj, vyj = (pc.x1[j] - pc.x0[j]) / dtj, (pc.y1[j] - pc.y0[j]) / dtj
        xi, yi = pc.x0[i] + (lo - pc.t0[i]) * vxi, pc.y0[i] + (lo - pc.t0[i]) * vyi
        xj, yj = pc.x0[j] + (lo - pc.t0[j]) * vxj, pc.y0[j] + (lo - pc.t0[j]) * vyj
        bound = self.s - self.eps
        ulx, uhx = _slab(xj - xi, vxj - vxi, -bound, bound)
        uly, uhy = _slab(yj - yi, vyj - vyi, -bound, bound)
        enter = np.maximum(np.maximum(ulx, uly), 0.0)
        leave = np.minimum(np.minimum(uhx, uhy), hi - lo)
        h = np.flatnonzero(enter < leave)
        if not len(h):
            return
        e = enter[h]
        mx = (xi[h] + e * vxi[h] + xj[h] + e * vxj[h]) / 2
        my = (yi[h] + e * vyi[h] + yj[h] + e * vyj[h]) / 2
        self.report_pairs(pc, i[h], j[h], lo[h] + e, mx, my)

    def instant_pairs(self, pc: _Pieces, a: IntArray, o: IntArray) -> None:
        """Instants `a` (a jump, swept from its start to its end, or a robot standing at the
        end) against pieces `o` of other robots present at that moment: `o` stands where it
        is then (an instant `o` at its start)."""
        t = pc.t0[a]
        present = (pc.t0[o] <= t) & ((t < pc.t1[o]) | ((t <= pc.t1[o]) & ~pc.gone[o]))
        a, o, t = a[present], o[present], t[present]
        if not len(a):
            return
        ox, oy = pc.at(o, t)
        bound = self.s - self.eps
        wx, wy = pc.x1[a] - pc.x0[a], pc.y1[a] - pc.y0[a]
        ulx, uhx = _slab(pc.x0[a] - ox, wx, -bound, bound)
        uly, uhy = _slab(pc.y0[a] - oy, wy, -bound, bound)
        enter = np.maximum(np.maximum(ulx, uly), 0.0)
        leave = np.minimum(np.minimum(uhx, uhy), 1.0)
        h = np.flatnonzero(enter < leave)
        if not len(h):
            return
        e = enter[h]
        mx = (pc.x0[a][h] + e * wx[h] + ox[h]) / 2
        my = (pc.y0[a][h] + e * wy[h] + oy[h]) / 2
        self.report_pairs(pc, a[h], o[h], t[h], mx, my)

    # ---------------------------------------------------------------- obstacles

    def obstacles(self) -> list[_Obstacle]:
        """Every wall and block with its actual presence, checking it against the events."""
        sc, listed = self.sc, dict(self.tr.obstacles)
        removes: dict[str, float] = {}
        items: list[tuple[str, Wall | None, Block | None, float | None]] = []
        for i, w in enumerate(sc.walls):
            items.append((w.name if w.name is not None else f"wall#{i}", w, None, None))
        for i, bl in enumerate(sc.blocks):
            items.append((bl.name if bl.name is not None else f"block#{i}", None, bl, None))
        for ei, e in enumerate(sc.events):
            act = e.action
            if isinstance(act, AddWall):
                label = act.wall.name if act.wall.name is not None else f"@{ei}"
                items.append((label, act.wall, None, e.time))
            elif isinstance(act, AddBlock):
                label = act.block.name if act.block.name is not None else f"@{ei}"
                items.append((label, None, act.block, e.time))
            elif isinstance(act, RemoveObstacle):
                removes.setdefault(act.name, e.time)
        out: list[_Obstacle] = []
        known: set[str] = set()
        for label, wall, block, t_add in items:
            known.add(label)
            t_rem = removes.get(label, math.inf)
            touched = t_add is not None or label in removes
            if label in listed and touched:
                raw = [(a, math.inf if b is None else b) for a, b in listed[label]]
            elif t_add is not None:
                raw = []  # never raised
            else:
                raw = [(0.0, math.inf)]
                if label in listed:
                    self.check_listing_covers(
                        label, listed[label], self.obstacle_point(wall, block)
                    )
            spans = sorted((a, b) for a, b in raw if b >= a)
            out.append(_Obstacle(label, wall, block, spans, t_add is not None))
            where = self.obstacle_point(wall, block)
            start = 0.0 if t_add is None else t_add
            for a, b in spans:
                if a < start - self.t_tol:
                    self.out.add(
                        "presence",
                        (label,),
                        a,
                        where,
                        f"{label} stands at {a:g} s, before its add event at {start:g} s",
                    )
                # nothing after the trajectory's end is judged: a removal due after a run
                # that ended early (a time limit) has not happened yet
                if min(b, self.t_end) > t_rem + self.t_tol:
                    self.out.add(
                        "presence",
                        (label,),
                        t_rem,
                        where,
                        f"{label} still stands after its removal at {t_rem:g} s",
                    )
            # once standing it must stay until its removal (a top-level one from time 0)
            must_from = spans[0][0] if (t_add is not None and spans) else start
            must_to = min(t_rem, self.t_end)
            if t_add is None or spans:
                gap = self.first_gap(spans, must_from, must_to)
                if gap is not None:
                    self.out.add(
                        "presence",
                        (label,),
                        gap,
                        where,
                        f"{label} is missing at {gap:g} s, before its removal",
                    )
        for label, spans_listed in listed.items():
            if label not in known and spans_listed:
                self.out.add(
                    "presence",
                    (label,),
                    float(spans_listed[0][0]),
                    (0.0, 0.0),
                    f"{label} is not a wall or block of the scenario",
                )
        return out

    def check_listing_covers(
        self, label: str, spans: list[tuple[float, float | None]], where: tuple[float, float]
    ) -> None:
        full = [(a, math.inf if b is None else b) for a, b in spans]
        gap = self.first_gap(sorted(full), 0.0, self.t_end)
        if gap is not None:
            self.out.add(
                "presence",
                (label,),
                gap,
                where,
                f"{label} has no events yet is missing at {gap:g} s",
            )

    def first_gap(self, spans: list[tuple[float, float]], a: float, b: float) -> float | None:
        """The first moment in [a, b] not covered by the sorted spans, or None."""
        t = a
        for lo, hi in spans:
            if lo > t + self.t_tol:
                break
            t = max(t, hi)
        return t if t < b - self.t_tol else None

    @staticmethod
    def obstacle_point(wall: Wall | None, block: Block | None) -> tuple[float, float]:
        if wall is not None:
            return wall.points[0]
        if block is not None:
            x0, y0, x1, y1 = block.bounds
            return ((x0 + x1) / 2, (y0 + y1) / 2)
        return (0.0, 0.0)

    def static_obstacles(self, pc: _Pieces, obstacles: list[_Obstacle]) -> None:
        """Robots against walls, blocks and the workspace boundary, swept along each piece."""
        if not len(pc):
            return
        # segments: (ax, ay, bx, by, ws, we, owner, raised) ; owner -1 for the workspace
        seg_rows: list[tuple[float, float, float, float, float, float, int, bool]] = []
        rect_rows: list[tuple[float, float, float, float, float, float, int, bool]] = []
        ws_poly = self.sc.workspace
        for k in range(len(ws_poly)):
            (ax, ay), (bx, by) = ws_poly[k], ws_poly[(k + 1) % len(ws_poly)]
            seg_rows.append((ax, ay, bx, by, -math.inf, math.inf, -1, False))
        for oi, ob in enumerate(obstacles):
            for n, (a, b) in enumerate(ob.intervals):
                raised = ob.raised_by_event or n > 0
                if ob.wall is not None:
                    for (ax, ay), (bx, by) in ob.wall.segments():
                        seg_rows.append((ax, ay, bx, by, a, b, oi, raised))
                if ob.block is not None:
                    x0, y0, x1, y1 = ob.block.bounds
                    if x1 > x0 and y1 > y0:
                        rect_rows.append((x0, y0, x1, y1, a, b, oi, raised))
        seg = np.array([r[:6] for r in seg_rows], dtype=np.float64).reshape(-1, 6)
        rc = np.array([r[:6] for r in rect_rows], dtype=np.float64).reshape(-1, 6)
        seg_box = (
            self.clip_x(np.minimum(seg[:, 0], seg[:, 2])),
            self.clip_x(np.maximum(seg[:, 0], seg[:, 2])),
            self.clip_y(np.minimum(seg[:, 1], seg[:, 3])),
            self.clip_y(np.maximum(seg[:, 1], seg[:, 3])),
        )
        rect_box = (
            self.clip_x(rc[:, 0]),
            self.clip_x(rc[:, 2]),
            self.clip_y(rc[:, 1]),
            self.clip_y(rc[:, 3]),
        )
        extra = tuple(np.concatenate((a, b)) for a, b in zip(seg_box, rect_box, strict=True))
        c, _ = self.grid(pc, extra)  # type: ignore[arg-type]
        px_lo, px_hi, py_lo, py_hi = self.piece_box(pc)
        pcx = _cells(px_lo, px_hi, c, closed=False)
        pcy = _cells(py_lo, py_hi, c, closed=False)
        if seg_rows:
            owner = np.array([r[6] for r in seg_rows], dtype=np.int64)
            seg_raised = np.array([r[7] for r in seg_rows], dtype=np.bool_)
            sx = _cells(seg_box[0], seg_box[1], c, closed=True)
            sy = _cells(seg_box[2], seg_box[3], c, closed=True)
            ip, ig = _cross_join([pcx[0], pcy[0]], [pcx[1], pcy[1]], [sx[0], sy[0]], [sx[1], sy[1]])
            self.sweep_hits(pc, ip, ig, seg, owner, seg_raised, obstacles, rect=False)
        if rect_rows:
            owner = np.array([r[6] for r in rect_rows], dtype=np.int64)
            rect_raised = np.array([r[7] for r in rect_rows], dtype=np.bool_)
            rx = _cells(rect_box[0], rect_box[1], c, closed=False)
            ry = _cells(rect_box[2], rect_box[3], c, closed=False)
            ip, ig = _cross_join([pcx[0], pcy[0]], [pcx[1], pcy[1]], [rx[0], ry[0]], [rx[1], ry[1]])
            self.sweep_hits(pc, ip, ig, rc, owner, rect_raised, obstacles, rect=True)

    def sweep_hits(
        self,
        pc: _Pieces,
        ip: IntArray,
        ig: IntArray,
        geo: FloatArray,
        owner: IntArray,
        raised: BoolArray,
        obstacles: list[_Obstacle],
        *,
        rect: bool,
    ) -> None:
        s, eps = self.s, self.eps
        t0, t1 = pc.t0[ip], pc.t1[ip]
        ws, we = geo[ig, 4], geo[ig, 5]
        lo, hi = np.maximum(t0, ws), np.minimum(t1, we)
        jump = t1 <= t0
        # an instant meets an obstacle standing at that moment: presence is [raised, removed)
        keep = np.where(jump, (t0 >= ws) & (t0 < we), hi > lo)
        ip, ig, lo, hi, jump = ip[keep], ig[keep], lo[keep], hi[keep], jump[keep]
        if not len(ip):
            return
        qx0, qy0 = pc.at(ip, lo)
        qx1, qy1 = pc.at(ip, hi)
        qx0 = np.where(jump, pc.x0[ip], qx0)
        qy0 = np.where(jump, pc.y0[ip], qy0)
        qx1 = np.where(jump, pc.x1[ip], qx1)
        qy1 = np.where(jump, pc.y1[ip], qy1)
        g = geo[ig]
        if not rect:
            # cheap exact pre-filter: the swept square's open box must meet the segment's box
            # (this drops robots sliding along axis-parallel walls before the costly test)
            near = (
                (np.minimum(qx0, qx1) + eps < np.maximum(g[:, 0], g[:, 2]))
                & (np.maximum(qx0, qx1) + s - eps > np.minimum(g[:, 0], g[:, 2]))
                & (np.minimum(qy0, qy1) + eps < np.maximum(g[:, 1], g[:, 3]))
                & (np.maximum(qy0, qy1) + s - eps > np.minimum(g[:, 1], g[:, 3]))
            )
            sel = np.flatnonzero(near)
            ip, ig, lo, hi, g = ip[sel], ig[sel], lo[sel], hi[sel], g[sel]
            qx0, qy0, qx1, qy1 = qx0[sel], qy0[sel], qx1[sel], qy1[sel]
        if rect:
            ulx, uhx = _slab(qx0, qx1 - qx0, g[:, 0] - s + eps, g[:, 2] - eps)
            uly, uhy = _slab(qy0, qy1 - qy0, g[:, 1] - s + eps, g[:, 3] - eps)
            u = np.maximum(np.maximum(ulx, uly), 0.0)
            hit = u < np.minimum(np.minimum(uhx, uhy), 1.0)
        else:
            hit, u = _first_segment_hit(
                qx0, qy0, qx1, qy1, s, eps, g[:, 0], g[:, 1], g[:, 2], g[:, 3]
            )
        h = np.flatnonzero(hit)
        if not len(h):
            return
        t_hit = lo[h] + u[h] * (hi[h] - lo[h])
        xh = qx0[h] + u[h] * (qx1[h] - qx0[h])
        yh = qy0[h] + u[h] * (qy1[h] - qy0[h])
        rob = pc.robot[ip[h]]
        own = owner[ig[h]]
        keys = rob * (len(obstacles) + 1) + (own + 1)
        for k in _first_per_key(keys, t_hit):
            name = self.robots[int(rob[k])].name
            where = self.centre(float(xh[k]), float(yh[k]))
            if own[k] < 0:
                self.out.add(
                    "outside-workspace",
                    (name,),
                    float(t_hit[k]),
                    where,
                    f"robot {name} leaves the workspace",
                )
            else:
                label = obstacles[int(own[k])].label
                kind = "robot-block" if rect else "robot-wall"
                what = "overlaps block" if rect else "crosses wall"
                self.out.add(
                    kind, (name, label), float(t_hit[k]), where, f"robot {name} {what} {label}"
                )
        # an obstacle raised while a robot overlaps it: the hit is at the start of its span
        at_raise = raised[ig[h]] & (np.abs(t_hit - geo[ig[h], 4]) <= self.t_tol)
        for k in np.flatnonzero(at_raise):
            name = self.robots[int(rob[k])].name
            label = obstacles[int(own[k])].label
            self.out.add(
                "presence",
                (label, name),
                float(t_hit[k]),
                self.centre(float(xh[k]), float(yh[k])),
                f"{label} is raised at {float(t_hit[k]):g} s while robot {name} overlaps it",
            )

    def run(self) -> list[Violation]:
        pc = self.robot_pieces()
        self.check_speed(pc)
        self.check_entry_inside(pc)
        obstacles = self.obstacles()
        self.static_obstacles(pc, obstacles)
        self.robot_robot(pc)
        return self.out.result()


def verify(scenario: Scenario, trajectory: Trajectory, *, goals: bool = False) -> list[Violation]:
    """Every violation of `trajectory` against `scenario`, earliest first.

    Each (kind, subjects) appears once, at the first moment it happens. Kinds: robot-robot,
    robot-wall, robot-block, outside-workspace, too-fast, wrong-start, presence, not-at-goal.
    An empty list means the motion is valid. With `goals` the trajectory is judged completely
    (what ``robomove verify`` does): every robot present at the end must also stand on its
    goal, and every event robot due by then must have entered ("not-at-goal"); without it the
    run's results report arrival (robomove.results), and the checker the motion.

    Raises CheckTooLarge (a RobomoveError) for a trajectory beyond the checker's limits.

    >>> from robomove.model import Robot, Scenario
    >>> from robomove.trajectory import Track, Trajectory
    >>> sc = Scenario(workspace=((0, 0), (200, 0), (200, 200), (0, 200)),
    ...               robots=(Robot("a", (0, 0), (100, 0)), Robot("b", (100, 0), (0, 0))))
    >>> head_on = Trajectory({"a": Track("a", [0, 5], [[0, 0], [100, 0]]),
    ...                       "b": Track("b", [0, 5], [[100, 0], [0, 0]])}, {}, 5.0)
    >>> [(v.kind, v.subjects, round(v.time, 6)) for v in verify(sc, head_on)]
    [('robot-robot', ('a', 'b'), 2.0)]
    >>> side_by_side = Trajectory({"a": Track("a", [0, 5], [[0, 0], [100, 0]]),
    ...                            "b": Track("b", [0, 5], [[100, 20], [0, 20]])}, {}, 5.0)
    >>> verify(sc, side_by_side)  # b starts off its start (100, 0): only that is wrong
    [Violation(kind='wrong-start', subjects=('b',), time=0.0, where=(110.0, 30.0))]
    """
    return _Checker(scenario, trajectory, goals=goals).run()


__all__ = ["KINDS", "REL_TOL", "CheckTooLarge", "Violation", "overlap_tolerance", "verify"]
