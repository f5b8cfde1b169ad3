"""Decoupled planning: robots one after another, each by space-time A* around those before it.

Each robot searches over (node, time) states with the single-robot distance to its goal as the
heuristic, against a reservation table of the robots planned before it. The conflict rules are
those of robomove.graph (no shared node, no swap, no right-angle following when the pitch is
below twice the robot size). A robot may only finish at its goal once no robot planned before
it passes there any more, and from then on its goal is closed to everyone after it (parking).

Prioritized planning is fast but incomplete: a robot can find itself walled in by the paths of
the robots before it. Failed robots are retried first in a new order while time allows; what
still fails is reported in `MapfResult.failed`, and (when `partial` is set) the plan is redone
with those robots standing still at their starts so that the returned plan is valid for all.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from robomove.distances import distance_table
from robomove.graph import GridGraph, IntArray, MapfResult

__all__ = ["solve_prioritized"]

_CHECK_EVERY = 2048


class _Timeout(Exception):
    """The deadline passed during a search."""


class _World:
    """The reservation table of the robots planned so far, plus the graph as Python lists."""

    def __init__(self, graph: GridGraph, starts: list[int], static: set[int]) -> None:
        self.nv = graph.num_nodes
        self.nbr: list[list[int]] = [[w for w in row if w >= 0] for row in graph.neighbors.tolist()]
        cols = graph.shape[1] + 1
        self.key: list[int] = [int(r * cols + c) for c, r in graph.cells.tolist()]
        self.raf = bool(graph.right_angle_follow)
        self.occ: dict[int, int] = {}  # t * V + v -> agent
        self.paths: dict[int, list[int]] = {}
        self.parked_from: list[int] = [1 << 60] * self.nv
        self.last_visit: list[int] = [-1] * self.nv
        self.horizon = 0
        for k, s in enumerate(starts):
            self.occ[s] = k  # t = 0: everyone is at its start
            self.paths[k] = [s]  # until planned: assumed to stay
            self.last_visit[s] = 0
            if k in static:
                self.parked_from[s] = 0

    def pos(self, j: int, t: int) -> int:
        p = self.paths[j]
        return p[t] if t < len(p) else p[-1]

    def reserve(self, i: int, path: list[int]) -> None:
        nv = self.nv
        for t, v in enumerate(path):
            self.occ[t * nv + v] = i
            if t > self.last_visit[v]:
                self.last_visit[v] = t
        self.paths[i] = path
        self.parked_from[path[-1]] = len(path) - 1
        self.horizon = max(self.horizon, len(path))


def _search(
    world: _World,
    i: int,
    start: int,
    goal: int,
    h: list[int],
    deadline: float,
    budget: int,
) -> list[int] | None:
    """Space-time A* for agent i; None when no path exists within the search bounds."""
    if world.parked_from[goal] < (1 << 60):
        return None
    nv = world.nv
    cap = world.horizon + 1  # after this every reservation but the parked goals is over
    # the goal is a valid end only after the last time another robot passes there
    last = world.last_visit[goal]
    earliest_end = last + 1 if world.occ.get(last * nv + goal, i) != i else 0
    g_best: dict[int, int] = {start: 0}
    parent: dict[int, int] = {}
    # f = t + max(distance, time until the goal is free for good): admissible, and it keeps
    # the search from sweeping all of space-time when the goal must wait for others to pass;
    # ties go to the later state, then to the one nearer the goal: a dive, not a flood (when the
    # goal is free only late, the robot first waits where it is instead of crowding the goal)
    heap: list[tuple[int, int, int, int]] = [(max(h[start], earliest_end), 0, h[start], start)]
    expansions = 0
    nbr = world.nbr
    occ_get = world.occ.get
    parked_from = world.parked_from
    key_of = world.key
    raf = world.raf
    pos = world.pos
    while heap:
        _f, neg_t, _h, v = heapq.heappop(heap)
        t = -neg_t
        tk = min(t, cap)
        key = tk * nv + v
        if g_best.get(key, -1) != t:
            continue
        if v == goal and t >= earliest_end:
            path = [v]
            while key in parent:
                key = parent[key]
                path.append(key % nv)
            path.reverse()
            return path
        expansions += 1
        if expansions % _CHECK_EVERY == 0 and time.monotonic() > deadline:
            raise _Timeout
        if expansions > budget:
            return None
        nt = t + 1
        ntk = min(nt, cap)
        succ: list[int] = []
        # the conflict rules (robomove.graph), inlined against the reservations (hot loop):
        # wait: nobody enters v; move v -> w: nobody at w next, whoever is at w now leaves it
        # (not towards v, and straight unless right-angle following is allowed), and whoever
        # enters v as we leave it follows us straight
        now_base, next_base = t * nv, nt * nv
        if t < cap and occ_get(next_base + v, i) == i and nt < parked_from[v]:
            succ.append(v)
        follower = occ_get(next_base + v, i)  # someone entering v as we leave it
        pf = pos(follower, t) if follower != i else -1
        for w in nbr[v]:
            if h[w] < 0 or nt >= parked_from[w] or occ_get(next_base + w, i) != i:
                continue
            j = occ_get(now_base + w, i)
            if j != i:  # someone at w now: it must leave, not towards v, straight unless allowed
                nj = pos(j, nt)
                if nj in (v, w) or (not raf and 2 * key_of[w] != key_of[v] + key_of[nj]):
                    continue
            if pf >= 0 and (pf == w or (not raf and 2 * key_of[v] != key_of[pf] + key_of[w])):
                continue
            succ.append(w)
        for w in succ:
            nkey = ntk * nv + w
            old = g_best.get(nkey)
            if old is not None and old <= nt:
                continue
            g_best[nkey] = nt
            parent[nkey] = key
            heapq.heappush(heap, (max(nt + h[w], earliest_end), -nt, h[w], w))
    return None


def solve_prioritized(
    graph: GridGraph,
    starts: IntArray | Sequence[int],
    goals: IntArray | Sequence[int],
    *,
    deadline: float,
    rng: np.random.Generator,
    order: Sequence[int] | None = None,
    partial: bool = True,
    max_attempts: int = 4,
    distances: npt.NDArray[np.int32] | None = None,
) -> MapfResult:
    """Plan agents one at a time in `order` (default: index order, i.e. priority order).

    Status: "solved" with every path; "incomplete" with `failed` agents (when `partial`, the
    plan keeps them at their starts and is valid for all agents, else `paths` is None);
    "infeasible" when some goal cannot be reached from its start even alone; "timeout".
    Without `partial` (the caller has a fallback), each attempt stops once one robot in twenty
    has failed.
    `rng` shuffles the order of later retries. `distances`, if given, is
    ``robomove.distances.distance_table(graph, goals)`` computed already by the caller.
    """
    s_arr = np.asarray(starts, dtype=np.int64).reshape(-1)
    g_arr = np.asarray(goals, dtype=np.int64).reshape(-1)
    n = len(s_arr)
    t0 = time.monotonic()
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64))
    if len(set(s_arr.tolist())) < n or len(set(g_arr.tolist())) < n:
        return MapfResult("infeasible", None, message="two agents share a start or a goal")
    dist = distance_table(graph, g_arr) if distances is None else distances
    d0 = dist[np.arange(n), s_arr]
    unreachable = np.nonzero(d0 < 0)[0].tolist()
    if unreachable:
        return MapfResult(
            "infeasible",
            None,
            failed=tuple(int(a) for a in unreachable),
            message=f"goal unreachable from start for agent(s) {unreachable}",
        )
    base = list(range(n)) if order is None else [int(a) for a in order]
    if sorted(base) != list(range(n)):
        raise ValueError("order must be a permutation of the agents")
    # a search that expands this many states gives up: in a crowd, a robot walled in by the
    # paths before it would otherwise explore the whole space-time volume
    budget = 10 * graph.num_nodes + 10000
    best: tuple[list[int], list[int]] | None = None  # (order, failed)
    attempt_order = base
    attempts = 0
    try:
        while attempts < max_attempts:
            attempts += 1
            paths, failed = _attempt(
                graph,
                s_arr,
                g_arr,
                dist,
                attempt_order,
                set(),
                deadline,
                budget,
                stop_early=not partial,
            )
            if not failed:
                return _result("solved", paths, (), attempts, t0)
            if best is None or len(failed) < len(best[1]):
                best = (attempt_order, failed)
            rest = [a for a in attempt_order if a not in set(failed)]
            if attempts >= 2:
                rest = [rest[k] for k in rng.permutation(len(rest)).tolist()]
            attempt_order = failed + rest
        if best is None:  # max_attempts < 1
            raise ValueError("max_attempts must be at least 1")
        failed_set = set(best[1])
        if not partial:
            return MapfResult(
                "incomplete",
                None,
                failed=tuple(sorted(failed_set)),
                message=f"could not plan agent(s) {sorted(failed_set)}",
                stats={"attempts": attempts},
            )
        # make the partial plan valid: failed agents stand still, everyone else plans around
        while True:
            paths, failed = _attempt(
                graph, s_arr, g_arr, dist, best[0], failed_set, deadline, budget
            )
            if not failed:
                break
            failed_set |= set(failed)
    except _Timeout:
        return MapfResult("timeout", None, message="time limit reached during prioritized planning")
    return _result("incomplete", paths, tuple(sorted(failed_set)), attempts, t0)


def _attempt(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    dist: npt.NDArray[np.int32],
    order: list[int],
    static: set[int],
    deadline: float,
    budget: int,
    *,
    stop_early: bool = False,
) -> tuple[list[list[int]], list[int]]:
    """One pass in `order`; agents in `static` stand still. Returns paths and failed agents
    (with `stop_early`, the pass ends once one robot in twenty has failed)."""
    s_list = starts.tolist()
    world = _World(graph, s_list, static)
    failed: list[int] = []
    for i in order:
        if i in static:
            continue
        if time.monotonic() > deadline:
            raise _Timeout
        h = dist[i].tolist()
        path = _search(world, i, s_list[i], int(goals[i]), h, deadline, budget)
        if path is None:
            failed.append(i)
            if stop_early and len(failed) >= max(1, len(order) // 20):
                break
            continue
        world.reserve(i, path)
    paths = [world.paths[k] for k in range(len(s_list))]
    return paths, failed


def _result(
    status: str, paths: list[list[int]], failed: tuple[int, ...], attempts: int, t0: float
) -> MapfResult:
    horizon = max(len(p) for p in paths)
    arr = np.empty((horizon, len(paths)), dtype=np.int64)
    for k, p in enumerate(paths):
        arr[: len(p), k] = p
        arr[len(p) :, k] = p[-1]
    msg = f"could not plan agent(s) {list(failed)}" if failed else ""
    return MapfResult(
        "solved" if status == "solved" else "incomplete",
        arr,
        failed=failed,
        message=msg,
        stats={"attempts": attempts, "seconds": time.monotonic() - t0},
    )
