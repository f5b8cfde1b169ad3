"""A grid of boxes held over time intervals: which items may come near a query.

`SpaceTimeIndex` files each item (a box ``x_lo, x_hi, y_lo, y_hi`` held during the closed
time interval ``[t_lo, t_hi]``) under every grid cell its box covers, in the order of its
start time: one sorted key per (cell, item), the cell's number times a span longer than all
the times plus the start time. A query of a box and an interval ``[a, b]`` looks, in each
cell its box (grown by `reach`) covers, at the items that start in ``[a - longest, b]``
(`longest`: the longest item filed so; an item that lasts longer, a long wait or the stay
for ever at a goal, is filed under its cells only and found by every query there). So
`SpaceTimeIndex.pairs` answers, for many queries at once and with a few `searchsorted`
calls, a set of (query, item) pairs that contains every pair whose boxes come within `reach`
of each other along both axes (closed) while their intervals share a moment (closed): a
superset, each pair once, for the caller's exact test. Items are added and removed in place.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

__all__ = ["SpaceTimeIndex", "expand_ranges"]

# rounding slack added to every reach and time, so that a pair exactly at the limit is found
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
    """Items (boxes over closed time intervals) on a grid of `cell` px; items that last up to
    `longest` seconds are found by their start time, longer ones by their cells alone.

    >>> import numpy as np
    >>> boxes = np.array([[0.0, 10.0, 0.0, 0.0], [200.0, 200.0, 0.0, 0.0], [400.0, 400.0, 0, 0]])
    >>> idx = SpaceTimeIndex(boxes, np.zeros(3), np.array([1.0, np.inf, 9.0]),
    ...                      cell=40.0, longest=2.0)
    >>> q = np.array([[30.0, 30.0, 0.0, 0.0], [180.0, 180.0, 0.0, 0.0]])
    >>> [a.tolist() for a in idx.pairs(q, np.array([1.0, 50.0]), np.array([2.0, 51.0]), 20.0)]
    [[0, 1], [0, 1]]
    >>> [a.tolist() for a in idx.pairs(q, np.array([3.5, 0.0]), np.array([5.0, 1.0]), 20.0)]
    [[1], [1]]
    """

    def __init__(
        self,
        boxes: FloatArray,
        t_lo: FloatArray,
        t_hi: FloatArray,
        *,
        cell: float,
        longest: float,
    ) -> None:
        """The grid spans the first items' boxes and times; items added later and queries
        beyond it are filed under its edge cells and times (which keeps every pair)."""
        self.cell = float(cell)
        self.longest = float(longest)
        self.size = 0
        if len(boxes):
            finite = np.isfinite(t_hi)
            self._x0 = int(np.floor(boxes[:, 0].min() / cell))
            self._x1 = int(np.floor(boxes[:, 1].max() / cell))
            self._y0 = int(np.floor(boxes[:, 2].min() / cell))
            self._y1 = int(np.floor(boxes[:, 3].max() / cell))
            self._t0 = float(t_lo.min()) - self.longest - 1.0
            self._t1 = float(np.where(finite, t_hi, t_lo).max()) + 1.0
        else:
            self._x0 = self._x1 = self._y0 = self._y1 = 0
            self._t0, self._t1 = -1.0, 1.0
        self._ny = self._y1 - self._y0 + 1
        # the keys of one cell lie in [cell * span, cell * span + span - 1)
        self._span = float(np.ceil(self._t1 - self._t0)) + 2.0
        self._keys: npt.NDArray[np.generic] = np.zeros(0)
        self._items = np.zeros(0, dtype=np.int64)
        self._long_keys: npt.NDArray[np.generic] = np.zeros(0, dtype=np.int64)
        self._long_items = np.zeros(0, dtype=np.int64)
        self.add(boxes, t_lo, t_hi)

    def _cells(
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

    def _expand(
        self, cx0: IntArray, cx1: IntArray, cy0: IntArray, cy1: IntArray
    ) -> tuple[IntArray, IntArray]:
        """Every (row, cell number) of the cells each row covers (ranges inclusive)."""
        nx, ny = cx1 - cx0 + 1, cy1 - cy0 + 1
        owner, local = expand_ranges(np.zeros(len(nx), dtype=np.int64), nx * ny)
        ix, iy = np.divmod(local, ny[owner])
        cells = (cx0[owner] + ix - self._x0) * self._ny + (cy0[owner] + iy - self._y0)
        return owner, cells.astype(np.int64)

    def _time(self, t: FloatArray) -> FloatArray:
        """Times clamped to the grid's span (monotone, so order is kept)."""
        return np.clip(t, self._t0, self._t1) - self._t0

    def add(self, boxes: FloatArray, t_lo: FloatArray, t_hi: FloatArray) -> IntArray:
        """File more items; their ids (numbered on from the items filed before)."""
        ids = np.arange(self.size, self.size + len(boxes), dtype=np.int64)
        self.size += len(boxes)
        if not len(boxes):
            return ids
        owner, cells = self._expand(*self._cells(boxes, 0.0))
        long = ~(t_hi - t_lo <= self.longest)
        item_long = long[owner]
        short_o, short_c = owner[~item_long], cells[~item_long]
        keys = short_c * self._span + self._time(t_lo[short_o])
        self._keys, self._items = _merge(self._keys, self._items, keys, ids[short_o])
        long_o, long_c = owner[item_long], cells[item_long]
        self._long_keys, self._long_items = _merge(
            self._long_keys, self._long_items, long_c, ids[long_o]
        )
        return ids

    def remove(self, dead: BoolArray) -> None:
        """Forget the items whose id is marked in `dead` (a mask over every id so far)."""
        keep = ~dead[self._items]
        self._keys, self._items = self._keys[keep], self._items[keep]
        keep = ~dead[self._long_items]
        self._long_keys, self._long_items = self._long_keys[keep], self._long_items[keep]

    def pairs(
        self, qbox: FloatArray, q_lo: FloatArray, q_hi: FloatArray, reach: float
    ) -> tuple[IntArray, IntArray]:
        """Candidate (query, item) pairs, each once, sorted by query (module docstring);
        `q_hi` may be inf."""
        empty = np.zeros(0, dtype=np.int64)
        if not self.size or not len(qbox):
            return empty, empty
        owner, cells = self._expand(*self._cells(qbox, reach + _SLACK))
        base = cells * self._span
        lo_key = base + self._time(q_lo[owner] - self.longest - _SLACK)
        hi_key = base + self._time(q_hi[owner] + _SLACK)
        lo = np.searchsorted(self._keys, lo_key, side="left").astype(np.int64)
        hi = np.searchsorted(self._keys, hi_key, side="right").astype(np.int64)
        which, pos = expand_ranges(lo, hi)
        lo = np.searchsorted(self._long_keys, cells, side="left").astype(np.int64)
        hi = np.searchsorted(self._long_keys, cells, side="right").astype(np.int64)
        which_l, pos_l = expand_ranges(lo, hi)
        qi = np.concatenate([owner[which], owner[which_l]])
        ii = np.concatenate([self._items[pos], self._long_items[pos_l]])
        if not len(qi):
            return empty, empty
        code = np.unique(qi * self.size + ii)
        out_q, out_i = np.divmod(code, self.size)
        return out_q.astype(np.int64), out_i.astype(np.int64)


def _merge(
    keys: npt.NDArray[np.generic], items: IntArray, new_keys: npt.NDArray[np.generic],
    new_items: IntArray,
) -> tuple[npt.NDArray[np.generic], IntArray]:  # fmt: skip
    """Sorted `keys` (with their `items`) with more put in their places."""
    order = np.argsort(new_keys, kind="stable")
    new_keys, new_items = new_keys[order], new_items[order]
    if not len(keys):
        return new_keys, new_items
    at = np.searchsorted(keys, new_keys, side="right")
    return np.insert(keys, at, new_keys), np.insert(items, at, new_items)
