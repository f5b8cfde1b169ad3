"""One robot's track made straighter and earlier while everybody else's motion stays fixed.

The robot's breakpoints from `t_from` on are its milestones ``(t_k, p_k)``. Walking forward
from a state "at milestone a at time t <= t_a", the robot tries to go straight, at its full
speed under the per-axis rule (``max(|dx|, |dy|) / speed`` seconds), to a milestone k further
on, arriving no later than ``t_k``, and to wait there until ``t_k``. A try is taken only when
the swept square is clear of the standing world (robomove.anyangle.clearance) and neither the
move nor the wait meets another robot's motion (robomove.anyangle.motions); it departs at
once, or else as late as still arrives by ``t_k`` (never after ``t_a``). When no try is clean
the robot takes its original piece a -> a+1 at the original times.

The invariant: from every state, waiting at ``p_a`` until ``t_a`` and then following the
original track is clean. It holds at the start (that is the original), each accepted try
checks exactly the motion that replaces it, and the original piece keeps it. So every track
built here is clean against the others, reaches every milestone no later than the original
did, and arrives no later; stopping at any moment (a deadline) completes the track by the
invariant's own fall-back.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.anyangle.clearance import StaticWorld
from robomove.anyangle.motions import MotionTable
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
        vias: int = 6,
    ) -> None:
        self.world = world
        self.table = table
        self.graph = graph
        self.window = window
        self.tries = tries
        self.routes = routes
        self.delays = delays
        self.vias = vias

    def improve(
        self,
        robot: int,
        times: FloatArray,
        xy: FloatArray,
        *,
        speed: float,
        t_from: float,
        deadline: float,
        step_time: float = 1.0,
    ) -> tuple[FloatArray, FloatArray]:
        """The robot's new track: unchanged before `t_from`, improved after (module doc)."""
        cut = int(np.searchsorted(times, t_from, side="left"))
        if cut >= len(times):
            return times, xy
        if times[cut] > t_from + TIME_EPS:  # a breakpoint at t_from to start from
            x = np.interp(t_from, times, xy[:, 0])
            y = np.interp(t_from, times, xy[:, 1])
            times = np.concatenate([times[:cut], [t_from], times[cut:]])
            xy = np.concatenate([xy[:cut], [[x, y]], xy[cut:]])
        ms_t, ms_p = times[cut:], xy[cut:]
        sight = self._sight(ms_p)
        out_t: list[float] = [float(ms_t[0])]
        out_p: list[tuple[float, float]] = [(float(ms_p[0, 0]), float(ms_p[0, 1]))]
        t, a, last = float(ms_t[0]), 0, len(ms_t) - 1
        routes_left = self.routes if self.graph is not None else 0
        while a < last:
            if time.monotonic() >= deadline:
                break
            if routes_left > 0:
                routes_left -= 1
                way = self._route(robot, ms_p, a, t, speed, step_time)
                if way is not None:
                    for tt, pp in way[1:]:
                        out_t.append(tt)
                        out_p.append(pp)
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
            dep, arr, k = step
            if dep > t + TIME_EPS:
                out_t.append(dep)
                out_p.append(out_p[-1])
            if arr > out_t[-1] + TIME_EPS or (float(ms_p[k, 0]), float(ms_p[k, 1])) != out_p[-1]:
                out_t.append(arr)
                out_p.append((float(ms_p[k, 0]), float(ms_p[k, 1])))
            t, a = arr, k
        # the fall-back of the invariant: wait until t_a, then the original remainder
        if t < ms_t[a] - TIME_EPS:
            out_t.append(float(ms_t[a]))
            out_p.append(out_p[-1])
        out_t.extend(float(v) for v in ms_t[a + 1 :])
        out_p.extend((float(x), float(y)) for x, y in ms_p[a + 1 :])
        new_t = np.concatenate([times[:cut], np.asarray(out_t)])
        new_p = np.concatenate([xy[:cut], np.asarray(out_p, dtype=np.float64).reshape(-1, 2)])
        return _merge_waits(new_t, new_p)

    def _sight(self, ms_p: FloatArray) -> _Sight:
        """Which milestones see which (within the window) and the straight cost to go."""
        last = len(ms_p) - 1
        src = np.concatenate([np.full(min(self.window, last - j), j) for j in range(last)] or [[]])
        src = src.astype(np.int64)
        off = np.concatenate([np.arange(1, min(self.window, last - j) + 1) for j in range(last)] or [[]])
        dst = src + off.astype(np.int64)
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
    ) -> tuple[float, float, int] | None:
        """The best clean try from milestone `a` at time `t`: (departure, arrival, target).

        Targets are tried in the order of their straight cost to the goal through them
        (farther first among equals)."""
        last = len(ms_t) - 1
        lo, hi = sight.starts[a], sight.starts[a + 1]
        ok = sight.clear[lo:hi]
        ks = sight.dst[lo:hi][ok]
        linf = sight.linf[lo:hi][ok]
        rank = np.lexsort((-ks, linf + sight.togo[ks]))[: self.tries]
        here = ms_p[a]
        for j in rank.tolist():
            k, d = int(ks[j]), float(linf[j]) / speed
            t_k = math.inf if k == last else float(ms_t[k])
            if t + d > float(ms_t[k]) + TIME_EPS:
                continue
            for dep in _departures(t, float(ms_t[a]), float(ms_t[k]), d):
                if self._clean(robot, here, ms_p[k], dep, d, t_k):
                    return (dep, dep + d, k)
        return None

    def _route(
        self,
        robot: int,
        ms_p: FloatArray,
        a: int,
        t: float,
        speed: float,
        step: float,
    ) -> list[tuple[float, tuple[float, float]]] | None:
        """A clean way from milestone `a` to the last one: a shortest path among the standing
        world, straight or through one later milestone (another way round), at full speed
        after waiting at ``p_a`` for one of `delays` lattice steps (`step` seconds each) from
        `t`; clean means neither the wait, the path nor the stay at the goal afterwards meets
        another robot. Shorter ways are tried first."""
        assert self.graph is not None
        last = len(ms_p) - 1
        vias = np.unique(np.linspace(a + 1, last, num=min(self.vias, last - a) + 1).astype(int))
        ways: list[FloatArray] = []
        for m in [last, *vias[vias < last].tolist()]:
            pts = self._corners(ms_p[a], ms_p[m])
            if pts is not None and m < last:
                rest = self._corners(ms_p[m], ms_p[last])
                pts = None if rest is None else np.concatenate([pts, rest[1:]])
            if pts is not None and len(pts) >= 2:
                ways.append(pts)
        lengths = [float(np.abs(np.diff(w, axis=0)).max(axis=1).sum()) for w in ways]
        for k in np.argsort(lengths, kind="stable").tolist():
            way = self._timed(robot, ways[k], t, speed, step)
            if way is not None:
                return way
        return None

    def _corners(self, p: FloatArray, q: FloatArray) -> FloatArray | None:
        assert self.graph is not None
        corners = self.graph.route((float(p[0]), float(p[1])), (float(q[0]), float(q[1])))
        return None if corners is None else np.asarray(corners, dtype=np.float64)

    def _timed(
        self, robot: int, pts: FloatArray, t: float, speed: float, step: float
    ) -> list[tuple[float, tuple[float, float]]] | None:
        """The polyline `pts` timed at full speed after the first clean delay, or None."""
        keep = np.ones(len(pts), dtype=np.bool_)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[keep]
        if len(pts) < 2 or not bool(self.world.clear(pts[:-1], pts[1:]).all()):
            return None
        dur = np.abs(np.diff(pts, axis=0)).max(axis=1) / speed
        for delay in self.delays:
            dep = t + delay * step
            times = dep + np.concatenate([[0.0], np.cumsum(dur)])
            rows = [[t, dep, *pts[0], 0.0, 0.0]] if dep > t else []
            rows += [
                [times[i], times[i + 1], *pts[i], *((pts[i + 1] - pts[i]) / dur[i])]
                for i in range(len(dur))
            ]
            rows.append([times[-1], math.inf, *pts[-1], 0.0, 0.0])
            if not bool(self.table.meets(robot, np.asarray(rows, dtype=np.float64)).any()):
                way = [(t, (float(pts[0, 0]), float(pts[0, 1])))]
                return way + [
                    (float(tt), (float(x), float(y))) for tt, (x, y) in zip(times, pts, strict=True)
                ]
        return None

    def _clean(
        self, robot: int, p0: FloatArray, p1: FloatArray, dep: float, dur: float, until: float
    ) -> bool:
        """Whether moving p0 -> p1 over [dep, dep + dur], then waiting at p1 until `until`,
        meets no other robot (the wait before `dep` is covered by the invariant)."""
        arr = dep + dur
        rows = []
        if dur > 0:
            v = (p1 - p0) / dur
            rows.append([dep, arr, p0[0], p0[1], v[0], v[1]])
        if until > arr:
            rows.append([arr, until, p1[0], p1[1], 0.0, 0.0])
        if not rows:
            return True
        return not bool(self.table.meets(robot, np.asarray(rows, dtype=np.float64)).any())


def _departures(t: float, t_a: float, t_k: float, dur: float) -> list[float]:
    """When to leave: at once, else as late as still arrives by t_k (at the latest t_a)."""
    late = min(t_a, t_k - dur)
    return [t, late] if late > t + TIME_EPS else [t]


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
