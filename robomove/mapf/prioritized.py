"""Decoupled planning: robots one after another, each by safe interval search around those before.

Each robot runs safe interval path planning (SIPP: A* over (node, safe interval) states, with
the true single-robot distance to its goal as the heuristic) against the reservations of the
robots planned before it. The conflict rules are those of robomove.mapf.graph (no shared node, no
swap, no right-angle following when the pitch is below twice the robot size): the safe
intervals rule out shared nodes, and the moves at the ends of an interval are checked for swaps
and following. A robot may only finish at its goal once no robot planned before it passes there
any more, and from then on its goal is closed to everyone after it (parking). A search that
waits for its goal to clear gives up a step of optimality each time it has expanded about
twice its trip's length of states (`_sipp`): on open maps exact A* would flood the whole
region the robot could reach before that step. The same search, under another policy (a cost
bound, weighted, ties by the time to go), replans agents in robomove.mapf.refine.

The first attempt plans the shortest trips first (`_shortest_first`): the robots before a
robot then mostly pass its goal before it could arrive anyway, so few robots wait for a goal
to clear; its searches are weighted a little (`_WEIGHT`), since the robots planned last detour
round many parked ones. Where parked robots close corridors that order fails fast; the
attempts then start afresh in an order that keeps parked goals out of the way: robots whose
goals others cross go late, robots whose starts others cross go early (`_default_order`).
The starts of robots not planned yet stay closed for the first few steps so that their
owners can step aside.

Prioritized planning is fast but incomplete: a robot can find itself walled in by the paths of
the robots before it. Failed robots are retried first in a new order while time allows; what
still fails is reported in `MapfResult.failed`, and (when `partial` is set) the plan is redone
with those robots standing still at their starts so that the returned plan is valid for all.
For a caller with a fallback (`stop_when_stuck`, as `hybrid` does) an attempt also ends as soon
as it looks hopeless from the inside: failures early in the order, or a pace that cannot finish
in time. A solved plan can be polished (`polish`): robots that waited for their goal to clear
move ahead of the robot that passed it last, kept when the sum of costs falls (`_polish`).
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import time
from collections import deque
from collections.abc import Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt

from robomove.mapf.distances import DistanceTimeout, distance_table, path_visits
from robomove.mapf.graph import GridGraph, IntArray, MapfResult

__all__ = ["solve_prioritized"]

# the starts of robots not planned yet are closed to the others for this many steps (2 gave
# random-32-32-10 200 strict 1.257 instead of 1.282 times the lower bound, and solved 400
# std, but over random 100-400, room 100-200 and maze 70-100, scenarios 1-6, strict rules,
# prioritized solved 48 of 96 instead of 53, and den520d 1000 strict needed a second attempt)
_GUARD = 4
# a robot that fails takes back the plans of at most this many robots in its way, once
_REPAIR = 4
# ... and may do so this many times (a displaced robot that cannot replan at once waits its turn
# again at the back of the order)
_REPAIR_TRIES = 2
_INF = 1 << 60
# the clock of the attempts' pace (a module attribute so that tests can drive it)
_clock = time.monotonic
# a shortest-first attempt that fails at most one robot in this many is retried in that order
# (the failed robots first); otherwise the attempts go on in `_default_order`. Retried after
# more failures, on room-32-32-4 and maze-32-32-2 (strict rules, 100 robots) it solved with
# plans up to 25% longer than the other order's (room 100 scenario 3: 1.93 vs 1.55 x LB);
# warehouse-10-20-10-2-1 500 (5 failures) gains 15% by the retry
_FEW = 100
# with stop_when_stuck, an attempt ends after this many failures while fewer than three
# quarters of the robots are planned; an attempt in `_default_order` after the shortest-first
# ones, after _EARLY - 1 (see `_attempt`)
_EARLY = 3
# polishing a solved plan expands at most this many times the states of the attempt that
# solved it
_POLISH = 10
# a robot's search waiting for its goal to clear gives up one step of optimality after this
# many expansions per step of its trip, plus this many (see _sipp)
_PATIENCE = [2, 32]
# the weight of the heuristic in the searches of the shortest-first attempts (see _sipp): on
# den520d with 1000 robots (standard rules) 1.1 cuts the states expanded from 800k to 314k
# (9.2 s to 3.7 s at load 2.8) for a sum of costs of 1.019 instead of 1.013 times the lower bound
# (strict rules: 1.17M to 547k states, 1.029 to 1.037)
_WEIGHT = 1.1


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
        self.parked_from: list[int] = [_INF] * self.nv
        self.pending: set[int] = set(starts)  # starts of the robots not planned yet
        self.expanded = 0  # search states expanded by _sipp in this world (a measure of effort)
        self.weight = 1.0  # the heuristic's weight in the robots' searches (`_plan_one`)
        # busy[v]: the sorted times at which some robot is at v (the safe intervals of v are
        # the gaps, cut off at parked_from[v])
        self.busy: list[list[int]] = [[] for _ in range(self.nv)]
        for k, s in enumerate(starts):
            self.busy[s].append(0)
            self.occ[s] = k  # t = 0: everyone is at its start
            self.paths[k] = [s]  # until planned: assumed to stay
            if k in static:
                self.parked_from[s] = 0

    def pos(self, j: int, t: int) -> int:
        p = self.paths[j]
        return p[t] if t < len(p) else p[-1]

    def reserve(self, i: int, path: list[int]) -> None:
        nv = self.nv
        busy = self.busy
        for t, v in enumerate(path):
            if t:
                bisect.insort(busy[v], t)
            self.occ[t * nv + v] = i
        self.paths[i] = path
        self.pending.discard(path[0])
        self.parked_from[path[-1]] = len(path) - 1

    def unreserve(self, i: int) -> list[int]:
        """Take back agent i's plan (it counts as not planned again); returns the plan."""
        path = self.paths[i]
        nv = self.nv
        busy = self.busy
        for t, v in enumerate(path):
            if t:
                del self.occ[t * nv + v]
                times = busy[v]
                del times[bisect.bisect_left(times, t)]
        self.parked_from[path[-1]] = _INF
        self.paths[i] = [path[0]]
        self.pending.add(path[0])
        return path


def _sipp(
    world: _World,
    i: int,
    start: int,
    goal: int,
    h: list[int],
    deadline: float,
    budget: int,
    guard: int = 0,
    patience: int | None = None,
    *,
    bound: int | None = None,
    ties: Literal["h", "to_go"] = "h",
    weight: float = 1.0,
    tally: list[int] | None = None,
    effort: list[int] | None = None,
) -> list[int] | None:
    """Safe interval path planning for agent i; None when no path exists within the bounds.

    A state is (node, safe interval of that node) with the earliest time of arrival in it; the
    safe intervals are the gaps between the times at which planned robots occupy the node (up
    to the time a robot parks there), so a wait of any length is one step of the search.
    Vertex conflicts are ruled out by the intervals; swaps and right-angle following can only
    happen at the ends of an interval, where the move's departure is checked against the
    reservations (and postponed by a step when it fails). The search ends in the goal's last
    interval, the one that never closes (no planned robot passes there any more). The start
    guard (`guard` > 0): no arrival before step `guard` + 1 at the starts of robots not
    planned yet (`world.pending`).

    While the goal is still passed until step E, no arrival can be earlier than E: the final
    arrival of a state is at least max(g + h, E). Two search policies share these states and
    rules (one loop: they differ in the heap's key, the test that ends the search and
    patience):

    - ``ties="h"`` (prioritized planning): f = max(g + h, E), ties by h; the search ends as
      soon as no state left can arrive earlier than the best arrival found. f is a plateau on
      which every state with g + h <= E ties. When arriving at exactly E is impossible (the
      robot that passes last leaves the goal towards every free side), optimal A* must
      expand that whole plateau, an ellipse of detours up to E - h(start) steps, before it
      looks at E + 1: tens of thousands of states on an open map. So after `patience`
      expansions (default `_patience(h[start])`, 0: never) the floor E is raised by one step,
      and again after as many more: the answer is then at most that many steps later than the
      best possible, and the search stays proportionate to the trip. With `weight` w > 1 the
      key is max(g + w * h, E) (weighted A*: an arrival at most about w times the best, found
      deep first instead of after the whole plateau of equally short detours round the robots
      parked on the way): prioritized's shortest-first attempts use w = `_WEIGHT`.
    - ``ties="to_go"`` (refinement, robomove.mapf.refine): with r = max(g + h, E) - g the
      least time still to go, f = g + `weight` * r, ties by r (the states that have already
      waited for the goal first, rather than the whole space-time region before E by h); the
      search ends when the goal's last interval comes off the heap. `patience` is not used.

    `bound` (either policy): only paths that arrive for good by that step; every state whose
    final arrival would be later (max(g + h, E) > bound) is dropped, so a search that cannot
    meet the bound ends at once instead of running to `budget`. `budget` caps the expansions.
    The expansions of every search (except one the deadline cuts short) are added to
    `world.expanded` and to `effort[0]` when given; `tally`, if given, receives the number of
    expansions of a successful search.
    """
    if world.parked_from[goal] < _INF:
        return None
    nv = world.nv
    busy = world.busy
    parked_from = world.parked_from
    nbr = world.nbr
    occ_get = world.occ.get
    key_of = world.key
    raf = world.raf
    pending = world.pending
    bl = bisect.bisect_left
    b_goal = busy[goal]
    last = b_goal[-1] if b_goal else -1
    floor = last + 1 if occ_get(last * nv + goal, i) != i else 0  # E of the docstring
    cap = _INF if bound is None else bound
    f0 = max(h[start], floor)
    if f0 > cap:
        return None
    to_go = ties == "to_go"
    b_start = busy[start]
    k0 = bisect.bisect_right(b_start, 0)
    end0 = b_start[k0] - 1 if k0 < len(b_start) else _INF
    if parked_from[start] < _INF:
        end0 = min(end0, parked_from[start] - 1)
    key0 = k0 * nv + start
    best: dict[int, int] = {key0: 0}
    parent: dict[int, int] = {}
    # (f, tie, arrival, node, interval end, key): among equal f the state nearest the goal
    # (tie h) or with the least time to go (tie r)
    weighted = weight != 1.0 and not to_go
    heap: list[tuple[float, int, int, int, int, int]] = [
        (weight * f0, f0, 0, start, end0, key0)
        if to_go
        else (max(weight * h[start], floor) if weighted else f0, h[start], 0, start, end0, key0)
    ]
    expansions = 0
    check_at = 256  # the next expansion count at which the deadline is checked
    step = _patience(h[start]) if patience is None else patience
    raise_at = step if floor and step > 0 and not to_go else _INF
    # the earliest arrival in the goal's last interval found so far, and its state
    goal_at, goal_key = (0, key0) if start == goal and end0 >= _INF else (_INF, -1)
    paths = world.paths
    push = heapq.heappush
    pop = heapq.heappop
    while heap:
        _f, _h, t0, v, end_v, key = pop(heap)
        if best[key] != t0:
            continue
        if _f < floor and not to_go:
            # keyed before the floor was last raised: it now ties with the states at the floor
            # (the same order as re-keying the whole heap at the raise, for a fraction of it)
            push(heap, (floor, _h, t0, v, end_v, key))
            continue
        if goal_at <= _f:
            # "h": no state left can arrive earlier; "to_go": this is the goal's last interval
            # (the first state popped with f >= goal_at: its f is goal_at, its time to go 0)
            _count(world, expansions, tally, effort)
            return _unfold(parent, best, goal_key, nv)
        expansions += 1
        if expansions >= raise_at:
            # a step later than the best possible: the states on the plateau now tie with
            # those one step above it, and go by h
            raise_at += step
            floor = max(floor, int(_f)) + 1
        if expansions >= check_at:
            check_at += 256
            if time.monotonic() > deadline:
                raise _Timeout
        if expansions > budget:
            _count(world, expansions, None, effort)
            return None
        lim = end_v + 1  # the latest arrival at a neighbour
        top_v = lim if end_v < cap else cap  # ... that can still meet the bound
        t1 = t0 + 1  # the earliest arrival at a neighbour
        reach = cap - t1  # the longest trip left from a neighbour
        kv = key_of[v]
        for w in nbr[v]:
            hw = h[w]
            if hw < 0 or hw > reach:
                continue
            bw = busy[w]
            pw = parked_from[w]
            ta = t1  # earliest arrival at w
            k = bl(bw, ta)
            nb = len(bw)
            top = pw - 1 if pw <= top_v else top_v  # the latest arrival (before w's parker)
            while ta <= top:
                if k < nb and bw[k] == ta:  # w taken at ta: try its next gap
                    ta += 1
                    k += 1
                    continue
                end_w = bw[k] - 1 if k < nb else _INF
                if end_w >= pw and pw < _INF:
                    end_w = pw - 1
                nkey = k * nv + w
                old = best.get(nkey, _INF)
                if old <= ta:  # reached as early already: no arrival here can improve on it
                    if end_w >= _INF:
                        break
                    ta = end_w + 1
                    continue
                # leave v at tt - 1, arrive at w at tt: check swaps and following
                tt = ta
                if guard and tt <= guard and w in pending:
                    tt = guard + 1
                found = -1
                while tt <= end_w and tt <= lim:
                    d = tt - 1
                    # only at the ends of the intervals can someone be in the way
                    if tt == ta and k and bw[k - 1] == d:
                        j = occ_get(d * nv + w)
                        if j is not None and j != i:
                            # someone at w: it must leave, not towards v, and straight on
                            pj = paths[j]
                            nj = pj[tt] if tt < len(pj) else pj[-1]
                            if nj in (v, w) or (not raf and 2 * key_of[w] != kv + key_of[nj]):
                                tt += 1
                                continue
                    if d == end_v:
                        f = occ_get(tt * nv + v)
                        if f is not None and f != i:
                            # someone enters v as we leave: it must follow straight on
                            pf = paths[f]
                            nf = pf[d] if d < len(pf) else pf[-1]
                            if nf == w or (not raf and 2 * kv != key_of[nf] + key_of[w]):
                                tt += 1
                                continue
                    found = tt
                    break
                if found >= 0 and found < old:
                    fw = found + hw
                    if fw < floor:
                        fw = floor
                    if fw <= cap:
                        best[nkey] = found
                        parent[nkey] = key
                        if w == goal and end_w >= _INF and found < goal_at:
                            goal_at, goal_key = found, nkey
                            if found <= _f and not to_go:  # "to_go" ends when it pops it
                                _count(world, expansions, tally, effort)
                                return _unfold(parent, best, nkey, nv)
                        if to_go:
                            rem = fw - found
                            push(heap, (found + weight * rem, rem, found, w, end_w, nkey))
                        elif weighted:
                            kw = found + weight * hw
                            push(heap, (kw if kw > floor else floor, hw, found, w, end_w, nkey))
                        else:
                            push(heap, (fw, hw, found, w, end_w, nkey))
                if end_w >= _INF:
                    break
                ta = end_w + 1
    _count(world, expansions, None, effort)
    return None


def _count(
    world: _World, expansions: int, tally: list[int] | None, effort: list[int] | None
) -> None:
    """Book a search's expansions (see `_sipp`; `tally` only for a successful search)."""
    world.expanded += expansions
    if tally is not None:
        tally.append(expansions)
    if effort is not None:
        effort[0] += expansions


def _patience(distance: int) -> int:
    """Expansions after which a search for a trip of `distance` steps accepts one step more."""
    return _PATIENCE[0] * distance + _PATIENCE[1]


def _unfold(parent: dict[int, int], arrival: dict[int, int], key: int, nv: int) -> list[int]:
    """The step-by-step path that ends in state `key` (waits spelled out)."""
    chain = [key]
    while chain[-1] in parent:
        chain.append(parent[chain[-1]])
    chain.reverse()
    path: list[int] = []
    for a, b in itertools.pairwise(chain):
        v = a % nv
        path.extend([v] * (arrival[b] - arrival[a]))
    path.append(chain[-1] % nv)
    return path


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
    repair: bool = True,
    priorities: Sequence[int] | None = None,
    stop_when_stuck: bool = False,
    polish: float = 0.0,
) -> MapfResult:
    """Plan agents one at a time in `order` (default: `_shortest_first`, then `_default_order`
    once the attempts in that order look hopeless, see the module docstring).

    `priorities` (larger is more important), when given without `order`, decide both default
    orders first: higher priorities first, the orders' own rules only among equals.

    Status: "solved" with every path; "incomplete" with `failed` agents (when `partial`, the
    plan keeps them at their starts and is valid for all agents, else `paths` is None);
    "infeasible" when some goal cannot be reached from its start even alone; "timeout".
    Without `partial` (the caller has a fallback), each attempt stops once one robot in twenty
    has failed.
    An attempt looks hopeless when it fails one robot in twenty (and at least two), or no
    fewer robots than the attempt before it in the same order; without `order`, the first
    shortest-first attempt that looks hopeless or fails more than one robot in `_FEW`
    switches to `_default_order` (its first attempt is not compared with the earlier ones).
    With `stop_when_stuck` (for a caller with a faster fallback), the retries end as soon as
    an attempt in the last order looks hopeless, or took longer than the time left (the next
    one, with wider repairs, is no faster). Measured on MovingAI maps, attempts that go on to
    succeed fail few robots and fewer each time; those that never do stall or get worse.
    With `stop_when_stuck`, each attempt also ends from the inside (see `_attempt`): at its
    third failure (second, in the goal-crossing order after shortest-first attempts) while
    fewer than three quarters of the robots are planned, or once its pace over the robots
    planned so far says it cannot finish before `deadline`.
    With `repair`, a robot that finds no path takes back the plans of a few robots in its way
    (parked on its shortest path, or about to run over its start), goes first, and replans them.
    `rng` shuffles the order of later retries. `distances`, if given, is
    ``robomove.mapf.distances.distance_table(graph, goals)`` computed already by the caller.
    `polish` > 0: once solved, up to that many more seconds (within `deadline`, and no more
    search effort than `_POLISH` times the solving attempt's) go to `_polish`, which moves
    robots that waited for their goal to clear ahead of the robot that passed last and keeps
    the new order when the sum of costs falls.
    """
    s_arr = np.asarray(starts, dtype=np.int64).reshape(-1)
    g_arr = np.asarray(goals, dtype=np.int64).reshape(-1)
    n = len(s_arr)
    t0 = time.monotonic()
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64))
    if len(set(s_arr.tolist())) < n or len(set(g_arr.tolist())) < n:
        return MapfResult("infeasible", None, message="two agents share a start or a goal")
    try:
        dist = distance_table(graph, g_arr, deadline=deadline) if distances is None else distances
    except DistanceTimeout as exc:
        message = str(exc)
        return MapfResult("timeout", None, message=message)
    d0 = dist[np.arange(n), s_arr]
    unreachable = np.nonzero(d0 < 0)[0].tolist()
    if unreachable:
        return MapfResult(
            "infeasible",
            None,
            failed=tuple(int(a) for a in unreachable),
            message=f"goal unreachable from start for agent(s) {unreachable}",
        )
    # the order of the first attempt, and the fresh order of the attempt after it fails
    fresh: list[int] | None = None
    if order is None:
        base = _shortest_first(s_arr, dist, priorities)
        fresh = _default_order(graph, s_arr, g_arr, dist, priorities)
    else:
        base = [int(a) for a in order]
    if sorted(base) != list(range(n)):
        raise ValueError("order must be a permutation of the agents")
    # a search that expands this many states gives up: in a crowd, a robot walled in by the
    # paths before it would otherwise explore the whole space-time volume
    budget = 10 * graph.num_nodes + 10000
    best: tuple[list[int], list[int]] | None = None  # (order, failed)
    attempt_order = base
    attempts = 0
    rounds = 0  # attempts in the current order (its retries widen the repairs)
    prev_failed = n + 1  # failures of the previous attempt
    effort: list[int] = []  # the search states each attempt expanded
    try:
        while attempts < max_attempts:
            attempts += 1
            rounds += 1
            started = time.monotonic()
            # the shortest-first attempts search weighted (`_WEIGHT`); the attempts in the
            # other order, exactly, and end at their second early failure (see `_attempt`)
            first_order = order is None and fresh is not None
            weight = _WEIGHT if first_order else 1.0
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
                pace=stop_when_stuck,
                effort=effort,
                early=(_EARLY if first_order or order is not None else _EARLY - 1)
                if stop_when_stuck
                else 0,
                repair=_REPAIR << (rounds - 1) if repair else 0,
                weight=weight,
            )
            if not failed:
                trials = 0
                unpolished = sum(len(p) - 1 for p in paths)
                if polish > 0:
                    paths, trials = _polish(
                        graph,
                        s_arr,
                        g_arr,
                        dist,
                        attempt_order,
                        paths,
                        min(deadline, time.monotonic() + polish),
                        budget,
                        _REPAIR << (rounds - 1) if repair else 0,
                        priorities,
                        time.monotonic() - started,
                        _POLISH * effort[-1],
                        weight,
                    )
                res = _result("solved", paths, (), attempts, t0)
                if polish > 0:
                    res.stats["polish_trials"] = trials
                    res.stats["unpolished_soc"] = unpolished
                return res
            if best is None or len(failed) < len(best[1]):
                best = (attempt_order, failed)
            if stop_when_stuck and deadline - time.monotonic() < time.monotonic() - started:
                break
            hopeless = len(failed) >= max(2, n // 20) or len(failed) >= prev_failed
            if fresh is not None and (hopeless or _FEW * len(failed) > n):
                # the shortest-first order looks hopeless (it fails fast where parked robots
                # block corridors), or failed more than one robot in `_FEW`: the order that
                # keeps goals out of the way starts afresh
                attempt_order, fresh, rounds, prev_failed = fresh, None, 0, n + 1
                continue
            if stop_when_stuck and hopeless:
                break
            prev_failed = len(failed)
            retry = set(failed)
            rest = [a for a in attempt_order if a not in retry]
            if rounds >= 2:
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
                graph,
                s_arr,
                g_arr,
                dist,
                best[0],
                failed_set,
                deadline,
                budget,
                repair=_REPAIR if repair else 0,
            )
            if not failed:
                break
            failed_set |= set(failed)
    except _Timeout:
        return MapfResult("timeout", None, message="time limit reached during prioritized planning")
    return _result("incomplete", paths, tuple(sorted(failed_set)), attempts, t0)


def _shortest_first(
    starts: IntArray, dist: npt.NDArray[np.int32], priorities: Sequence[int] | None = None
) -> list[int]:
    """The first attempt's order: the robots' own `priorities` first (higher first), then the
    shortest trips first (ties by agent index).

    A robot cannot finish before the last pass of the robots before it over its goal (the
    floor E of `_sipp`). When those robots have shorter trips, they have mostly passed by the
    time it could arrive at all, so almost nobody waits for a goal to clear; the price is a
    detour round the goals parked earlier, small on open maps. On den520d with 500 robots this
    takes the first plan from 1.112 to 1.007 times the lower bound (standard rules, exact
    searches; 1.011 weighted by `_WEIGHT`), with 1000 robots from 1.156 to 1.013 (1.019);
    strict rules 1.134 to 1.014 (1.018) and 1.185 to 1.029 (1.037). Where parked robots close
    corridors (maze-32-32-2) it fails fast, and the next attempt plans in `_default_order`.
    """
    n = len(starts)
    length = dist[np.arange(n), starts].astype(np.int64)
    prio = np.zeros(n, dtype=np.int64) if priorities is None else np.asarray(priorities, np.int64)
    return [int(a) for a in np.lexsort((np.arange(n), length, -prio))]


def _default_order(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    dist: npt.NDArray[np.int32],
    priorities: Sequence[int] | None = None,
) -> list[int]:
    """A priority order that keeps parked goals out of the others' way.

    The robots' own `priorities`, if given, come first (higher first); the rule below orders
    robots of equal priority.

    Each robot's greedy shortest path (all robots stepped together with numpy) is traced, and
    every node counts the paths through it. A robot whose goal many others cross goes late (it
    parks once they have passed, instead of closing their corridor), one whose start others
    cross goes early (it gets out of their way before they come); ties go to the longer trip.
    """
    n = len(starts)
    agents = np.arange(n)
    through = path_visits(graph, starts, dist)
    goal_cross = through[goals] - 1  # minus the robot's own arrival
    start_cross = through[starts] - 1
    length = dist[agents, starts].astype(np.int64)
    prio = np.zeros(n, dtype=np.int64) if priorities is None else np.asarray(priorities, np.int64)
    keys = np.lexsort((-length, goal_cross - start_cross, -prio))
    return [int(a) for a in keys]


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
    repair: int = _REPAIR,
    pace: bool = False,
    early: int = 0,
    fixed: Sequence[tuple[int, list[int]]] = (),
    effort: list[int] | None = None,
    weight: float = 1.0,
) -> tuple[list[list[int]], list[int]]:
    """One pass in `order`; agents in `static` stand still. Returns paths and failed agents
    (with `stop_early`, the pass ends once one robot in twenty has failed).

    With `early` > 0, the pass ends (the robots not planned yet count as failed) once that
    many robots have failed while fewer than three quarters of the robots were planned:
    later robots find the space more crowded, so failures that early foretell many more. On
    the MovingAI maps (random, room, maze: scenarios 1-6; warehouse 500-1000: 1-4; den520d)
    no pass in `_default_order` that went on to succeed, or was followed by one that did, had
    more than one such failure; random-32-32-10 with 400 robots has its third at about 240 of
    400 planned. `solve_prioritized` therefore ends the attempts in that order at the second
    (`_EARLY` - 1): on warehouse-10-20-10-2-1 with 1000 robots (standard rules, scenarios 1-4)
    they now give up after 1.6-4.6 s instead of 3.6-8.6 s (machine load 2). Shortest-first
    passes keep `_EARLY`: with 500 robots there (scenarios 1 and 4) the first one has two early
    failures and its retry solves, 15% cheaper than the other order.

    With `pace`, the pass also ends (the robots not planned yet count as failed) once the
    mean time per robot so far, times the robots still to plan, says it cannot finish by
    `deadline` (checked from a fifth of the robots on, every twentieth). Later robots cost
    more than earlier ones (they plan around more reservations; on den520d with 500 robots the
    last tenth takes a third of the time), so the projection errs on the side of going on;
    the rate of the last robots alone would not: it comes in bursts (den520d with 1000 robots,
    scenario 2, finishes in 6 s, but a burst at 350 robots projected more than 8.5 s).

    `fixed` (agent, path) pairs are reserved first, as if planned already in that order (the
    paths must be conflict-free among themselves); `order` then holds the other agents.
    `effort`, if given, receives the number of search states the pass expanded.
    """
    s_list = starts.tolist()
    world = _World(graph, s_list, static)
    world.weight = weight
    failed: list[int] = []
    planned: list[int] = []  # in priority order
    for j, fixed_path in fixed:
        world.reserve(j, fixed_path)
        planned.append(j)
    queue = deque(order)
    repairs: dict[int, int] = {}
    total = len(set(order) - static)
    tenth = max(1, total // 10)
    began = _clock()
    checked = 0  # the number of planned robots at the last check of the pace
    early_failed = 0
    while queue:
        i = queue.popleft()
        if i in static:
            continue
        now = _clock()
        if now > deadline:
            raise _Timeout
        if pace and len(planned) >= max(2 * tenth, checked + tenth // 2 + 1):
            # the mean time per robot so far, times the robots still to plan
            checked = len(planned)
            if now + (now - began) / checked * (total - checked) > deadline:
                if effort is not None:
                    effort.append(world.expanded)
                return [world.paths[k] for k in range(len(s_list))], failed + [
                    j for j in [i, *queue] if j not in static
                ]
        path = _plan_one(world, i, s_list[i], int(goals[i]), dist, deadline, budget)
        if path is not None:
            world.reserve(i, path)
            planned.append(i)
            continue
        lost = None
        if repair and repairs.get(i, 0) < _REPAIR_TRIES:
            repairs[i] = repairs.get(i, 0) + 1
            lost = _repair(world, i, s_list, goals, dist, planned, deadline, budget, repair)
        if lost is None:
            failed.append(i)
            if stop_early and len(failed) >= max(1, len(order) // 20):
                break
            if early and 4 * len(planned) < 3 * total:
                early_failed += 1
                if early_failed >= early:
                    if effort is not None:
                        effort.append(world.expanded)
                    return [world.paths[k] for k in range(len(s_list))], failed + [
                        j for j in queue if j not in static
                    ]
            continue
        # i is planned; the robots it displaced and could not replan go to the back again
        gone = set(lost)
        planned[:] = [j for j in planned if j not in gone]
        planned.append(i)
        queue.extend(lost)
    paths = [world.paths[k] for k in range(len(s_list))]
    if effort is not None:
        effort.append(world.expanded)
    return paths, failed


def _plan_one(
    world: _World,
    i: int,
    start: int,
    goal: int,
    dist: npt.NDArray[np.int32],
    deadline: float,
    budget: int,
) -> list[int] | None:
    """Agent i's path around the reservations (first with the start guard, then without)."""
    h = dist[i].tolist()
    world.pending.discard(start)
    path = _sipp(world, i, start, goal, h, deadline, budget, _GUARD, weight=world.weight)
    if path is None and _GUARD:
        path = _sipp(world, i, start, goal, h, deadline, budget, weight=world.weight)
    return path


def _repair(
    world: _World,
    i: int,
    starts: list[int],
    goals: IntArray,
    dist: npt.NDArray[np.int32],
    planned: list[int],
    deadline: float,
    budget: int,
    limit: int,
) -> list[int] | None:
    """Agent i found no path: take back the plans of the robots most likely in its way (those
    parked on its shortest path, or soon passing its start), plan i first, then them again.

    Returns the robots that could not be replanned (i is planned), or None when i still has no
    path (then everything is as before). Each pair of robots is still checked by the one planned
    later, so the plan stays valid.
    """
    start, goal = starts[i], int(goals[i])
    h = dist[i].tolist()
    on_path = {start}
    v = start
    while h[v] > 0:
        v = next(w for w in world.nbr[v] if h[w] == h[v] - 1)
        on_path.add(v)
    g_list = goals.tolist()
    blockers = [j for j in reversed(planned) if g_list[j] in on_path]
    nv = world.nv
    for t in range(1, _GUARD + 2):
        j = world.occ.get(t * nv + start, i)
        if j != i and j not in blockers:
            blockers.append(j)
    blockers = blockers[:limit]
    if not blockers:
        return None
    order = [j for j in planned if j in set(blockers)]
    old = {j: world.unreserve(j) for j in order}
    path = _plan_one(world, i, start, goal, dist, deadline, budget)
    if path is None:
        for j in order:
            world.reserve(j, old[j])
            world.pending.discard(starts[j])
        return None
    world.reserve(i, path)
    lost: list[int] = []
    for j in order:
        pj = _plan_one(world, j, starts[j], g_list[j], dist, deadline, budget)
        if pj is None:
            lost.append(j)
        else:
            world.reserve(j, pj)
    return lost


def _polish(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    dist: npt.NDArray[np.int32],
    order: list[int],
    paths: list[list[int]],
    until: float,
    budget: int,
    repair: int,
    priorities: Sequence[int] | None,
    trial_seconds: float,
    effort: int = _INF,
    weight: float = 1.0,
) -> tuple[list[list[int]], int]:
    """Improve a solved plan by changing the order; returns the best paths and the trials run.

    Much of a prioritized plan's excess cost is robots waiting near their goal until the
    robots before them have passed over it (their searches start at the floor E, see `_sipp`).
    Each trial takes the robot i with the largest delay (arrival minus distance) whose goal
    was passed late by an earlier robot, moves it just ahead of the robot j that passed last
    (which then detours round the parked robot, usually for a step or two), and replans i and
    everyone from j on in the new order around the unchanged paths of the robots before j;
    the order is kept when every robot is planned and the sum of costs fell. Robots of a
    lower priority never move ahead of higher ones. The trials stop once they have expanded
    `effort` search states in all (a measure that, unlike time, does not depend on the
    machine), or when one as long as the last would not end before `until`; each (robot,
    passer) pair is tried once. On random-32-32-10 with 100 robots, ten times the solving
    attempt's effort (16 trials, 0.3 s) takes the sum of costs from 1.27 to 1.15 times the
    lower bound.
    """
    n = len(starts)
    d0 = dist[np.arange(n), starts].tolist()
    g_list = goals.tolist()
    owner = {g: i for i, g in enumerate(g_list)}
    prio = [0] * n if priorities is None else [int(p) for p in priorities]
    soc = sum(len(p) - 1 for p in paths)
    tried: set[tuple[int, int]] = set()
    trials = 0
    spent: list[int] = []  # the effort of each trial
    while True:
        now = time.monotonic()
        if sum(spent) >= effort or now + trial_seconds > until:
            break
        pos = {a: k for k, a in enumerate(order)}
        last: dict[int, tuple[int, int]] = {}  # goal owner -> (last time, robot) of the others
        for j, p in enumerate(paths):
            for t, v in enumerate(p):
                i = owner.get(v, j)
                if i != j and t >= last.get(i, (-1, -1))[0]:
                    last[i] = (t, j)
        best: tuple[int, int, int] | None = None  # (delay, robot, passer)
        for i, (t, j) in last.items():
            delay = len(paths[i]) - 1 - d0[i]
            if (
                delay > 0
                and t + 1 >= d0[i]  # the pass can have held i up
                and pos[j] < pos[i]
                and prio[i] >= prio[j]
                and (i, j) not in tried
                and (best is None or delay > best[0])
            ):
                best = (delay, i, j)
        if best is None:
            break
        _, i, j = best
        tried.add((i, j))
        new = [a for a in order if a != i]
        cut = new.index(j)
        new.insert(cut, i)
        trials += 1
        try:
            # the robots before j keep their paths (conflict-free among themselves); i and
            # everyone from j on are planned again around them, so the plan stays valid
            cand, failed = _attempt(
                graph,
                starts,
                goals,
                dist,
                new[cut:],
                set(),
                until,
                budget,
                stop_early=True,
                repair=repair,
                fixed=[(a, paths[a]) for a in new[:cut]],
                effort=spent,
                weight=weight,
            )
        except _Timeout:
            break
        trial_seconds = time.monotonic() - now
        cost = sum(len(p) - 1 for p in cand)
        if not failed and cost < soc:
            paths, order, soc = cand, new, cost
    return paths, trials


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
