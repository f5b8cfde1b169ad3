"""Safe interval path planning (SIPP) for one agent around the reservations of the others.

A state is (node, safe interval of that node) with the earliest time of arrival in it; the
safe intervals are the gaps between the times at which reserved robots occupy the node (up to
the time a robot parks there; robomove.mapf.reservations), so a wait of any length is one step
of the search. Vertex conflicts are ruled out by the intervals; swaps and following can only
happen at the ends of an interval, where the move's departure is checked against the
reservations with the conflict rule (robomove.mapf.conflict) and postponed by a step when it
fails. The search ends in the goal's last interval, the one that never closes (no reserved
robot passes there any more). The start guard (`SippPolicy.guard` > 0): no arrival before step
guard + 1 at the starts of robots not planned yet (`pending`).

While the goal is still passed until step E, no arrival can be earlier than E: the final
arrival of a state is at least max(g + h, E). Two search policies share these states and rules
(one loop: they differ in the heap's key, the test that ends the search and patience):

- ``ties="h"`` (prioritized planning): f = max(g + h, E), ties by h; the search ends as soon as
  no state left can arrive earlier than the best arrival found. f is a plateau on which every
  state with g + h <= E ties. When arriving at exactly E is impossible (the robot that passes
  last leaves the goal towards every free side), optimal A* must expand that whole plateau, an
  ellipse of detours up to E - h(start) steps, before it looks at E + 1. So after `patience`
  expansions (default `patience_for(h[start])`, 0: never) the floor E is raised by one step,
  and again after as many more: the answer is then at most that many steps later than the best
  possible, and the search stays proportionate to the trip. With `weight` w > 1 the key is
  max(g + w * h, E) (weighted A*: an arrival at most about w times the best, found deep first
  instead of after the whole plateau of equally short detours round the parked robots).
- ``ties="to_go"`` (refinement): with r = max(g + h, E) - g the least time still to go,
  f = g + `weight` * r, ties by r (the states that have already waited for the goal first); the
  search ends when the goal's last interval comes off the heap. `patience` is not used.

`SippLimits.bound` (either policy): only paths that arrive for good by that step; every state
whose final arrival would be later is dropped, so a search that cannot meet the bound ends at
once. `budget` caps the expansions. The expansions of every search (except one the deadline
cuts short, which raises SearchTimeout) are added to `ReservationTable.expanded`.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import time
from typing import Literal, NamedTuple

from robomove.mapf.reservations import INF, ReservationTable

# a search waiting for its goal to clear gives up one step of optimality after this many
# expansions per step of its trip, plus this many
PATIENCE = (2, 32)
_CHECK_EVERY = 256  # expansions between looks at the clock
_EXACT, _WEIGHTED, _TO_GO = 0, 1, 2  # the heap keys of the policies


class SearchTimeout(Exception):
    """The deadline passed during a search."""


# named tuples, cheap to make: every search is handed new ones
class SippQuery(NamedTuple):
    """What to plan: agent `agent` from `start` to `goal`; ``h[v]`` its distance from v."""

    agent: int
    start: int
    goal: int
    h: list[int]


class SippPolicy(NamedTuple):
    """How the search orders its states (see the module docstring)."""

    ties: Literal["h", "to_go"] = "h"  # prioritized planning's policy, or the refinement's
    weight: float = 1.0  # the heuristic's weight (1: exact)
    guard: int = 0  # the starts of robots not planned yet are closed until this step
    patience: int | None = None  # expansions per step given up ("h"; None: patience_for)


class SippLimits(NamedTuple):
    """When the search gives up."""

    deadline: float  # a time.monotonic() value: SearchTimeout after it
    budget: int  # the most states expanded (then None)
    bound: int | None = None  # only paths that arrive for good by this step


def patience_for(distance: int) -> int:
    """Expansions after which a search for a trip of `distance` steps accepts one step more."""
    return PATIENCE[0] * distance + PATIENCE[1]


def sipp(
    table: ReservationTable, query: SippQuery, policy: SippPolicy, limits: SippLimits
) -> list[int] | None:
    """The agent's path (one node per step, waits spelled out, ending at its goal for good)
    around the reservations in `table`; None when there is none within the limits."""
    if table.parked_from[query.goal] < INF:
        return None
    search = _Sipp(table, query, policy, limits)
    if search.f0 > search.cap:
        return None
    return search.run()


class _Sipp:
    """The state of one search: the open heap, the best arrival per state and the floor E."""

    def __init__(
        self, table: ReservationTable, query: SippQuery, policy: SippPolicy, limits: SippLimits
    ) -> None:
        self.table = table
        self.i, self.goal, self.h = query.agent, query.goal, query.h
        self.policy, self.limits = policy, limits
        start, nv = query.start, table.nv
        self.floor = table.goal_floor(query.agent, query.goal)  # E of the module docstring
        self.cap = INF if limits.bound is None else limits.bound
        self.f0 = max(self.h[start], self.floor)
        to_go = policy.ties == "to_go"
        self.mode = _TO_GO if to_go else _WEIGHTED if policy.weight != 1.0 else _EXACT
        b_start = table.busy[start]
        k0 = bisect.bisect_right(b_start, 0)
        end0 = b_start[k0] - 1 if k0 < len(b_start) else INF
        if table.parked_from[start] < INF:
            end0 = min(end0, table.parked_from[start] - 1)
        key0 = k0 * nv + start
        self.best: dict[int, int] = {key0: 0}
        self.parent: dict[int, int] = {}
        w, h0 = policy.weight, self.h[start]
        first = max(w * h0, self.floor) if self.mode == _WEIGHTED else self.f0
        # (f, tie, arrival, node, interval end, key): among equal f the state nearest the goal
        # (tie h) or with the least time still to go (tie r)
        self.heap: list[tuple[float, int, int, int, int, int]] = [
            (w * self.f0, self.f0, 0, start, end0, key0)
            if to_go
            else (first, h0, 0, start, end0, key0)
        ]
        step = patience_for(h0) if policy.patience is None else policy.patience
        self.step = step
        self.raise_at = step if self.floor and step > 0 and not to_go else INF
        # the earliest arrival in the goal's last interval found so far, and its state
        self.goal_at, self.goal_key = (0, key0) if start == self.goal and end0 >= INF else (INF, -1)

    def run(self) -> list[int] | None:
        """The search: pop the state with the least key, queue the states reachable from it.

        One loop: the expansion of a state and the checks at the ends of the intervals are
        written into it rather than called, so that the search's constants are bound to local
        names once per search, not once per state or move (a search expands up to
        `SippLimits.budget` states; docs/benchmarks.md, "SIPP as one loop again")."""
        table, h, goal, nv = self.table, self.h, self.goal, self.table.nv
        busy, parked_from, nbr, pending = table.busy, table.parked_from, table.nbr, table.pending
        heap, best, parent = self.heap, self.best, self.parent
        pop, push, best_get, bisect_left = (
            heapq.heappop,
            heapq.heappush,
            self.best.get,
            bisect.bisect_left,
        )
        i, follow, paths, occ_get = self.i, table.follow, table.paths, table.occ.get
        place, direction = table.key, table.direction
        mode, wt, guard, cap = self.mode, self.policy.weight, self.policy.guard, self.cap
        exact, weighted, never = mode == _EXACT, mode == _WEIGHTED, INF
        budget, deadline, step = self.limits.budget, self.limits.deadline, self.step
        goal_at, goal_key, floor, raise_at = self.goal_at, self.goal_key, self.floor, self.raise_at
        # a state keyed below `low` was keyed before the floor was last raised ("h" only)
        low = -1 if mode == _TO_GO else floor
        check_at, expansions = _CHECK_EVERY, 0
        event = min(raise_at, check_at, budget + 1)  # the next expansion count with a check
        while heap:
            f, hf, t0, v, end_v, key = pop(heap)
            if best[key] != t0:
                continue
            if f < low:
                # it now ties with the states at the floor (the same order as re-keying the
                # whole heap at the raise)
                push(heap, (floor, hf, t0, v, end_v, key))
                continue
            if goal_at <= f:
                # "h": no state left can arrive earlier; "to_go": this is the goal's last
                # interval (the first state popped with f >= goal_at)
                return self._done(goal_key, expansions)
            expansions += 1
            if expansions >= event:
                if expansions >= raise_at:
                    # a step later than the best possible: the states on the plateau now tie
                    # with those one step above it, and go by h
                    raise_at += step
                    floor = low = max(floor, int(f)) + 1
                if expansions >= check_at:
                    check_at += _CHECK_EVERY
                    if time.monotonic() > deadline:
                        raise SearchTimeout
                if expansions > budget:
                    break
                event = min(raise_at, check_at, budget + 1)
            # the expansion of (v, the interval ending at end_v) reached at t0
            lim = end_v + 1  # the latest arrival at a neighbour
            top_v = lim if end_v < cap else cap  # ... that can still meet the bound
            t1 = t0 + 1  # the earliest arrival at a neighbour
            reach = cap - t1  # the longest trip left from a neighbour that meets the bound
            for w in nbr[v]:
                hw = h[w]
                if hw < 0 or hw > reach:  # no trip left from w that meets the bound
                    continue
                bw, pw, ta = busy[w], parked_from[w], t1  # ta: the earliest arrival at w
                k, nb = bisect_left(bw, ta), len(bw)
                top = pw - 1 if pw <= top_v else top_v  # the latest arrival (before w's parker)
                while ta <= top:
                    if k < nb:
                        end_w = bw[k] - 1  # the end of w's gap from ta, if w is free at ta
                        if end_w < ta:  # w taken at ta: try its next gap
                            ta += 1
                            k += 1
                            continue
                        if end_w >= pw:  # up to w's parker
                            end_w = pw - 1
                    else:
                        end_w = pw - 1 if pw < never else never
                    nkey = k * nv + w
                    old = best_get(nkey, never)
                    if old > ta:
                        tt = guard + 1 if guard and ta <= guard and w in pending else ta
                        last = end_w if end_w < lim else lim
                        taken = tt == ta and k > 0 and bw[k - 1] == ta - 1  # w taken just before
                        if taken or tt == lim:
                            # at an interval's end someone may be in the way: the earliest
                            # arrival from tt to last whose move v -> w keeps the conflict rule
                            found, d_move, kw = -1, direction[place[w] - place[v]], place[w]
                            while tt <= last:
                                if taken:  # the robot at w a step before must leave it ahead
                                    taken = False
                                    j = occ_get((tt - 1) * nv + w)
                                    if j is not None and j != i:
                                        pj = paths[j]
                                        nj = pj[tt] if tt < len(pj) else pj[-1]
                                        if not follow[direction[place[nj] - kw]][d_move]:
                                            tt += 1
                                            continue
                                if tt == lim:  # a robot entering v as the agent leaves it
                                    j = occ_get(tt * nv + v)
                                    if j is not None and j != i:
                                        pj = paths[j]
                                        nj = pj[end_v] if end_v < len(pj) else pj[-1]
                                        if not follow[d_move][direction[place[v] - place[nj]]]:
                                            tt += 1
                                            continue
                                found = tt
                                break
                        else:
                            found = tt if tt <= last else -1
                        if 0 <= found < old:
                            fw = found + hw
                            if fw < floor:
                                fw = floor
                            if fw <= cap:
                                best[nkey] = found
                                parent[nkey] = key
                                if w == goal and end_w >= never and found < goal_at:
                                    goal_at, goal_key = found, nkey
                                    if found <= f and mode != _TO_GO:  # "to_go" ends at its pop
                                        return self._done(nkey, expansions)
                                if exact:
                                    push(heap, (fw, hw, found, w, end_w, nkey))
                                elif weighted:
                                    fk = found + wt * hw
                                    push(
                                        heap,
                                        (fk if fk > floor else floor, hw, found, w, end_w, nkey),
                                    )
                                else:  # to go
                                    rem = fw - found
                                    push(heap, (found + wt * rem, rem, found, w, end_w, nkey))
                    if end_w >= never:
                        break
                    ta = end_w + 1
        table.expanded += expansions
        return None

    def _done(self, key: int, expansions: int) -> list[int]:
        self.table.expanded += expansions
        return _unfold(self.parent, self.best, key, self.table.nv)


def _unfold(parent: dict[int, int], arrival: dict[int, int], key: int, nv: int) -> list[int]:
    """The step-by-step path that ends in state `key` (waits spelled out)."""
    chain = [key]
    up = parent.get(key)
    while up is not None:
        chain.append(up)
        up = parent.get(up)
    chain.reverse()
    path: list[int] = []
    for a, b in itertools.pairwise(chain):
        v = a % nv
        path.extend([v] * (arrival[b] - arrival[a]))
    path.append(chain[-1] % nv)
    return path
