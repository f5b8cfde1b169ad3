"""Every robot's planned motion as linear pieces, asked whether a new piece meets any of them.

`MotionTable` keeps, per robot, its track as pieces ``[t0, t1)`` with a start position and a
velocity; the piece after the last breakpoint is a stay that lasts for ever (``t1 = inf``).
`MotionTable.meets` answers, for many query pieces of one robot at once, whether the robot's
square on that piece overlaps with positive area any other robot's square at some instant
(the relative motion on a common time window is linear, so each axis gives an open interval
of time, as in robomove.geometry.moving_squares_overlap). Overlaps shallower than `DEPTH` of
the robot size are treated as overlaps too, so touching survives rounding only when it is
touching: the checker (robomove.verify) forgives overlaps up to 1e-9 of the size, ten times
more than this test lets through.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

DEPTH = 1e-10
"""Overlaps deeper than this fraction of the robot size count (see the module docstring)."""

__all__ = ["DEPTH", "MotionTable", "pieces_of"]


def pieces_of(times: FloatArray, xy: FloatArray) -> FloatArray:
    """The pieces of a track as rows (t0, t1, x0, y0, vx, vy), the final stay included.

    Pieces of zero duration carry no motion (a jump is never produced here) and are left out.

    >>> import numpy as np
    >>> rows = pieces_of(np.array([0.0, 1.0, 3.0]), np.array([[0, 0], [20, 0], [20, 0]]))
    >>> for row in rows.tolist():
    ...     print(row)
    [0.0, 1.0, 0.0, 0.0, 20.0, 0.0]
    [1.0, 3.0, 20.0, 0.0, 0.0, 0.0]
    [3.0, inf, 20.0, 0.0, 0.0, 0.0]
    """
    t = np.asarray(times, dtype=np.float64)
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    dt = np.diff(t)
    keep = dt > 0
    v = np.zeros((len(dt), 2))
    v[keep] = (p[1:][keep] - p[:-1][keep]) / dt[keep, None]
    moving = np.column_stack([t[:-1], t[1:], p[:-1], v])[keep]
    stay = np.array([[t[-1], math.inf, p[-1, 0], p[-1, 1], 0.0, 0.0]])
    return np.concatenate([moving, stay])


class MotionTable:
    """The pieces of every robot (indexed 0..n-1), replaceable one robot at a time."""

    def __init__(self, tracks: list[tuple[FloatArray, FloatArray]], size: float) -> None:
        self.size = float(size)
        self._per_robot = [pieces_of(t, xy) for t, xy in tracks]
        self._stops = [_stops_of(t, xy) for t, xy in tracks]
        self._joined: tuple[IntArray, FloatArray] | None = None
        self._joined_stops: tuple[IntArray, FloatArray] | None = None

    def replace(self, robot: int, times: FloatArray, xy: FloatArray) -> None:
        """Robot `robot` now follows the track (`times`, `xy`)."""
        self._per_robot[robot] = pieces_of(times, xy)
        self._stops[robot] = _stops_of(times, xy)
        self._joined = None
        self._joined_stops = None

    def _all_stops(self) -> tuple[IntArray, FloatArray]:
        if self._joined_stops is None:
            rid = np.concatenate(
                [np.full(len(p), i, dtype=np.int64) for i, p in enumerate(self._stops)]
            )
            self._joined_stops = (rid, np.concatenate(self._stops))
        return self._joined_stops

    def stop_unsafe(self, robot: int, moves: FloatArray, stops: FloatArray) -> bool:
        """Whether the new motion of `robot` (its moving pieces `moves`, rows as in `meets`,
        and its breakpoints `stops`, rows t, x, y) could collide when an event stops every
        robot at the end of the piece it is on.

        At an event each moving robot finishes its piece and every other robot stands where
        it is until the replan starts. So a robot's square at each of its breakpoints must
        stay clear of the rest of any other robot's piece that is under way at that moment,
        both ways round.

        Robot 0 waits at (40, 0) until 1 s, then goes down; robot 1 comes from the left:

        >>> import numpy as np
        >>> tab = MotionTable([(np.array([0.0, 1.0, 2.0]),
        ...                     np.array([[40.0, 0.0], [40.0, 0.0], [40.0, 40.0]])),
        ...                    (np.array([0.0]), np.array([[0.0, 0.0]]))], 20)
        >>> far = np.array([[0.0, 4.0, 0.0, 0.0, 10.0, 0.0]])    # to (40, 0) by 4 s
        >>> tab.meets(1, far).tolist()        # clean while robot 0 goes on as planned
        [False]
        >>> tab.stop_unsafe(1, far, np.array([[0.0, 0.0, 0.0], [4.0, 40.0, 0.0]]))
        True
        >>> near = np.array([[0.0, 2.0, 0.0, 0.0, 10.0, 0.0]])   # only to (20, 0)
        >>> tab.stop_unsafe(1, near, np.array([[0.0, 0.0, 0.0], [2.0, 20.0, 0.0]]))
        False
        """
        s = self.size * (1.0 - DEPTH)
        rid_s, st = self._all_stops()
        if len(moves) and len(st):
            other = rid_s != robot
            # the others' stops strictly inside one of the new moving pieces
            inside = (
                other[None, :]
                & (st[None, :, 0] > moves[:, None, 0])
                & (st[None, :, 0] < moves[:, None, 1])
            )
            mi, si = np.nonzero(inside)
            if len(mi):
                m, b = moves[mi], st[si]
                tb = b[:, 0]
                q = np.column_stack(
                    [
                        tb,
                        m[:, 1],
                        m[:, 2] + m[:, 4] * (tb - m[:, 0]),
                        m[:, 3] + m[:, 5] * (tb - m[:, 0]),
                        m[:, 4],
                        m[:, 5],
                    ]
                )
                p = np.column_stack(
                    [tb, m[:, 1], b[:, 1], b[:, 2], np.zeros(len(tb)), np.zeros(len(tb))]
                )
                if bool(_overlap(q, p, s).any()):
                    return True
        rid, pc = self._all()
        if len(stops):
            moving = (rid != robot) & np.isfinite(pc[:, 1]) & ((pc[:, 4] != 0) | (pc[:, 5] != 0))
            inside = (
                moving[None, :]
                & (stops[:, None, 0] > pc[None, :, 0])
                & (stops[:, None, 0] < pc[None, :, 1])
            )
            bi, pi = np.nonzero(inside)
            if len(bi):
                b, m = stops[bi], pc[pi]
                tb = b[:, 0]
                q = np.column_stack(
                    [tb, m[:, 1], b[:, 1], b[:, 2], np.zeros(len(tb)), np.zeros(len(tb))]
                )
                p = np.column_stack(
                    [
                        tb,
                        m[:, 1],
                        m[:, 2] + m[:, 4] * (tb - m[:, 0]),
                        m[:, 3] + m[:, 5] * (tb - m[:, 0]),
                        m[:, 4],
                        m[:, 5],
                    ]
                )
                if bool(_overlap(q, p, s).any()):
                    return True
        return False

    def _all(self) -> tuple[IntArray, FloatArray]:
        if self._joined is None:
            rid = np.concatenate(
                [np.full(len(p), i, dtype=np.int64) for i, p in enumerate(self._per_robot)]
            )
            self._joined = (rid, np.concatenate(self._per_robot))
        return self._joined

    def meets(self, robot: int, queries: FloatArray) -> BoolArray:
        """For each query piece (rows t0, t1, x0, y0, vx, vy; t1 may be inf) of `robot`:
        whether its square overlaps another robot's square at some instant of [t0, t1).

        >>> import numpy as np
        >>> tab = MotionTable([(np.array([0.0]), np.array([[40.0, 0.0]])),
        ...                    (np.array([0.0]), np.array([[0.0, 40.0]]))], 20)
        >>> q = np.array([[0, 2, 0, 0, 20, 0], [0, 2, 0, 0, 0, 10], [0, 1, 0, 0, 20, 0]], float)
        >>> tab.meets(1, q).tolist()    # runs into robot 0; slides up to robot 1 (itself)
        [True, False, False]
        """
        if not len(queries):
            return np.zeros(0, dtype=np.bool_)
        rid, pc = self._all()
        s = self.size
        qa, qb = queries[:, 0], queries[:, 1]
        # the queries' joint window and box first: one pass over the table
        a_min, b_max = float(qa.min()), float(qb.max())
        qend = np.where(np.isfinite(qb), qb, qa)
        qx_end = queries[:, 2] + queries[:, 4] * (qend - qa)
        qy_end = queries[:, 3] + queries[:, 5] * (qend - qa)
        qlo_x = min(float(queries[:, 2].min()), float(qx_end.min()))
        qhi_x = max(float(queries[:, 2].max()), float(qx_end.max()))
        qlo_y = min(float(queries[:, 3].min()), float(qy_end.min()))
        qhi_y = max(float(queries[:, 3].max()), float(qy_end.max()))
        sel = (rid != robot) & (pc[:, 0] < b_max) & (pc[:, 1] > a_min)
        idx = np.flatnonzero(sel)
        if not len(idx):
            return np.zeros(len(queries), dtype=np.bool_)
        p = pc[idx]
        pend = np.where(np.isfinite(p[:, 1]), p[:, 1], p[:, 0])
        px_end = p[:, 2] + p[:, 4] * (pend - p[:, 0])
        py_end = p[:, 3] + p[:, 5] * (pend - p[:, 0])
        near = (np.minimum(p[:, 2], px_end) < qhi_x + s) & (np.maximum(p[:, 2], px_end) > qlo_x - s)
        near &= (np.minimum(p[:, 3], py_end) < qhi_y + s) & (
            np.maximum(p[:, 3], py_end) > qlo_y - s
        )
        p = p[near]
        if not len(p):
            return np.zeros(len(queries), dtype=np.bool_)
        hits = _overlap(queries[:, None, :], p[None, :, :], s * (1.0 - DEPTH))
        return np.asarray(hits.any(axis=1), dtype=np.bool_)


def _stops_of(times: FloatArray, xy: FloatArray) -> FloatArray:
    """A track's breakpoints as rows (t, x, y)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1, 1)
    return np.concatenate([t, np.asarray(xy, dtype=np.float64).reshape(-1, 2)], axis=1)


def _overlap(q: FloatArray, p: FloatArray, reach: float) -> BoolArray:
    """Pairwise: whether squares on pieces q and p (broadcast) are ever closer than `reach`
    along both axes at once during their common time window."""
    lo = np.maximum(q[..., 0], p[..., 0])
    hi = np.minimum(q[..., 1], p[..., 1])
    valid = lo < hi
    lo_safe = np.where(valid, lo, 0.0)
    span = np.where(valid, hi - lo, 0.0)
    enter = np.zeros(np.broadcast_shapes(q.shape[:-1], p.shape[:-1]))
    leave = span.copy()
    qa = np.where(np.isfinite(q[..., 0]), q[..., 0], 0.0)
    pa = np.where(np.isfinite(p[..., 0]), p[..., 0], 0.0)
    for k in range(2):
        r = (p[..., 2 + k] + p[..., 4 + k] * (lo_safe - pa)) - (
            q[..., 2 + k] + q[..., 4 + k] * (lo_safe - qa)
        )
        v = p[..., 4 + k] - q[..., 4 + k]
        still = v == 0
        vs = np.where(still, 1.0, v)
        t1 = (-reach - r) / vs
        t2 = (reach - r) / vs
        inside = np.abs(r) < reach
        enter = np.maximum(
            enter, np.where(still, np.where(inside, 0.0, np.inf), np.minimum(t1, t2))
        )
        leave = np.minimum(
            leave, np.where(still, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
        )
    return np.asarray(valid & (enter < leave), dtype=np.bool_)
