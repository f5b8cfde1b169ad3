"""A space-time grid of boxes held over time intervals: which items may come near a query.

`SpaceTimeIndex` files each item (a box ``x_lo, x_hi, y_lo, y_hi`` held during the closed
time interval ``[t_lo, t_hi]``) under every grid cell its box covers and every time bucket its
interval covers; an item that lasts more than `max_buckets` buckets (a long wait, the stay
for ever at a goal) is filed under its cells only. `SpaceTimeIndex.pairs` answers, for many
query boxes and intervals at once, a set of (query, item) pairs that contains every pair whose
boxes come within `reach` of each other along both axes (closed) while their intervals share
a moment (closed): a superset, each pair once, for the caller's exact test. Everything is
numpy: the keys are sorted once, a query is a few `searchsorted` calls.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

__all__ = ["SpaceTimeIndex", "expand_ranges"]

# rounding slack added to every reach, so that a pair exactly at the reach is found
_SLACK = 1e-6


def expand_ranges(lo: IntArray, hi: IntArray) -> tuple[IntArray, IntArray]:
    """All (i, j) with lo[i] <= j < hi[i], as two flat arrays (i ascending).

    >>> import numpy as np
    >>> [a.tolist() for a in expand_ranges(np.array([2, 0, 5]), np.array([4, 0, 6]))]
    [[0, 0, 2], [2, 3, 5]]
    """
    counts = np.maximum(hi - lo, 0)
    owner = np.repeat(np.arange(len(lo), dtype=np.int64), counts)
    total = int(counts.sum())
    starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
    return owner, (np.arange(total, dtype=np.int64) + starts).astype(np.int64)


class SpaceTimeIndex:
    """Items (boxes over closed time intervals) on a grid of `cell` px and `bucket` s.

    >>> import numpy as np
    >>> boxes = np.array([[0.0, 10.0, 0.0, 0.0], [200.0, 200.0, 0.0, 0.0]])
    >>> idx = SpaceTimeIndex(boxes, np.array([0.0, 0.0]), np.array([1.0, np.inf]),
    ...                      cell=40.0, bucket=2.0)
    >>> q = np.array([[30.0, 30.0, 0.0, 0.0], [180.0, 180.0, 0.0, 0.0]])
    >>> [a.tolist() for a in idx.pairs(q, np.array([1.0, 50.0]), np.array([2.0, 51.0]), 20.0)]
    [[0, 1], [0, 1]]
    >>> [a.tolist() for a in idx.pairs(q, np.array([2.5, 0.0]), np.array([3.0, 1.0]), 20.0)]
    [[1], [1]]
    """

    def __init__(
        self,
        boxes: FloatArray,
        t_lo: FloatArray,
        t_hi: FloatArray,
        *,
        cell: float,
        bucket: float,
        max_buckets: int = 8,
    ) -> None:
        self.cell = float(cell)
        self.bucket = float(bucket)
        self.size = len(boxes)
        n = self.size
        if n:
            cx0 = np.floor(boxes[:, 0] / cell).astype(np.int64)
            cx1 = np.floor(boxes[:, 1] / cell).astype(np.int64)
            cy0 = np.floor(boxes[:, 2] / cell).astype(np.int64)
            cy1 = np.floor(boxes[:, 3] / cell).astype(np.int64)
            b0 = np.floor(t_lo / bucket)
            finite = np.isfinite(t_hi)
            b1 = np.floor(np.where(finite, t_hi, t_lo) / bucket)
            self._x0, self._x1 = int(cx0.min()), int(cx1.max())
            self._y0, self._y1 = int(cy0.min()), int(cy1.max())
            self._b0 = int(b0.min())
            self._b1 = int(b1.max())
            long = ~finite | (b1 - b0 >= max_buckets)
        else:
            cx0 = cx1 = cy0 = cy1 = np.zeros(0, dtype=np.int64)
            b0 = b1 = np.zeros(0)
            self._x0 = self._x1 = self._y0 = self._y1 = self._b0 = self._b1 = 0
            long = np.zeros(0, dtype=np.bool_)
        self._ny = self._y1 - self._y0 + 1
        # one more bucket than the times span: the long items are filed under it
        self._nb = self._b1 - self._b0 + 2
        self._long_b = self._b1 + 1
        b0i = np.where(long, self._long_b, b0).astype(np.int64)
        b1i = np.where(long, self._long_b, b1).astype(np.int64)
        owner, keys = self._expand(cx0, cx1, cy0, cy1, b0i, b1i)
        order = np.argsort(keys, kind="stable")
        self._keys, self._items = keys[order], owner[order]

    def _key(self, cx: IntArray, cy: IntArray, b: IntArray) -> IntArray:
        return np.asarray(
            ((cx - self._x0) * self._ny + (cy - self._y0)) * self._nb + (b - self._b0),
            dtype=np.int64,
        )

    def _expand(
        self, cx0: IntArray, cx1: IntArray, cy0: IntArray, cy1: IntArray, b0: IntArray,
        b1: IntArray,
    ) -> tuple[IntArray, IntArray]:  # fmt: skip
        """Every (owner, key) of the cells x buckets each row covers (ranges inclusive)."""
        nx, ny, nb = cx1 - cx0 + 1, cy1 - cy0 + 1, b1 - b0 + 1
        counts = np.maximum(nx, 0) * np.maximum(ny, 0) * np.maximum(nb, 0)
        owner, local = expand_ranges(np.zeros(len(counts), dtype=np.int64), counts)
        per_x = (ny * nb)[owner]
        ix, rest = np.divmod(local, per_x)
        iy, ib = np.divmod(rest, nb[owner])
        return owner, self._key(cx0[owner] + ix, cy0[owner] + iy, b0[owner] + ib)

    def pairs(
        self, qbox: FloatArray, q_lo: FloatArray, q_hi: FloatArray, reach: float
    ) -> tuple[IntArray, IntArray]:
        """Candidate (query, item) pairs, each once, sorted by query (module docstring);
        `q_hi` may be inf."""
        empty = np.zeros(0, dtype=np.int64)
        if not self.size or not len(qbox):
            return empty, empty
        r = reach + _SLACK
        c, b = self.cell, self.bucket
        cx0 = np.maximum(np.floor((qbox[:, 0] - r) / c), self._x0).astype(np.int64)
        cx1 = np.minimum(np.floor((qbox[:, 1] + r) / c), self._x1).astype(np.int64)
        cy0 = np.maximum(np.floor((qbox[:, 2] - r) / c), self._y0).astype(np.int64)
        cy1 = np.minimum(np.floor((qbox[:, 3] + r) / c), self._y1).astype(np.int64)
        hi = np.where(np.isfinite(q_hi), q_hi, math.inf)
        b0 = np.maximum(np.floor(q_lo / b), self._b0)
        b1 = np.minimum(np.floor(np.minimum(hi, (self._b1 + 1) * b) / b), self._b1)
        long = np.zeros(len(qbox), dtype=np.int64) + self._long_b
        o1, k1 = self._expand(cx0, cx1, cy0, cy1, b0.astype(np.int64), b1.astype(np.int64))
        o2, k2 = self._expand(cx0, cx1, cy0, cy1, long, long)
        owner, qkeys = np.concatenate([o1, o2]), np.concatenate([k1, k2])
        lo = np.searchsorted(self._keys, qkeys, side="left").astype(np.int64)
        hi = np.searchsorted(self._keys, qkeys, side="right").astype(np.int64)
        which, pos = expand_ranges(lo, hi)
        if not len(which):
            return empty, empty
        code = np.unique(owner[which] * self.size + self._items[pos])
        out_q, out_i = np.divmod(code, self.size)
        return out_q.astype(np.int64), out_i.astype(np.int64)
