"""The lattice of free robot positions and its moves, built from the geometry.

Positions sit at multiples of the pitch ``grid`` (aligned to (0, 0)): a position is a node when
the robot's closed square there lies inside the workspace polygon and meets no present wall
(in its open interior) or block (with positive area). Two 4-neighbours are joined by a move when
the area the square sweeps between them is clear in the same sense. The result is a
`robomove.mapf.graph.GridGraph` whose `right_angle_follow` flag is ``pitch >= 2 * robot_size``
(the derivation is in docs/planners.md and in `right_angle_follow_is_safe`).

Why this is fast: blocks and axis-parallel walls (the common case, thousands of them on an
imported map) are rasterised exactly onto the lattice with integer range arithmetic and 2-d
prefix sums, so their cost is O(obstacles + positions). Only the workspace polygon and oblique
walls go through the vectorised predicates of robomove.geometry.

Robots whose start or goal is not a node are joined to the nearest position (each coordinate
rounded to the nearest multiple of the pitch) by a short straight leg, checked against the
same obstacles; `Lattice.anchor` does that and raises PlanningError when it cannot.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from robomove import geometry
from robomove.errors import PlanningError
from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray
from robomove.model import Block, Point, Scenario, Wall

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["Lattice", "LatticeTimeout", "build_lattice", "right_angle_follow_is_safe"]

# the lattices kept for reuse (the most recently used)
_CACHE_SIZE = 16
# the geometric predicates run over at most this many positions between looks at the clock
_CHUNK = 1 << 18


class LatticeTimeout(Exception):
    """The deadline passed while the lattice was laid out (the planners turn it into status
    ``timeout``)."""

    def __init__(self, cells: int, doing: str = "laid out") -> None:
        super().__init__(
            f"the time limit ran out while the lattice of {cells:,} positions was {doing}; "
            "hint: give more time (--time-limit), or make `grid` larger"
        )
        self.cells = cells


def right_angle_follow_is_safe(pitch: float, size: float) -> bool:
    """Whether a robot may enter a node in the same step that another leaves it at a right angle.

    Leader at v moving east: (t p, 0); follower from north of v moving south: (0, t p - p). The
    squares overlap iff t p < s and p - t p < s, i.e. for t in ((p - s)/p, s/p): an interval
    that is empty exactly when p >= 2 s.

    >>> right_angle_follow_is_safe(20, 20), right_angle_follow_is_safe(40, 20)
    (False, True)
    """
    return pitch >= 2 * size


@dataclass(eq=False)
class Lattice:
    """The lattice for one set of present walls and blocks.

    `graph` is the discrete world (node ids, moves). Graph cell (col, row) is the position
    ``((kx0 + col) * pitch, (ky0 + row) * pitch)``; `positions[v]` is node v's top-left corner.
    The obstacle arrays are kept for checking the legs of off-lattice robots.
    """

    graph: GridGraph
    pitch: float
    size: float
    kx0: int
    ky0: int
    positions: FloatArray
    polygon: tuple[Point, ...]
    segments: FloatArray = field(repr=False)
    rects: FloatArray = field(repr=False)

    def position(self, v: int) -> Point:
        """Top-left corner of node v."""
        x, y = self.positions[v]
        return (float(x), float(y))

    def nearest_cell(self, p: Point) -> tuple[int, int]:
        """Lattice multiples (kx, ky) nearest to p (halves round up, so translation by a pitch
        shifts the answer by one: squares that do not overlap stay on distinct positions when
        the pitch equals the robot size)."""
        return (math.floor(p[0] / self.pitch + 0.5), math.floor(p[1] / self.pitch + 0.5))

    def node_of_cell(self, kx: int, ky: int) -> int:
        """The node at lattice multiples (kx, ky), or -1 when that position is not free."""
        col, row = kx - self.kx0, ky - self.ky0
        rows, cols = self.graph.shape
        if 0 <= row < rows and 0 <= col < cols:
            return int(self.graph.index[row, col])
        return -1

    def node_at(self, p: Point) -> int:
        """The node whose position is p (up to rounding noise), or -1."""
        v = self.node_of_cell(*self.nearest_cell(p))
        if v < 0:
            return -1
        x, y = self.positions[v]
        tol = 1e-9 * max(1.0, self.pitch)
        return v if abs(x - p[0]) <= tol and abs(y - p[1]) <= tol else -1

    def leg_clear(self, p0: Point, p1: Point) -> bool:
        """Whether a square moving straight from p0 to p1 stays in the workspace and meets no
        wall or block (robomove.geometry's swept tests, on the obstacles near the leg)."""
        s = self.size
        lo_x, hi_x = min(p0[0], p1[0]), max(p0[0], p1[0]) + s
        lo_y, hi_y = min(p0[1], p1[1]), max(p0[1], p1[1]) + s
        if not geometry.swept_square_in_polygon(p0, p1, s, self.polygon):
            return False
        seg = self.segments
        if len(seg):
            near = (
                (np.minimum(seg[:, 0], seg[:, 2]) <= hi_x)
                & (np.maximum(seg[:, 0], seg[:, 2]) >= lo_x)
                & (np.minimum(seg[:, 1], seg[:, 3]) <= hi_y)
                & (np.maximum(seg[:, 1], seg[:, 3]) >= lo_y)
            )
            for ax, ay, bx, by in seg[near].tolist():
                if geometry.swept_square_meets_segment(p0, p1, s, (ax, ay), (bx, by)):
                    return False
        rc = self.rects
        if len(rc):
            near = (rc[:, 0] < hi_x) & (rc[:, 2] > lo_x) & (rc[:, 1] < hi_y) & (rc[:, 3] > lo_y)
            for x0, y0, x1, y1 in rc[near].tolist():
                if geometry.swept_square_meets_rect(p0, p1, s, (x0, y0, x1, y1)):
                    return False
        return True

    def anchor(self, name: str, p: Point, what: str) -> int:
        """The node a robot at p is joined to (p itself when p is a node).

        Raises PlanningError naming the robot when the nearest position is not free or the
        straight leg to it is blocked. `what` says which point this is ("start", "goal",
        "position") for the message.
        """
        v = self.node_at(p)
        if v >= 0:
            return v
        kx, ky = self.nearest_cell(p)
        v = self.node_of_cell(kx, ky)
        target = (kx * self.pitch, ky * self.pitch)
        hint = "hint: move the robot, or change `grid` (the lattice pitch)"
        if v < 0:
            raise PlanningError(
                f"robot {name}: its {what} ({_fmt(p)}) is off the lattice and the nearest "
                f"lattice position ({_fmt(target)}) is not free; {hint}"
            )
        if not self.leg_clear(p, self.position(v)):
            raise PlanningError(
                f"robot {name}: the straight leg from its {what} ({_fmt(p)}) to the nearest "
                f"lattice position ({_fmt(target)}) is blocked; {hint}"
            )
        return v


def _fmt(p: Point) -> str:
    return f"{p[0]:g}, {p[1]:g}"


def build_lattice(
    scenario: Scenario,
    walls: Sequence[Wall],
    blocks: Sequence[Block],
    *,
    deadline: float | None = None,
) -> Lattice:
    """The lattice of `scenario`'s workspace with these walls and blocks present.

    Cached per (workspace, robot size, pitch, walls, blocks): a replanning event that does not
    change the obstacles reuses the lattice. With `deadline` (a time.monotonic() value), raises
    LatticeTimeout once it has passed while the lattice is laid out (looked at between steps
    and every `_CHUNK` positions of the geometric tests; a lattice found in the cache is
    returned whatever the time).
    """
    key = (
        tuple(scenario.workspace),
        float(scenario.robot_size),
        float(scenario.grid),
        tuple(walls),
        tuple(blocks),
    )
    with _LOCK:
        hit = _LATTICES.get(key)
        if hit is not None:
            _LATTICES.move_to_end(key)
            return hit
    lattice = _build(*key, deadline=deadline)
    with _LOCK:
        _LATTICES[key] = lattice
        while len(_LATTICES) > _CACHE_SIZE:
            _LATTICES.popitem(last=False)
    return lattice


_LatticeKey = tuple[tuple[Point, ...], float, float, tuple[Wall, ...], tuple[Block, ...]]
_LATTICES: OrderedDict[_LatticeKey, Lattice] = OrderedDict()
_LOCK = threading.Lock()


class _Clock:
    """Raises LatticeTimeout for a lattice of `cells` positions once `deadline` has passed."""

    def __init__(self, deadline: float | None, cells: int) -> None:
        self.deadline, self.cells = deadline, cells

    def check(self) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise LatticeTimeout(self.cells)


def _build(
    polygon: tuple[Point, ...],
    size: float,
    pitch: float,
    walls: tuple[Wall, ...],
    blocks: tuple[Block, ...],
    *,
    deadline: float | None,
) -> Lattice:
    segs = [(a[0], a[1], b[0], b[1]) for w in walls for a, b in w.segments()]
    segments = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
    rects = np.asarray([b.bounds for b in blocks], dtype=np.float64).reshape(-1, 4)
    axis = (segments[:, 0] == segments[:, 2]) | (segments[:, 1] == segments[:, 3])
    # an axis-parallel segment meets a square's open interior exactly when the degenerate
    # rectangle spanning it passes the open-interval overlap test used for blocks
    flat = np.stack(
        [
            np.minimum(segments[axis, 0], segments[axis, 2]),
            np.minimum(segments[axis, 1], segments[axis, 3]),
            np.maximum(segments[axis, 0], segments[axis, 2]),
            np.maximum(segments[axis, 1], segments[axis, 3]),
        ],
        axis=1,
    )
    solid = np.concatenate([rects, flat]) if len(flat) else rects
    oblique = segments[~axis]

    xs = [p[0] for p in polygon]
    ys = [p[1] for p in polygon]
    kx0 = math.ceil(min(xs) / pitch)
    ky0 = math.ceil(min(ys) / pitch)
    cols = max(0, math.floor((max(xs) - size) / pitch) - kx0 + 1)
    rows = max(0, math.floor((max(ys) - size) / pitch) - ky0 + 1)
    gx = (kx0 + np.arange(cols)) * pitch
    gy = (ky0 + np.arange(rows)) * pitch
    px = np.broadcast_to(gx[None, :], (rows, cols))
    py = np.broadcast_to(gy[:, None], (rows, cols))
    clock = _Clock(deadline, rows * cols)
    clock.check()

    def squares_ok(mask: BoolArray, dx: float, dy: float) -> BoolArray:
        """Among positions `mask`, those whose square shifted by (dx, dy) is in the polygon
        and meets no oblique wall (`_CHUNK` positions at a time, the clock looked at in
        between)."""
        out = mask.copy()
        if not out.any():
            return out
        pts = np.stack([px[out] + dx, py[out] + dy], axis=1)
        ok = np.empty(len(pts), dtype=bool)
        for lo in range(0, len(pts), _CHUNK):
            part = pts[lo : lo + _CHUNK]
            good = geometry.squares_in_polygon(part, size, polygon)
            if len(oblique):
                good &= ~geometry.squares_meet_segments(part, size, oblique)
            ok[lo : lo + _CHUNK] = good
            clock.check()
        out[out] = ok
        return out

    raster = _Raster(solid, pitch, kx0, ky0, cols, rows)
    free = ~raster.hits(size, size) if len(solid) else np.ones((rows, cols), dtype=bool)
    clock.check()
    free = squares_ok(free, 0.0, 0.0)

    blocked = np.zeros((rows, cols, 4), dtype=bool)
    for direction, (dc, dr) in ((0, (1, 0)), (2, (0, 1))):  # E and S; W and N mirror them
        both = np.zeros((rows, cols), dtype=bool)
        both[: rows - dr, : cols - dc] = free[: rows - dr, : cols - dc] & free[dr:, dc:]
        clear = both.copy()
        if len(solid):
            clear &= ~raster.hits(size + dc * pitch, size + dr * pitch)
            clock.check()
        # the end squares are already checked; squares in between cover the swept rectangle
        # (closed cover for the polygon needs steps <= size, open cover for walls < size)
        steps = max(1, math.ceil(pitch / (size / 2)))
        for k in range(1, steps):
            off = pitch * k / steps
            clear = squares_ok(clear, dc * off, dr * off)
        bad = both & ~clear
        blocked[:, :, direction] = bad
        mirrored = np.zeros((rows, cols), dtype=bool)
        mirrored[dr:, dc:] = bad[: rows - dr, : cols - dc]
        blocked[:, :, direction + 1] = mirrored

    clock.check()
    try:
        graph = GridGraph.from_free(
            free,
            blocked_moves=blocked,
            right_angle_follow=right_angle_follow_is_safe(pitch, size),
            deadline=deadline,
        )
    except GraphTimeout:
        raise LatticeTimeout(rows * cols) from None
    cells: IntArray = graph.cells
    positions = np.stack([(kx0 + cells[:, 0]) * pitch, (ky0 + cells[:, 1]) * pitch], axis=1).astype(
        np.float64
    )
    return Lattice(graph, pitch, size, kx0, ky0, positions, polygon, segments, rects)


class _Raster:
    """Exact rasterisation of rectangles (x0, y0, x1, y1) onto the lattice positions.

    A box [k p, k p + w] x [j p, j p + h] overlaps a rectangle with positive area iff
    k p < x1 and k p + w > x0 (and likewise in y): an integer range of k per rectangle,
    painted with a 2-d difference array.
    """

    def __init__(
        self, rects: FloatArray, pitch: float, kx0: int, ky0: int, cols: int, rows: int
    ) -> None:
        self.rects, self.pitch = rects, pitch
        self.kx0, self.ky0, self.cols, self.rows = kx0, ky0, cols, rows

    def hits(self, w: float, h: float) -> BoolArray:
        """(rows, cols): whether the w x h box at each position overlaps some rectangle."""
        r, p = self.rects, self.pitch
        c_lo = np.floor((r[:, 0] - w) / p).astype(np.int64) + 1 - self.kx0
        c_hi = np.ceil(r[:, 2] / p).astype(np.int64) - 1 - self.kx0
        r_lo = np.floor((r[:, 1] - h) / p).astype(np.int64) + 1 - self.ky0
        r_hi = np.ceil(r[:, 3] / p).astype(np.int64) - 1 - self.ky0
        c_lo, r_lo = np.maximum(c_lo, 0), np.maximum(r_lo, 0)
        c_hi, r_hi = np.minimum(c_hi, self.cols - 1), np.minimum(r_hi, self.rows - 1)
        keep = (c_lo <= c_hi) & (r_lo <= r_hi) & (r[:, 0] < r[:, 2]) & (r[:, 1] < r[:, 3])
        keep |= (c_lo <= c_hi) & (r_lo <= r_hi) & ((r[:, 0] == r[:, 2]) ^ (r[:, 1] == r[:, 3]))
        c_lo, c_hi, r_lo, r_hi = c_lo[keep], c_hi[keep], r_lo[keep], r_hi[keep]
        diff = np.zeros((self.rows + 1, self.cols + 1), dtype=np.int64)
        np.add.at(diff, (r_lo, c_lo), 1)
        np.add.at(diff, (r_lo, c_hi + 1), -1)
        np.add.at(diff, (r_hi + 1, c_lo), -1)
        np.add.at(diff, (r_hi + 1, c_hi + 1), 1)
        out: BoolArray = np.cumsum(np.cumsum(diff, axis=0), axis=1)[: self.rows, : self.cols] > 0
        return out
