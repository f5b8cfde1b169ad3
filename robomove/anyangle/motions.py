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

_SHORT = 4.0
"""Pieces up to this many seconds long are found by their start time; longer ones always."""
TINY = 1e-9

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
        self._long = self._short = np.zeros(0, dtype=np.int64)
        self._short_t0 = np.zeros(0)
        self._long_t0 = np.zeros(0)
        self._reach = 0.0
        self._box = np.zeros((0, 4))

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
            st = np.concatenate(self._stops)
            order = np.argsort(st[:, 0], kind="stable")
            self._joined_stops = (rid[order], st[order])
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
            lo = int(np.searchsorted(st[:, 0], float(moves[:, 0].min()), side="right"))
            hi = int(np.searchsorted(st[:, 0], float(moves[:, 1].max()), side="left"))
            rid_s, st = rid_s[lo:hi], st[lo:hi]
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
            idx = self._during(float(stops[:, 0].min()), float(stops[:, 0].max()) + TINY)
            rid, pc = rid[idx], pc[idx]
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
        """Every robot's pieces, sorted by start time (with `_short_end` and `_long`)."""
        if self._joined is None:
            rid = np.concatenate(
                [np.full(len(p), i, dtype=np.int64) for i, p in enumerate(self._per_robot)]
            )
            pc = np.concatenate(self._per_robot)
            order = np.argsort(pc[:, 0], kind="stable")
            rid, pc = rid[order], pc[order]
            dur = pc[:, 1] - pc[:, 0]
            long = ~(dur <= _SHORT)
            self._long = np.flatnonzero(long)
            self._short = np.flatnonzero(~long)
            self._short_t0 = pc[self._short, 0]
            self._long_t0 = pc[self._long, 0]
            self._reach = float(dur[self._short].max()) if len(self._short) else 0.0
            self._box = _boxes(pc)
            self._joined = (rid, pc)
        return self._joined

    def _during(self, a: float, b: float) -> IntArray:
        """Indices (into `_all`) of the pieces that may share a moment with [a, b)."""
        _rid, pc = self._all()
        lo = int(np.searchsorted(self._short_t0, a - self._reach, side="left"))
        hi = int(np.searchsorted(self._short_t0, b, side="left"))
        idx = np.concatenate([self._short[lo:hi], self._long])
        keep = (pc[idx, 0] < b) & (pc[idx, 1] > a)
        return np.asarray(idx[keep], dtype=np.int64)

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
        qi, pi = self._pairs(queries)
        qbox, pbox = _boxes(queries), self._box
        s = self.size
        keep = rid[pi] != robot
        keep &= pbox[pi, 0] < qbox[qi, 1] + s
        keep &= pbox[pi, 1] > qbox[qi, 0] - s
        keep &= pbox[pi, 2] < qbox[qi, 3] + s
        keep &= pbox[pi, 3] > qbox[qi, 2] - s
        qi, pi = qi[keep], pi[keep]
        q, p = queries[qi], pc[pi]
        lo = np.maximum(q[:, 0], p[:, 0])
        hi = np.minimum(q[:, 1], p[:, 1])
        keep = lo < hi
        qi, q, p, lo, hi = qi[keep], q[keep], p[keep], lo[keep], hi[keep]
        # boxes of both on the common window (stays have no velocity: any finite end works)
        hi_f = np.where(np.isfinite(hi), hi, lo)
        near = np.ones(len(qi), dtype=np.bool_)
        for k in range(2):
            q_lo = q[:, 2 + k] + q[:, 4 + k] * (lo - q[:, 0])
            q_hi = q[:, 2 + k] + q[:, 4 + k] * (hi_f - q[:, 0])
            p_lo = p[:, 2 + k] + p[:, 4 + k] * (lo - p[:, 0])
            p_hi = p[:, 2 + k] + p[:, 4 + k] * (hi_f - p[:, 0])
            near &= (np.maximum(p_lo, p_hi) > np.minimum(q_lo, q_hi) - self.size) & (
                np.minimum(p_lo, p_hi) < np.maximum(q_lo, q_hi) + self.size
            )
        qi, q, p = qi[near], q[near], p[near]
        out = np.zeros(len(queries), dtype=np.bool_)
        if len(qi):
            hits = _overlap(q, p, self.size * (1.0 - DEPTH))
            out[qi[hits]] = True
        return out

    def _pairs(self, queries: FloatArray) -> tuple[IntArray, IntArray]:
        """Candidate (query, piece) pairs: short pieces that start in each query's window
        (less the longest short piece's duration), and every long piece; a query that lasts
        for ever is paired only with the pieces whose boxes come near it."""
        self._all()
        endless = ~np.isfinite(queries[:, 1])
        qi_f, pi_f = self._finite_pairs(np.flatnonzero(~endless), queries)
        qis, pis = [qi_f], [pi_f]
        box, s = self._box, self.size
        for i in np.flatnonzero(endless).tolist():
            x, y, a = queries[i, 2], queries[i, 3], queries[i, 0]
            lo = int(np.searchsorted(self._short_t0, a - self._reach, side="left"))
            idx = np.concatenate([self._short[lo:], self._long])
            b = box[idx]
            near = (b[:, 0] < x + s) & (b[:, 1] > x - s) & (b[:, 2] < y + s) & (b[:, 3] > y - s)
            idx = idx[near]
            qis.append(np.full(len(idx), i, dtype=np.int64))
            pis.append(idx)
        return np.concatenate(qis), np.concatenate(pis)

    def _finite_pairs(self, which: IntArray, queries: FloatArray) -> tuple[IntArray, IntArray]:
        """`_pairs` for the queries `which`, all of finite duration."""
        if not len(which):
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        q = queries[which]
        lo = np.searchsorted(self._short_t0, q[:, 0] - self._reach, side="left")
        hi = np.searchsorted(self._short_t0, q[:, 1], side="left")
        qi, pos = _ranges(which, lo, hi)
        pi = self._short[pos]
        if len(self._long):  # long pieces that start before the query ends
            hi_long = np.searchsorted(self._long_t0, q[:, 1], side="left")
            qj, pos_long = _ranges(which, np.zeros_like(hi_long), hi_long)
            qi = np.concatenate([qi, qj])
            pi = np.concatenate([pi, self._long[pos_long]])
        return qi.astype(np.int64), pi.astype(np.int64)


def _ranges(
    owner: IntArray, lo: npt.NDArray[np.intp], hi: npt.NDArray[np.intp]
) -> tuple[IntArray, IntArray]:
    """All (owner[i], j) with lo[i] <= j < hi[i], as two flat arrays."""
    counts = np.maximum(hi - lo, 0)
    qi = np.repeat(owner, counts)
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    return qi, (np.arange(int(counts.sum())) + starts).astype(np.int64)


def _boxes(pc: FloatArray) -> FloatArray:
    """Each piece's box (x_lo, x_hi, y_lo, y_hi) of its top-left corner over the piece."""
    dur = np.where(np.isfinite(pc[:, 1]), pc[:, 1] - pc[:, 0], 0.0)
    x1 = pc[:, 2] + pc[:, 4] * dur
    y1 = pc[:, 3] + pc[:, 5] * dur
    return np.column_stack(
        [
            np.minimum(pc[:, 2], x1),
            np.maximum(pc[:, 2], x1),
            np.minimum(pc[:, 3], y1),
            np.maximum(pc[:, 3], y1),
        ]
    )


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
