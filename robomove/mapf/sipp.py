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
from dataclasses import dataclass
from typing import Literal

from robomove.mapf.conflict import follow_table
from robomove.mapf.reservations import INF, ReservationTable

# a search waiting for its goal to clear gives up one step of optimality after this many
# expansions per step of its trip, plus this many
PATIENCE = (2, 32)
_CHECK_EVERY = 256  # expansions between looks at the clock
_EXACT, _WEIGHTED, _TO_GO = 0, 1, 2  # the heap keys of the policies


class SearchTimeout(Exception):
    """The deadline passed during a search."""


@dataclass(frozen=True)
class SippQuery:
    """What to plan: agent `agent` from `start` to `goal`; ``h[v]`` its distance from v."""

    agent: int
    start: int
    goal: int
    h: list[int]


@dataclass(frozen=True)
class SippPolicy:
    """How the search orders its states (see the module docstring)."""

    ties: Literal["h", "to_go"] = "h"  # prioritized planning's policy, or the refinement's
    weight: float = 1.0  # the heuristic's weight (1: exact)
    guard: int = 0  # the starts of robots not planned yet are closed until this step
    patience: int | None = None  # expansions per step given up ("h"; None: patience_for)


@dataclass(frozen=True)
class SippLimits:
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
        self.follow = follow_table(right_angle_follow=table.right_angle_follow)
        start, nv = query.start, table.nv
        self.floor = table.goal_floor(query.agent, query.goal)  # E of the module docstring
        self.cap = INF if limits.bound is None else limits.bound
        self.f0 = max(self.h[start], self.floor)
        self.to_go = policy.ties == "to_go"
        self.weighted = policy.weight != 1.0 and not self.to_go
        b_start = table.busy[start]
        k0 = bisect.bisect_right(b_start, 0)
        end0 = b_start[k0] - 1 if k0 < len(b_start) else INF
        if table.parked_from[start] < INF:
            end0 = min(end0, table.parked_from[start] - 1)
        key0 = k0 * nv + start
        self.best: dict[int, int] = {key0: 0}
        self.parent: dict[int, int] = {}
        w, h0 = policy.weight, self.h[start]
        first = max(w * h0, self.floor) if self.weighted else self.f0
        self.heap: list[tuple[float, int, int, int, int, int]] = [
            (w * self.f0, self.f0, 0, start, end0, key0)
            if self.to_go
            else (first, h0, 0, start, end0, key0)
        ]
        step = patience_for(h0) if policy.patience is None else policy.patience
        self.step = step
        self.raise_at = step if self.floor and step > 0 and not self.to_go else INF
        # the earliest arrival in the goal's last interval found so far, and its state
        self.goal_at, self.goal_key = (0, key0) if start == self.goal and end0 >= INF else (INF, -1)
        self.nv = nv
        self.occ_get, self.key, self.direction = table.occ.get, table.key, table.direction
        self.w = policy.weight
        self.mode = _TO_GO if self.to_go else _WEIGHTED if self.weighted else _EXACT
        # what the expansions read, unpacked at once
        self.lists = (
            table.busy,
            table.parked_from,
            table.nbr,
            self.h,
            self.cap,
            self.best,
            self.parent,
            self.heap,
            policy.guard,
            table.pending,
        )
        self.tail = (self.goal, self.mode, self.w, nv, heapq.heappush, self._departure)
        # what the departure checks read
        self.rules = (
            self.i,
            nv,
            self.follow,
            table.paths,
            self.occ_get,
            table.key,
            table.direction,
        )

    def run(self) -> list[int] | None:
        heap, best, pop, push = self.heap, self.best, heapq.heappop, heapq.heappush
        expand, to_go = self._expand, self.to_go
        budget, deadline = self.limits.budget, self.limits.deadline
        check_at, expansions, raise_at, floor = _CHECK_EVERY, 0, self.raise_at, self.floor
        while heap:
            f, h, t0, v, end_v, key = pop(heap)
            if best[key] != t0:
                continue
            if f < floor and not to_go:
                # keyed before the floor was last raised: it now ties with the states at the
                # floor (the same order as re-keying the whole heap at the raise)
                push(heap, (floor, h, t0, v, end_v, key))
                continue
            if self.goal_at <= f:
                # "h": no state left can arrive earlier; "to_go": this is the goal's last
                # interval (the first state popped with f >= goal_at)
                return self._done(self.goal_key, expansions)
            expansions += 1
            if expansions >= raise_at:
                # a step later than the best possible: the states on the plateau now tie with
                # those one step above it, and go by h
                raise_at += self.step
                floor = self.floor = max(floor, int(f)) + 1
            if expansions >= check_at:
                check_at += _CHECK_EVERY
                if time.monotonic() > deadline:
                    raise SearchTimeout
            if expansions > budget:
                break
            found = expand(v, t0, end_v, key, f)
            if found >= 0:
                return self._done(found, expansions)
        self.table.expanded += expansions
        return None

    def _done(self, key: int, expansions: int) -> list[int]:
        self.table.expanded += expansions
        return _unfold(self.parent, self.best, key, self.table.nv)

    def _expand(self, v: int, t0: int, end_v: int, key: int, f: float) -> int:
        """Queue the states reachable from (v, interval ending at end_v) reached at t0;
        returns the goal state's key when the "h" policy can end at once, else -1."""
        busy, parked_from, nbr, h, cap, best, parent, heap, guard, pending = self.lists
        goal, mode, wt, nv, push, departure = self.tail
        floor = self.floor
        lim = end_v + 1  # the latest arrival at a neighbour
        top_v = lim if end_v < cap else cap  # ... that can still meet the bound
        t1 = t0 + 1  # the earliest arrival at a neighbour
        reach = cap - t1  # the longest trip left from a neighbour that meets the bound
        for w in nbr[v]:
            hw = h[w]
            if hw < 0 or hw > reach:  # no trip left from w that meets the bound
                continue
            bw, pw, ta = busy[w], parked_from[w], t1  # ta: the earliest arrival at w
            k, nb = bisect.bisect_left(bw, ta), len(bw)
            top = pw - 1 if pw <= top_v else top_v  # the latest arrival (before w's parker)
            while ta <= top:
                if k < nb and bw[k] == ta:  # w taken at ta: try its next gap
                    ta += 1
                    k += 1
                    continue
                end_w = bw[k] - 1 if k < nb else INF
                if end_w >= pw and pw < INF:
                    end_w = pw - 1
                nkey = k * nv + w
                old = best.get(nkey, INF)
                if old > ta:
                    tt = guard + 1 if guard and ta <= guard and w in pending else ta
                    last = end_w if end_w < lim else lim
                    taken = tt == ta and k > 0 and bw[k - 1] == ta - 1  # w taken just before
                    if taken or tt == lim:  # someone may be in the way at an interval's end
                        found = departure(v, w, tt, taken, end_v, last)
                    else:
                        found = tt if tt <= last else -1
                    if 0 <= found < old:
                        fw = found + hw if found + hw > floor else floor
                        if fw <= cap:
                            best[nkey] = found
                            parent[nkey] = key
                            if w == goal and end_w >= INF and found < self.goal_at:
                                self.goal_at, self.goal_key = found, nkey
                                if found <= f and mode != _TO_GO:  # "to_go" ends at its pop
                                    return nkey
                            if not mode:  # _EXACT
                                push(heap, (fw, hw, found, w, end_w, nkey))
                            elif mode == 1:  # _WEIGHTED
                                kw = found + wt * hw
                                push(heap, (kw if kw > floor else floor, hw, found, w, end_w, nkey))
                            else:  # _TO_GO
                                rem = fw - found
                                push(heap, (found + wt * rem, rem, found, w, end_w, nkey))
                if end_w >= INF:
                    break
                ta = end_w + 1
        return -1

    def _departure(self, v: int, w: int, tt: int, busy_before: bool, end_v: int, last: int) -> int:
        """The earliest arrival at w from `tt` to `last` whose move v -> w keeps the rule with
        the robot leaving w (when `busy_before`: one is there a step before) and the robot
        entering v as the agent leaves it (at the end of v's interval); -1 when none."""
        i, nv, follow, paths, occ_get, key, direction = self.rules
        kw = key[w]
        d_move = direction[kw - key[v]]  # the agent's move v -> w
        while tt <= last:
            d = tt - 1
            if busy_before:
                busy_before = False
                j = occ_get(d * nv + w)
                if j is not None and j != i:
                    pj = paths[j]
                    nj = pj[tt] if tt < len(pj) else pj[-1]
                    if not follow[direction[key[nj] - kw]][d_move]:  # j leaves w as it enters
                        tt += 1
                        continue
            if d == end_v:
                f = occ_get(tt * nv + v)
                if f is not None and f != i:
                    pf = paths[f]
                    nf = pf[d] if d < len(pf) else pf[-1]
                    if not follow[d_move][direction[key[v] - key[nf]]]:  # f enters v behind
                        tt += 1
                        continue
            return tt
        return -1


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
