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
    >>> boxes = np.array([[0.0, 10.0, 0.0, 0.0], [200.0, 200.0, 0.0, 0.0], [400.0, 400.0, 0, 0]])
    >>> idx = SpaceTimeIndex(boxes, np.zeros(3), np.array([1.0, np.inf, 9.0]),
    ...                      cell=40.0, bucket=2.0)
    >>> q = np.array([[30.0, 30.0, 0.0, 0.0], [180.0, 180.0, 0.0, 0.0]])
    >>> [a.tolist() for a in idx.pairs(q, np.array([1.0, 50.0]), np.array([2.0, 51.0]), 20.0)]
    [[0, 1], [0, 1]]
    >>> [a.tolist() for a in idx.pairs(q, np.array([4.5, 0.0]), np.array([5.0, 1.0]), 20.0)]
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
        """The grid spans the first items' boxes and times; items added later and queries
        beyond it are filed under its edge cells and buckets (which keeps every pair)."""
        self.cell = float(cell)
        self.bucket = float(bucket)
        self.max_buckets = max_buckets
        self.size = 0
        if len(boxes):
            finite = np.isfinite(t_hi)
            self._x0 = int(np.floor(boxes[:, 0].min() / cell))
            self._x1 = int(np.floor(boxes[:, 1].max() / cell))
            self._y0 = int(np.floor(boxes[:, 2].min() / cell))
            self._y1 = int(np.floor(boxes[:, 3].max() / cell))
            self._b0 = int(np.floor(t_lo.min() / bucket))
            self._b1 = int(np.floor(np.where(finite, t_hi, t_lo).max() / bucket))
        else:
            self._x0 = self._x1 = self._y0 = self._y1 = self._b0 = self._b1 = 0
        self._ny = self._y1 - self._y0 + 1
        # one more bucket than the times span: the long items are filed under it
        self._nb = self._b1 - self._b0 + 2
        self._long_b = self._b1 + 1
        self._keys = np.zeros(0, dtype=np.int64)
        self._items = np.zeros(0, dtype=np.int64)
        self.add(boxes, t_lo, t_hi)

    def _ranges(
        self, boxes: FloatArray, reach: float
    ) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """The cells (x0, x1, y0, y1, inclusive, clamped to the grid) of boxes grown by
        `reach`."""
        c = self.cell

        def clamp(v: FloatArray, lo: int, hi: int) -> IntArray:
            return np.clip(np.floor(v / c), lo, hi).astype(np.int64)

        return (
            clamp(boxes[:, 0] - reach, self._x0, self._x1),
            clamp(boxes[:, 1] + reach, self._x0, self._x1),
            clamp(boxes[:, 2] - reach, self._y0, self._y1),
            clamp(boxes[:, 3] + reach, self._y0, self._y1),
        )

    def _buckets(self, t_lo: FloatArray, t_hi: FloatArray) -> tuple[IntArray, IntArray]:
        """The buckets (inclusive, clamped) of closed intervals; t_hi may be inf."""
        b = self.bucket
        top = (self._b1 + 1) * b
        b0 = np.clip(np.floor(np.minimum(t_lo, top) / b), self._b0, self._b1)
        b1 = np.clip(np.floor(np.minimum(t_hi, top) / b), self._b0, self._b1)
        return b0.astype(np.int64), b1.astype(np.int64)

    def add(self, boxes: FloatArray, t_lo: FloatArray, t_hi: FloatArray) -> IntArray:
        """File more items; their ids (numbered on from the items filed before)."""
        ids = np.arange(self.size, self.size + len(boxes), dtype=np.int64)
        self.size += len(boxes)
        if not len(boxes):
            return ids
        cx0, cx1, cy0, cy1 = self._ranges(boxes, 0.0)
        b0, b1 = self._buckets(t_lo, t_hi)
        long = ~np.isfinite(t_hi) | (
            np.floor(np.where(np.isfinite(t_hi), t_hi, t_lo) / self.bucket)
            - np.floor(t_lo / self.bucket)
            >= self.max_buckets
        )
        b0 = np.where(long, self._long_b, b0)
        b1 = np.where(long, self._long_b, b1)
        owner, keys = self._expand(cx0, cx1, cy0, cy1, b0, b1)
        order = np.argsort(keys, kind="stable")
        keys, items = keys[order], ids[owner[order]]
        if not len(self._keys):
            self._keys, self._items = keys, items
        else:
            at = np.searchsorted(self._keys, keys, side="right")
            self._keys = np.insert(self._keys, at, keys)
            self._items = np.insert(self._items, at, items)
        return ids

    def remove(self, dead: npt.NDArray[np.bool_]) -> None:
        """Forget the items whose id is marked in `dead` (a mask over every id so far)."""
        keep = ~dead[self._items]
        self._keys, self._items = self._keys[keep], self._items[keep]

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
        if not len(self._keys) or not len(qbox):
            return empty, empty
        cx0, cx1, cy0, cy1 = self._ranges(qbox, reach + _SLACK)
        b0, b1 = self._buckets(q_lo, q_hi)
        long = np.zeros(len(qbox), dtype=np.int64) + self._long_b
        o1, k1 = self._expand(cx0, cx1, cy0, cy1, b0, b1)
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
