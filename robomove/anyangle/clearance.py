"""Which straight moves of a robot's square stay clear of the world that stands still.

`StaticWorld` holds the workspace polygon's edges, the walls' segments and the blocks'
rectangles present in one problem, and answers for many moves at once (numpy, one row per
move) whether the square swept from ``p0`` to ``p1`` stays in the workspace and meets no wall
or block. The semantics are those of robomove.geometry's swept predicates (touching is clean):
the same separating-axis tests, broadcast over moves x obstacles. The start square of every
move is a position the robot already holds legally, so the workspace test needs no
point-in-polygon step: a swept region that starts inside and meets no edge stays inside.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from robomove.model import Block, Point, Wall

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["StaticWorld"]


def _separated(
    lo: FloatArray, hi: FloatArray, plo: FloatArray, phi: FloatArray, axis_ok: BoolArray
) -> BoolArray:
    """Weak separation of two projections [lo, hi] and [plo, phi] along valid axes."""
    return axis_ok & ((phi <= lo) | (hi <= plo))


def _hull_projection(
    d0x: FloatArray, d0y: FloatArray, d1x: FloatArray, d1y: FloatArray, size: float,
    ux: FloatArray, uy: FloatArray,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Projection onto (ux, uy) of the hull of the squares at d0 and d1 (top-left corners)."""
    c0 = ux * d0x + uy * d0y
    c1 = ux * d1x + uy * d1y
    lo = np.minimum(c0, c1) + (np.minimum(0.0, ux) + np.minimum(0.0, uy)) * size
    hi = np.maximum(c0, c1) + (np.maximum(0.0, ux) + np.maximum(0.0, uy)) * size
    return lo, hi


def swept_hits_segments(
    p0: FloatArray, p1: FloatArray, size: float, segments: FloatArray
) -> BoolArray:
    """For each move (rows of `p0`, `p1`): whether its swept square has any segment (rows
    ax, ay, bx, by) in its open interior; geometry.swept_square_meets_segment broadcast.

    >>> import numpy as np
    >>> p0 = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    >>> p1 = np.array([[40.0, 0.0], [40.0, 40.0], [10.0, 0.0]])
    >>> swept_hits_segments(p0, p1, 20, np.array([[30.0, -10.0, 30.0, 30.0]])).tolist()
    [True, True, False]
    >>> swept_hits_segments(p0[:1], p1[:1], 20, np.array([[0.0, 20.0, 60.0, 20.0]])).tolist()
    [False]
    """
    if not len(segments) or not len(p0):
        return np.zeros(len(p0), dtype=np.bool_)
    hits = _segment_pair_hits(p0[:, None, :], p1[:, None, :], size, segments[None, :, :])
    return np.asarray(hits.any(axis=1), dtype=np.bool_)


def _segment_pair_hits(
    p0: FloatArray, p1: FloatArray, size: float, segments: FloatArray
) -> BoolArray:
    """`swept_hits_segments` per pair of move and segment, the arrays broadcast together."""
    ax, ay = segments[..., 0], segments[..., 1]
    ex, ey = segments[..., 2] - ax, segments[..., 3] - ay
    d0x, d0y = p0[..., 0] - ax, p0[..., 1] - ay
    d1x, d1y = p1[..., 0] - ax, p1[..., 1] - ay
    mx, my = d1x - d0x, d1y - d0y
    one, zero = np.ones_like(d0x), np.zeros_like(d0x)
    axes = ((one, zero), (zero, one), (-my + zero, mx + zero), (-ey + zero, ex + zero))
    free = np.zeros(d0x.shape, dtype=np.bool_)
    for ux, uy in axes:
        lo, hi = _hull_projection(d0x, d0y, d1x, d1y, size, ux, uy)
        se = ux * ex + uy * ey
        free |= _separated(lo, hi, np.minimum(0.0, se), np.maximum(0.0, se), (ux != 0) | (uy != 0))
    return np.asarray(~free, dtype=np.bool_)


def swept_hits_rects(p0: FloatArray, p1: FloatArray, size: float, rects: FloatArray) -> BoolArray:
    """For each move: whether its swept square overlaps any rectangle (rows x0, y0, x1, y1)
    with positive area; geometry.swept_square_meets_rect broadcast.

    >>> import numpy as np
    >>> p0 = np.zeros((3, 2))
    >>> p1 = np.array([[60.0, 0.0], [40.0, 40.0], [40.0, 40.0]])
    >>> r = np.array([[30.0, 0.0, 40.0, 20.0]])
    >>> swept_hits_rects(p0, p1, 20, r).tolist()
    [True, True, True]
    >>> swept_hits_rects(p0[1:], p1[1:], 20, np.array([[30.0, 0.0, 40.0, 10.0]])).tolist()
    [False, False]
    """
    if not len(rects) or not len(p0):
        return np.zeros(len(p0), dtype=np.bool_)
    hits = _rect_pair_hits(p0[:, None, :], p1[:, None, :], size, rects[None, :, :])
    return np.asarray(hits.any(axis=1), dtype=np.bool_)


def _rect_pair_hits(p0: FloatArray, p1: FloatArray, size: float, rects: FloatArray) -> BoolArray:
    """`swept_hits_rects` per pair of move and rectangle, the arrays broadcast together."""
    x0, y0 = rects[..., 0], rects[..., 1]
    w, h = rects[..., 2] - x0, rects[..., 3] - y0
    d0x, d0y = p0[..., 0] - x0, p0[..., 1] - y0
    d1x, d1y = p1[..., 0] - x0, p1[..., 1] - y0
    mx, my = d1x - d0x, d1y - d0y
    zero = np.zeros_like(d0x)
    free = np.zeros(d0x.shape, dtype=np.bool_) | ~((w > 0) & (h > 0))
    for ux, uy in ((zero + 1.0, zero), (zero, zero + 1.0), (-my + zero, mx + zero)):
        lo, hi = _hull_projection(d0x, d0y, d1x, d1y, size, ux, uy)
        # the rectangle's corners relative to (x0, y0): (0,0), (w,0), (0,h), (w,h)
        pa, pb, pc = ux * w, uy * h, ux * w + uy * h
        plo = np.minimum(np.minimum(0.0, pa), np.minimum(pb, pc))
        phi = np.maximum(np.maximum(0.0, pa), np.maximum(pb, pc))
        free |= _separated(lo, hi, plo, phi, (ux != 0) | (uy != 0))
    return np.asarray(~free, dtype=np.bool_)


class StaticWorld:
    """The workspace edges, wall segments and blocks of one problem, for swept-square tests."""

    def __init__(
        self,
        polygon: Sequence[Point],
        walls: Sequence[Wall],
        blocks: Sequence[Block],
        size: float,
    ) -> None:
        self.polygon: tuple[Point, ...] = tuple(polygon)
        n = len(polygon)
        edges = [(*polygon[i], *polygon[(i + 1) % n]) for i in range(n)]
        segs = edges + [(a[0], a[1], b[0], b[1]) for w in walls for a, b in w.segments()]
        self.segments: FloatArray = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
        self.rects: FloatArray = np.asarray([b.bounds for b in blocks], dtype=np.float64)
        self.rects = self.rects.reshape(-1, 4)
        self.size = float(size)
        # the straight moves judged so far, (x0, y0, x1, y1) -> clear, filled by the callers
        self.judged: dict[tuple[float, float, float, float], bool] = {}
        s = self.segments
        self._seg_box = np.stack(
            [
                np.minimum(s[:, 0], s[:, 2]),
                np.minimum(s[:, 1], s[:, 3]),
                np.maximum(s[:, 0], s[:, 2]),
                np.maximum(s[:, 1], s[:, 3]),
            ],
            axis=1,
        )

    def clear(self, p0: npt.ArrayLike, p1: npt.ArrayLike) -> BoolArray:
        """For each move p0[i] -> p1[i] (shape (m, 2)): whether the swept square is clean.

        Only the obstacles whose boxes meet a move's bounding box are tested against it.

        >>> from robomove.model import Wall
        >>> w = StaticWorld([(0, 0), (100, 0), (100, 100), (0, 100)],
        ...                 [Wall(None, ((50, 0), (50, 40)))], [], 20)
        >>> w.clear([[0, 0], [0, 40], [0, 0]], [[60, 0], [60, 40], [0, 90]]).tolist()
        [False, True, False]
        """
        a = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(p1, dtype=np.float64).reshape(-1, 2)
        if not len(a):
            return np.zeros(0, dtype=np.bool_)
        s = self.size
        lo = np.minimum(a, b)
        hi = np.maximum(a, b) + s
        hit = np.zeros(len(a), dtype=np.bool_)
        box = self._seg_box
        near = (box[None, :, 0] <= hi[:, None, 0]) & (box[None, :, 2] >= lo[:, None, 0])
        near &= (box[None, :, 1] <= hi[:, None, 1]) & (box[None, :, 3] >= lo[:, None, 1])
        i, j = np.nonzero(near)
        if len(i):
            hit[i[_segment_pair_hits(a[i], b[i], s, self.segments[j])]] = True
        r = self.rects
        if len(r):
            near = (r[None, :, 0] < hi[:, None, 0]) & (r[None, :, 2] > lo[:, None, 0])
            near &= (r[None, :, 1] < hi[:, None, 1]) & (r[None, :, 3] > lo[:, None, 1])
            i, j = np.nonzero(near)
            if len(i):
                hit[i[_rect_pair_hits(a[i], b[i], s, r[j])]] = True
        return np.asarray(~hit, dtype=np.bool_)
