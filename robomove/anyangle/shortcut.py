"""One robot's track made straighter and earlier while everybody else's motion stays fixed.

The robot's breakpoints from `t_from` on are its milestones ``(t_k, p_k)``. Walking forward
from a state "at milestone a at time t <= t_a", the robot tries to go straight, at its full
speed under the per-axis rule (``max(|dx|, |dy|) / speed`` seconds), to a milestone k further
on, arriving no later than ``t_k``, and to wait there until ``t_k``; before that it may try a
way round the obstacles to its goal from the visibility graph (robomove.lowerbound), staying
there for ever. Moves are cut into lattice pieces (robomove.anyangle.pieces). A try is taken
only when the swept square is clear of the standing world (robomove.anyangle.clearance),
neither the moves nor the waits meet another robot's motion and the motion stays safe when an
event stops everybody (robomove.anyangle.motions); it departs at once, or else so as to arrive
just at ``t_k`` (a wait at ``p_a`` beyond ``t_a`` is checked too). When no try is clean the
robot takes its original piece a -> a+1 at the original times.

The invariant: from every state, waiting at ``p_a`` until ``t_a`` and then following the
original track is clean. It holds at the start (that is the original), each accepted try
checks exactly the motion that replaces it, and the original piece keeps it. So every track
built here is clean against the others, reaches every milestone no later than the original
did, and arrives no later; stopping at any moment (the work count spent, or the run's
deadline) completes the track by the invariant's own fall-back.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.anyangle.clearance import StaticWorld
from robomove.anyangle.motions import MotionTable
from robomove.anyangle.pieces import lattice_polyline, on_lattice
from robomove.lowerbound import VisibilityGraph

FloatArray = npt.NDArray[np.float64]

__all__ = ["Shortcutter"]


@dataclass(frozen=True)
class _Sight:
    """Pairs (src, dst) of milestones within the window, grouped by src (`starts[j]` is the
    first pair of milestone j), whether the straight move is clear of the standing world,
    its per-axis length, and each milestone's cheapest straight length to the last one."""

    src: npt.NDArray[np.int64]
    dst: npt.NDArray[np.int64]
    clear: npt.NDArray[np.bool_]
    linf: FloatArray
    togo: FloatArray
    starts: npt.NDArray[np.int64]


TIME_EPS = 1e-9
# the most straight moves remembered as judged against one standing world
_JUDGED = 1_000_000


class Shortcutter:
    """The per-robot pass with its look-ahead settings.

    `window` is how many milestones ahead a straight move may reach; `tries` how many of the
    statically clear targets (farthest first) are checked against the other robots.
    """

    def __init__(
        self,
        world: StaticWorld,
        table: MotionTable,
        *,
        graph: VisibilityGraph | None = None,
        window: int = 40,
        tries: int = 6,
        routes: int = 3,
        delays: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0),
        vias: int = 4,
        pitch: float = 20.0,
        piece_steps: int = 2,
    ) -> None:
        self.world = world
        self.table = table
        self.graph = graph
        self.window = window
        self.tries = tries
        self.routes = routes
        self.delays = delays
        self.vias = vias
        self.pitch = pitch
        self.piece_steps = piece_steps
        self.allowed: set[tuple[float, float]] = set()
        self.work_left = 0

    def improve(
        self,
        robot: int,
        times: FloatArray,
        xy: FloatArray,
        *,
        speed: float,
        t_from: float,
        deadline: float,
        work: int,
        step_time: float = 1.0,
    ) -> tuple[FloatArray, FloatArray]:
        """The robot's new track: unchanged before `t_from`, improved after (module doc),
        with at most about `work` candidate motions checked against the others (the work
        ends after the try that spends it) and nothing checked past `deadline` (the run's
        time limit, a `time.monotonic()` value)."""
        self.work_left = work
        cut = int(np.searchsorted(times, t_from, side="left"))
        if cut >= len(times):
            return times, xy
        if times[cut] > t_from + TIME_EPS:  # a breakpoint at t_from to start from
            x = np.interp(t_from, times, xy[:, 0])
            y = np.interp(t_from, times, xy[:, 1])
            times = np.concatenate([times[:cut], [t_from], times[cut:]])
            xy = np.concatenate([xy[:cut], [[x, y]], xy[cut:]])
        ms_t, ms_p = times[cut:], xy[cut:]
        # the milestones end where the robot reaches its final point to stay (the waits there
        # after it are the stay itself), so reaching the last one by its time is arriving no
        # later than now
        away = np.flatnonzero(np.any(ms_p != ms_p[-1], axis=1))
        if not len(away):
            return times, xy
        end = int(away[-1]) + 2
        ms_t, ms_p = ms_t[:end], ms_p[:end]
        if self._optimal(ms_t, ms_p, speed):
            return times, xy
        # the track's own off-lattice points (its start and goal legs) may end pieces
        self.allowed = {
            (float(x), float(y)) for x, y in ms_p if not on_lattice(np.array([x, y]), self.pitch)
        }
        sight = self._sight(ms_p)
        out_t: list[float] = [float(ms_t[0])]
        out_p: list[tuple[float, float]] = [(float(ms_p[0, 0]), float(ms_p[0, 1]))]
        t, a, last = float(ms_t[0]), 0, len(ms_t) - 1
        routes_left = self.routes if self.graph is not None else 0
        while a < last:
            if self.work_left <= 0 or time.monotonic() >= deadline:
                break
            if routes_left > 0:
                routes_left -= 1
                way = self._route(robot, ms_t, ms_p, a, t, speed, step_time)
                if way is not None:
                    _append(out_t, out_p, way)
                    t, a = way[-1][0], last
                    break
            step = self._step(robot, ms_t, ms_p, sight, t, a, speed)
            if step is None:  # the original piece, at the original times
                if t < ms_t[a] - TIME_EPS:
                    out_t.append(float(ms_t[a]))
                    out_p.append(out_p[-1])
                t, a = float(ms_t[a + 1]), a + 1
                out_t.append(t)
                out_p.append((float(ms_p[a, 0]), float(ms_p[a, 1])))
                continue
            way, k = step
            _append(out_t, out_p, way)
            t, a = way[-1][0], k
        # the fall-back of the invariant: wait until t_a, then the original remainder
        if t < ms_t[a] - TIME_EPS:
            out_t.append(float(ms_t[a]))
            out_p.append(out_p[-1])
        out_t.extend(float(v) for v in ms_t[a + 1 :])
        out_p.extend((float(x), float(y)) for x, y in ms_p[a + 1 :])
        new_t = np.concatenate([times[:cut], np.asarray(out_t)])
        new_p = np.concatenate([xy[:cut], np.asarray(out_p, dtype=np.float64).reshape(-1, 2)])
        return _merge_waits(new_t, new_p)

    def _optimal(self, ms_t: FloatArray, ms_p: FloatArray, speed: float) -> bool:
        """Whether the track already arrives as early as the robot could alone."""
        if self.graph is None:
            return False
        start, goal = ms_p[0], ms_p[-1]
        alone = self.graph.length(
            (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
        )
        away = np.flatnonzero(np.any(ms_p != goal, axis=1))
        arrival = float(ms_t[int(away[-1]) + 1]) if len(away) else float(ms_t[0])
        return arrival <= float(ms_t[0]) + alone / speed + TIME_EPS

    def _sight(self, ms_p: FloatArray) -> _Sight:
        """Which milestones see which (within the window) and the straight cost to go."""
        last = len(ms_p) - 1
        reach = [min(self.window, last - j) for j in range(last)]
        src = np.repeat(np.arange(last, dtype=np.int64), reach)
        off = np.concatenate(
            [np.arange(1, r + 1, dtype=np.int64) for r in reach] or [np.zeros(0, np.int64)]
        )
        dst = src + off
        clear = self.world.clear(ms_p[src], ms_p[dst]) if len(src) else np.zeros(0, np.bool_)
        clear |= dst == src + 1  # the original piece is clean
        linf = np.abs(ms_p[dst] - ms_p[src]).max(axis=1) if len(src) else np.zeros(0)
        togo = np.zeros(last + 1)
        starts = np.searchsorted(src, np.arange(last + 1))
        for j in range(last - 1, -1, -1):
            lo, hi = starts[j], starts[j + 1]
            ok = clear[lo:hi]
            togo[j] = float((linf[lo:hi][ok] + togo[dst[lo:hi][ok]]).min())
        return _Sight(src, dst, clear, linf, togo, starts)

    def _step(
        self,
        robot: int,
        ms_t: FloatArray,
        ms_p: FloatArray,
        sight: _Sight,
        t: float,
        a: int,
        speed: float,
    ) -> tuple[list[tuple[float, tuple[float, float]]], int] | None:
        """The best clean try from milestone `a` at time `t`: its timed points (from the
        departure on) and the milestone it reaches.

        Targets are tried in the order of their straight cost to the goal through them
        (farther first among equals)."""
        last = len(ms_t) - 1
        lo, hi = sight.starts[a], sight.starts[a + 1]
        ok = sight.clear[lo:hi]
        ks = sight.dst[lo:hi][ok]
        linf = sight.linf[lo:hi][ok]
        options: list[_Option] = []
        targets: list[int] = []
        picked = [int(ks[j]) for j in _spread(ks - a, linf + sight.togo[ks], self.tries)]
        ways = self._pieces_many([ms_p[[a, k]] for k in picked])
        for k, pts in zip(picked, ways, strict=True):
            if pts is None:
                continue
            dur = _durations(pts, speed)
            d = float(dur.sum())
            if t + d > float(ms_t[k]) + TIME_EPS:
                continue
            t_k = math.inf if k == last else float(ms_t[k])
            for dep in _departures(t, float(ms_t[a]), float(ms_t[k]), d):
                options.append(_Option(pts, dur, t, dep, t_k))
                targets.append(k)
        pick = self._first_clean(robot, options)
        return None if pick is None else (pick[1], targets[pick[0]])

    def _pieces(self, pts: FloatArray) -> FloatArray | None:
        """`pts` as lattice pieces (robomove.anyangle.pieces) whose sweeps are clear of the
        standing world, or None."""
        return self._pieces_many([pts])[0]

    def _pieces_many(self, polylines: list[FloatArray]) -> list[FloatArray | None]:
        """`_pieces` of each polyline, the pieces not judged before judged in one go; each
        piece is judged once per world (`StaticWorld.judged`)."""
        outs: list[FloatArray | None] = []
        keys: list[list[tuple[float, float, float, float]]] = []
        for pts in polylines:
            out = lattice_polyline(pts, self.pitch, self.piece_steps, self.allowed)
            if out is not None:
                keep = np.ones(len(out), dtype=np.bool_)
                keep[1:] = np.any(out[1:] != out[:-1], axis=1)
                out = out[keep]
            outs.append(out)
            flat = [] if out is None else out.tolist()
            keys.append([(*p, *q) for p, q in itertools.pairwise(flat)])
        cache = self.world.judged
        if len(cache) > _JUDGED:
            cache.clear()
        new = [k for k in dict.fromkeys(k for ks in keys for k in ks) if k not in cache]
        if new:
            moves = np.asarray(new, dtype=np.float64)
            clear = self.world.clear(moves[:, :2], moves[:, 2:]).tolist()
            cache.update(zip(new, clear, strict=True))
        return [
            out if out is not None and all(cache[k] for k in ks) else None
            for out, ks in zip(outs, keys, strict=True)
        ]

    def _route(
        self,
        robot: int,
        ms_t: FloatArray,
        ms_p: FloatArray,
        a: int,
        t: float,
        speed: float,
        step: float,
    ) -> list[tuple[float, tuple[float, float]]] | None:
        """A clean way from milestone `a` to the last one, arriving by its time: a shortest
        path among the standing world, straight or through one later milestone (another way
        round), at full speed after waiting at ``p_a`` for one of `delays` lattice steps
        (`step` seconds each) from `t`; clean means neither the wait, the path nor the stay at
        the goal afterwards meets another robot. Shorter ways are tried first."""
        assert self.graph is not None
        last = len(ms_p) - 1
        deadline = float(ms_t[last])  # never later than the track arrives now
        vias = np.unique(np.linspace(a + 1, last, num=min(self.vias, last - a) + 1).astype(int))
        ways: list[FloatArray] = []
        for m in [last, *vias[vias < last].tolist()]:
            pts = self._corners(ms_p[a], ms_p[m])
            if pts is not None and m < last:
                rest = self._corners(ms_p[m], ms_p[last])
                pts = None if rest is None else np.concatenate([pts, rest[1:]])
            if pts is not None:
                pts = self._pieces(pts)
            if pts is not None and len(pts) >= 2:
                ways.append(pts)
        lengths = [float(_durations(w, 1.0).sum()) for w in ways]
        options = []
        for k in np.argsort(lengths, kind="stable").tolist():
            dur = _durations(ways[k], speed)
            total = float(dur.sum())
            options += [
                _Option(ways[k], dur, t, t + d * step, math.inf)
                for d in self.delays
                if t + d * step + total <= deadline + TIME_EPS
            ]
        pick = self._first_clean(robot, options)
        return None if pick is None else pick[1]

    def _corners(self, p: FloatArray, q: FloatArray) -> FloatArray | None:
        assert self.graph is not None
        corners = self.graph.route((float(p[0]), float(p[1])), (float(q[0]), float(q[1])))
        return None if corners is None else np.asarray(corners, dtype=np.float64)

    def _first_clean(
        self, robot: int, options: list[_Option]
    ) -> tuple[int, list[tuple[float, tuple[float, float]]]] | None:
        """The first of `options` whose motion meets no other robot and stays safe when an
        event stops everybody (all checked against the others at once), with its timed points
        from the departure on. Each option checked is one unit of work."""
        if not options:
            return None
        self.work_left -= len(options)
        m = _Motions(options)
        bad, unsafe = self.table.judge(robot, m.rows, m.row_of, m.stops, m.stop_of, len(options))
        for i in np.flatnonzero(~bad & ~unsafe).tolist():
            return i, _points(m.times[i], options[i].pts)
        return None


class _Motions:
    """Candidate motions as one table: `rows` (pieces t0, t1, x0, y0, vx, vy, the waits
    included) with the option of each (`row_of`) and whether it moves, and `stops` (the
    breakpoints t, x, y) with theirs (`stop_of`)."""

    def __init__(self, options: list[_Option]) -> None:
        self.times = [o.dep + np.concatenate([[0.0], np.cumsum(o.dur)]) for o in options]
        n = len(options)
        counts = np.array([len(o.pts) for o in options], dtype=np.int64)
        group = np.repeat(np.arange(n, dtype=np.int64), counts)
        t_all = np.concatenate(self.times)
        p_all = np.concatenate([o.pts for o in options])
        d_all = np.concatenate([o.dur for o in options])
        seg = np.flatnonzero(group[:-1] == group[1:])  # piece i -> i + 1 of one option
        moving = d_all > 0
        seg, dur = seg[moving], d_all[moving]
        vel = (p_all[seg + 1] - p_all[seg]) / dur[:, None]
        rows = [np.column_stack([t_all[seg], t_all[seg + 1], p_all[seg], vel])]
        row_of = [group[seg]]
        t0 = np.array([o.t for o in options])
        dep = np.array([o.dep for o in options])
        until = np.array([o.until for o in options])
        first = np.cumsum(counts) - counts
        last = first + counts - 1
        lead = np.flatnonzero(dep > t0 + TIME_EPS)
        end_t = t_all[last]
        trail = np.flatnonzero(until > end_t)
        zeros_l, zeros_t = np.zeros((len(lead), 2)), np.zeros((len(trail), 2))
        rows.append(np.column_stack([t0[lead], dep[lead], p_all[first[lead]], zeros_l]))
        rows.append(np.column_stack([end_t[trail], until[trail], p_all[last[trail]], zeros_t]))
        row_of += [lead, trail]
        self.rows = np.concatenate(rows)
        self.row_of = np.concatenate(row_of).astype(np.int64)
        self.moving = (self.rows[:, 4] != 0) | (self.rows[:, 5] != 0)
        lead_stops = np.column_stack([t0[lead], p_all[first[lead]]])
        self.stops = np.concatenate([np.column_stack([t_all, p_all]), lead_stops])
        self.stop_of = np.concatenate([group, lead]).astype(np.int64)


def _points(times: FloatArray, pts: FloatArray) -> list[tuple[float, tuple[float, float]]]:
    """Timed points as plain floats."""
    return [(tt, (x, y)) for tt, (x, y) in zip(times.tolist(), pts.tolist(), strict=True)]


@dataclass(frozen=True)
class _Option:
    """A candidate motion: wait at pts[0] from `t` to `dep`, take the pieces `pts` (durations
    `dur`) at full speed, then wait at the end until `until`."""

    pts: FloatArray
    dur: FloatArray
    t: float
    dep: float
    until: float


def _durations(pts: FloatArray, speed: float) -> FloatArray:
    """Each piece's duration at full speed under the per-axis rule."""
    return np.asarray(np.abs(np.diff(pts, axis=0)).max(axis=1) / speed, dtype=np.float64)


def _spread(reach: npt.NDArray[np.int64], cost: FloatArray, tries: int) -> list[int]:
    """Which targets to try, at most `tries`: among the cheapest the farthest, then ones
    about half as far, a quarter, ... (a far jump is likelier to meet another robot), then
    the next cheapest.

    >>> import numpy as np
    >>> _spread(np.array([1, 2, 3, 4, 5, 6, 7, 8]), np.array([9, 8, 8, 8, 8, 8, 8, 8.0]), 4)
    [7, 3, 1, 6]
    """
    order = np.lexsort((-reach, cost))
    best = cost[order[0]]
    cheapest = [int(j) for j in order if cost[j] <= best + 1e-9]
    picked: list[int] = []
    want = int(reach[cheapest[0]])
    for j in cheapest:  # farthest first: take the first at or below each halving
        if int(reach[j]) <= want:
            picked.append(j)
            want = int(reach[j]) // 2
        if len(picked) >= tries or want < 1:
            break
    rest = [int(j) for j in order if int(j) not in picked]
    return (picked + rest)[:tries]


def _departures(t: float, t_a: float, t_k: float, dur: float) -> list[float]:
    """When to leave: at once, else so as to arrive just at t_k (the wait at p_a beyond t_a
    is checked with the move)."""
    late = t_k - dur
    return [t, late] if late > t + TIME_EPS else [t]


def _append(
    out_t: list[float],
    out_p: list[tuple[float, float]],
    way: list[tuple[float, tuple[float, float]]],
) -> None:
    """Append timed points that start where the track is (a wait first when they start
    later), skipping points that add nothing."""
    for tt, pp in way:
        if pp == out_p[-1] and tt <= out_t[-1] + TIME_EPS:
            continue
        out_t.append(max(tt, out_t[-1]))
        out_p.append(pp)


def _merge_waits(times: FloatArray, xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Drop breakpoints inside a wait (three in a row at one place) and repeated ones."""
    keep = np.ones(len(times), dtype=np.bool_)
    same_prev = np.zeros(len(times), dtype=np.bool_)
    same_prev[1:] = np.all(xy[1:] == xy[:-1], axis=1)
    same_next = np.zeros(len(times), dtype=np.bool_)
    same_next[:-1] = same_prev[1:]
    keep[1:-1] = ~(same_prev[1:-1] & same_next[1:-1])
    dup = np.zeros(len(times), dtype=np.bool_)
    dup[1:] = same_prev[1:] & (times[1:] <= times[:-1])
    keep &= ~dup
    return times[keep], xy[keep]
