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

from robomove.anyangle.spacetime import SpaceTimeIndex

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

DEPTH = 1e-10
"""Overlaps deeper than this fraction of the robot size count (see the module docstring)."""

_CELL = 2.0
"""The space-time index's cells, in robot sizes."""
_LONGEST = 4.0
"""Pieces up to this many median pieces long are found by their start time in the index."""
_NO_ROBOT = np.zeros(0, dtype=np.int64)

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


class _Rows:
    """Rows of every robot (pieces or breakpoints) with their robot, in a `SpaceTimeIndex`;
    a robot's rows are replaced in place, and the table is built afresh once more than half
    of it is rows replaced."""

    def __init__(self, per_robot: list[FloatArray], width: int, size: float) -> None:
        self.width = width
        self.size = size
        self._build(per_robot)

    def _build(self, per_robot: list[FloatArray]) -> None:
        self.rows = np.concatenate(per_robot) if per_robot else np.zeros((0, self.width))
        self.rid = _owners(list(range(len(per_robot))), per_robot)
        self.dead = np.zeros(len(self.rows), dtype=np.bool_)
        counts = np.array([len(r) for r in per_robot], dtype=np.int64)
        first = np.cumsum(counts) - counts
        self.ids = [np.arange(a, a + n, dtype=np.int64) for a, n in zip(first, counts, strict=True)]
        live = self.rows[np.isfinite(self.rows[:, 1])] if self.width == 6 else self.rows
        dur = live[:, 1] - live[:, 0] if self.width == 6 else np.zeros(0)
        steps = dur[dur > 0]
        longest = _LONGEST * float(np.median(steps)) if len(steps) else 1.0
        self.index = SpaceTimeIndex(
            *self._spans(self.rows), cell=_CELL * self.size, longest=max(longest, 1e-3)
        )

    def _spans(self, rows: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Boxes and closed time intervals of rows."""
        if self.width == 6:
            return _boxes(rows), rows[:, 0], rows[:, 1]
        pts = rows[:, 1:]
        box = np.column_stack([pts[:, 0], pts[:, 0], pts[:, 1], pts[:, 1]])
        return box, rows[:, 0], rows[:, 0]

    def replace(self, robot: int, new: FloatArray, per_robot: list[FloatArray]) -> None:
        """Robot `robot`'s rows are now `new` (`per_robot`: everybody's, for a rebuild)."""
        self.dead[self.ids[robot]] = True
        if 2 * int(self.dead.sum()) > len(self.rows):
            self._build(per_robot)
            return
        self.index.remove(self.dead)
        self.ids[robot] = self.index.add(*self._spans(new))
        self.rows = np.concatenate([self.rows, new])
        self.rid = np.concatenate([self.rid, np.full(len(new), robot, dtype=np.int64)])
        self.dead = np.concatenate([self.dead, np.zeros(len(new), dtype=np.bool_)])

    def near(
        self, robot: int, qbox: FloatArray, q_lo: FloatArray, q_hi: FloatArray
    ) -> tuple[IntArray, FloatArray, IntArray]:
        """(query, row, its robot) of other robots' rows near each query in space and time
        (a superset for the exact tests)."""
        qi, ri = self.index.pairs(qbox, q_lo, q_hi, self.size)
        rid = self.rid[ri]
        keep = rid != robot
        return qi[keep], self.rows[ri[keep]], rid[keep]


class MotionTable:
    """The pieces of every robot (indexed 0..n-1), replaceable one robot at a time.

    The pieces and breakpoints sit in a space-time index (robomove.anyangle.spacetime), so a
    query meets only those near it in space and time.
    """

    def __init__(self, tracks: list[tuple[FloatArray, FloatArray]], size: float) -> None:
        self.size = float(size)
        self._per_robot = [_pieces_or_none(t, xy) for t, xy in tracks]
        self._stops = [_stops_of(t, xy) for t, xy in tracks]
        self._pieces = _Rows(self._per_robot, 6, self.size)
        self._breaks = _Rows(self._stops, 3, self.size)

    def replace(self, robot: int, times: FloatArray, xy: FloatArray) -> None:
        """Robot `robot` now follows the track (`times`, `xy`); an empty track: it is
        nowhere."""
        self._per_robot[robot] = _pieces_or_none(times, xy)
        self._stops[robot] = _stops_of(times, xy)
        self._pieces.replace(robot, self._per_robot[robot], self._per_robot)
        self._breaks.replace(robot, self._stops[robot], self._stops)

    def _near_pieces(
        self, robot: int, qbox: FloatArray, q_lo: FloatArray, q_hi: FloatArray
    ) -> tuple[IntArray, FloatArray, IntArray]:
        """(query, piece row, its robot) of other robots' pieces near each query."""
        return self._pieces.near(robot, qbox, q_lo, q_hi)

    def _near_stops(self, robot: int, moves: FloatArray) -> tuple[IntArray, FloatArray, IntArray]:
        """(move, breakpoint row, its robot) of other robots' breakpoints near each move."""
        return self._breaks.near(robot, _boxes(moves), moves[:, 0], moves[:, 1])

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
        who, _rid = self._stop_hits(
            robot, moves, np.zeros(len(moves), dtype=np.int64), stops,
            np.zeros(len(stops), dtype=np.int64),
        )  # fmt: skip
        return bool(len(who))

    def _stop_hits(
        self, robot: int, moves: FloatArray, move_of: IntArray, stops: FloatArray,
        stop_of: IntArray,
    ) -> tuple[IntArray, IntArray]:  # fmt: skip
        """The (motion, other robot) pairs that are unsafe when an event stops everybody."""
        who_a, rid_a = self._moves_unsafe(robot, moves, move_of)
        bi, m, rid = self._near_pieces(robot, _point_boxes(stops), stops[:, 0], stops[:, 0])
        who_b, rid_b = self._stops_unsafe(stops, stop_of, bi, m, rid)
        return np.concatenate([who_a, who_b]), np.concatenate([rid_a, rid_b])

    def _moves_unsafe(
        self, robot: int, moves: FloatArray, move_of: IntArray
    ) -> tuple[IntArray, IntArray]:
        """(motion, other robot) pairs where another robot's breakpoint falls strictly inside
        one of the new moving pieces and the new robot, finishing its piece, meets it there."""
        if not len(moves):
            return _NO_ROBOT, _NO_ROBOT
        mi, b, rid = self._near_stops(robot, moves)
        m, who = moves[mi], move_of[mi]
        inside = (b[:, 0] > m[:, 0]) & (b[:, 0] < m[:, 1])
        m, b, who, rid = m[inside], b[inside], who[inside], rid[inside]
        tb = b[:, 0]
        q = np.column_stack([tb, m[:, 1], _at(m, tb), m[:, 4:6]])
        p = np.column_stack([tb, m[:, 1], b[:, 1:3], np.zeros((len(tb), 2))])
        hit = _overlap(q, p, self.size * (1.0 - DEPTH))
        return who[hit], rid[hit]

    def _stops_unsafe(
        self, stops: FloatArray, stop_of: IntArray, bi: IntArray, m: FloatArray, rid: IntArray
    ) -> tuple[IntArray, IntArray]:
        """(motion, other robot) pairs where a new breakpoint (candidates: stop `bi` and the
        other's piece `m`) falls strictly inside another robot's moving piece, which meets the
        new robot standing there while it finishes."""
        b, who = stops[bi], stop_of[bi]
        moving = np.isfinite(m[:, 1]) & ((m[:, 4] != 0) | (m[:, 5] != 0))
        inside = moving & (b[:, 0] > m[:, 0]) & (b[:, 0] < m[:, 1])
        b, m, who, rid = b[inside], m[inside], who[inside], rid[inside]
        tb = b[:, 0]
        q = np.column_stack([tb, m[:, 1], b[:, 1:3], np.zeros((len(tb), 2))])
        p = np.column_stack([tb, m[:, 1], _at(m, tb), m[:, 4:6]])
        hit = _overlap(q, p, self.size * (1.0 - DEPTH))
        return who[hit], rid[hit]

    def judge(
        self, robot: int, rows: FloatArray, row_of: IntArray, stops: FloatArray,
        stop_of: IntArray, count: int,
    ) -> tuple[BoolArray, BoolArray]:  # fmt: skip
        """For `count` candidate motions of `robot` at once (their pieces `rows`, as in
        `meets`, and breakpoints `stops`, of the motions `row_of` and `stop_of`): which meet
        another robot (`meets`) and which are unsafe when an event stops everybody
        (`stop_unsafe`). The pieces and breakpoints look up the others' pieces together."""
        qbox = np.concatenate([_boxes(rows), _point_boxes(stops)])
        q_lo = np.concatenate([rows[:, 0], stops[:, 0]])
        q_hi = np.concatenate([rows[:, 1], stops[:, 0]])
        qi, p, rid = self._near_pieces(robot, qbox, q_lo, q_hi)
        part = qi < len(rows)
        met, _r = self._meet_exact(rows, qi[part], p[part], rid[part])
        meets = np.zeros(count, dtype=np.bool_)
        meets[row_of[met]] = True
        moving = (rows[:, 4] != 0) | (rows[:, 5] != 0)
        who_a, _ra = self._moves_unsafe(robot, rows[moving], row_of[moving])
        late = ~part
        who_b, _rb = self._stops_unsafe(stops, stop_of, qi[late] - len(rows), p[late], rid[late])
        unsafe = np.zeros(count, dtype=np.bool_)
        unsafe[who_a] = True
        unsafe[who_b] = True
        return meets, unsafe

    def conflicts(self, robot: int, times: FloatArray, xy: FloatArray) -> set[int]:
        """The other robots the track (`times`, `xy`) of `robot` meets, or is unsafe with when
        an event stops everybody (`meets`, `stop_unsafe`)."""
        return self.conflicts_many([(times, xy)], robot=robot)

    def conflicts_many(
        self, tracks: list[tuple[FloatArray, FloatArray]], *, robot: int = -1
    ) -> set[int]:
        """The robots any of `tracks` meets or is unsafe with (`conflicts`), checked in one
        go; `robot` (none by default) is left out of the answer."""
        rows = np.concatenate([pieces_of(t, xy) for t, xy in tracks])
        _qi, met = self._meet_hits(robot, rows)
        moving = (rows[:, 4] != 0) | (rows[:, 5] != 0)
        stops = np.concatenate([_stops_of(t, xy) for t, xy in tracks])
        zero_m = np.zeros(int(moving.sum()), dtype=np.int64)
        _who, unsafe = self._stop_hits(
            robot, rows[moving], zero_m, stops, np.zeros(len(stops), dtype=np.int64)
        )
        return set(met.tolist()) | set(unsafe.tolist())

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
        out = np.zeros(len(queries), dtype=np.bool_)
        qi, _rid = self._meet_hits(robot, queries)
        out[qi] = True
        return out

    def _meet_hits(self, robot: int, queries: FloatArray) -> tuple[IntArray, IntArray]:
        """The (query, other robot) pairs whose squares overlap (`meets`)."""
        if not len(queries):
            return _NO_ROBOT, _NO_ROBOT
        qi, p, rid = self._near_pieces(robot, _boxes(queries), queries[:, 0], queries[:, 1])
        return self._meet_exact(queries, qi, p, rid)

    def _meet_exact(
        self, queries: FloatArray, qi: IntArray, p: FloatArray, rid: IntArray
    ) -> tuple[IntArray, IntArray]:
        """`_meet_hits` on the candidates (query `qi`, other's piece `p` of robot `rid`)."""
        q = queries[qi]
        lo = np.maximum(q[:, 0], p[:, 0])
        hi = np.minimum(q[:, 1], p[:, 1])
        keep = lo < hi
        qi, q, p, lo, hi, rid = qi[keep], q[keep], p[keep], lo[keep], hi[keep], rid[keep]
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
        qi, q, p, rid = qi[near], q[near], p[near], rid[near]
        hits = _overlap(q, p, self.size * (1.0 - DEPTH))
        return qi[hits], rid[hits]


def _at(m: FloatArray, t: FloatArray) -> FloatArray:
    """Where pieces `m` (rows as in `MotionTable.meets`) are at times `t`, as (x, y) rows."""
    return np.column_stack([m[:, 2] + m[:, 4] * (t - m[:, 0]), m[:, 3] + m[:, 5] * (t - m[:, 0])])


def _point_boxes(stops: FloatArray) -> FloatArray:
    """Breakpoints (t, x, y) as boxes (x, x, y, y)."""
    return np.column_stack([stops[:, 1], stops[:, 1], stops[:, 2], stops[:, 2]])


def _pieces_or_none(times: FloatArray, xy: FloatArray) -> FloatArray:
    """`pieces_of`, or no rows for an empty track."""
    return pieces_of(times, xy) if len(times) else np.zeros((0, 6))


def _owners(robots: list[int], rows: list[FloatArray]) -> IntArray:
    """Each row's robot, for rows given per robot."""
    if not rows:
        return np.zeros(0, dtype=np.int64)
    return np.concatenate(
        [np.full(len(r), i, dtype=np.int64) for i, r in zip(robots, rows, strict=True)]
    )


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
