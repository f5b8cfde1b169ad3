"""One pass of prioritized planning: the robots in a given order, each planned by SIPP around
the robots before it (robomove.mapf.sipp, robomove.mapf.reservations).

A robot that finds no path may repair (`_repair`): it takes back the plans of a few robots in
its way, is planned first, and they are planned again after it. A pass may end before its
last robot (`AttemptRules`): once one robot in twenty has failed (`stop_early`); once `early`
robots have failed while fewer than three quarters were planned (later robots find the space
more crowded, so failures that early foretell many more); or once its pace says it cannot
finish by the deadline (`pace`: the mean time per robot so far, times the robots still to plan,
checked from a fifth of the robots on, every twentieth; later robots cost more than earlier
ones, so the projection errs on the side of going on); or once it has expanded more search
states than `effort` (a count, so the same on every machine). The robots not planned when a
pass ends early count as failed.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from robomove.mapf.graph import GridGraph, IntArray
from robomove.mapf.reservations import ReservationTable
from robomove.mapf.sipp import SearchTimeout, SippLimits, SippPolicy, SippQuery, sipp

# the starts of robots not planned yet are closed to the others for this many steps
GUARD = 4
# a robot that fails takes back the plans of at most this many robots in its way, once
REPAIR = 4
# ... and may do so this many times (a displaced robot that cannot replan at once waits its turn
# again at the back of the order)
REPAIR_TRIES = 2
# an attempt of a caller with a fallback ends after this many early failures (see the module
# docstring); the attempts in the default order after the shortest-first ones after one fewer
EARLY = 3
# the clock of the attempts' pace (a module attribute so that tests can drive it)
_clock = time.monotonic


class Problem:
    """An instance as the attempts read it: graph, starts, goals, distance tables, priorities,
    and the most states one robot's search may expand (a robot walled in by the paths before
    it would otherwise explore the whole space-time volume)."""

    def __init__(
        self,
        graph: GridGraph,
        starts: IntArray,
        goals: IntArray,
        dist: npt.NDArray[np.int32],
        priorities: Sequence[int] | None = None,
        budget: int | None = None,
    ) -> None:
        self.graph = graph
        self.starts = starts
        self.goals = goals
        self.dist = dist
        self.priorities = priorities
        self.n = len(starts)
        self.start_list: list[int] = starts.tolist()
        self.goal_list: list[int] = goals.tolist()
        self.budget = 10 * graph.num_nodes + 10000 if budget is None else budget


@dataclass(frozen=True)
class AttemptRules:
    """How one pass plans and when it gives up (see the module docstring)."""

    stop_early: bool = False  # end once one robot in twenty has failed
    repair: int = REPAIR  # a failing robot takes back at most this many plans (0: never)
    pace: bool = False  # end once the pace says the pass cannot finish by the deadline
    early: int = 0  # end at this many failures before three quarters are planned (0: never)
    weight: float = 1.0  # the heuristic's weight in the robots' searches
    effort: int = 0  # end once the pass has expanded more search states than this (0: never)


class AttemptOutcome(NamedTuple):
    """A pass's paths (per agent), failed agents and the search states it expanded."""

    paths: list[list[int]]
    failed: list[int]
    expanded: int


def attempt(
    problem: Problem,
    order: list[int],
    deadline: float,
    rules: AttemptRules,
    *,
    static: set[int] | frozenset[int] = frozenset(),
    fixed: Sequence[tuple[int, list[int]]] = (),
) -> AttemptOutcome:
    """One pass in `order`; agents in `static` stand still. `fixed` (agent, path) pairs are
    reserved first, as if planned already in that order (the paths must be conflict-free
    among themselves); `order` then holds the other agents."""
    return _Pass(problem, order, deadline, rules, set(static), fixed).run()


class _Pass:
    """The state of one pass: the reservations, the queue, the failures."""

    def __init__(
        self,
        problem: Problem,
        order: list[int],
        deadline: float,
        rules: AttemptRules,
        static: set[int],
        fixed: Sequence[tuple[int, list[int]]],
    ) -> None:
        self.problem = problem
        self.deadline = deadline
        self.rules = rules
        self.static = static
        self.table = ReservationTable(problem.graph, problem.start_list, static, deadline=deadline)
        self.table.weight = rules.weight
        self.failed: list[int] = []
        self.planned: list[int] = []  # in priority order
        for j, path in fixed:
            self.table.reserve(j, path)
            self.planned.append(j)
        self.queue = deque(order)
        self.order_len = len(order)
        self.repairs: dict[int, int] = {}
        self.total = len(set(order) - static)
        self.tenth = max(1, self.total // 10)
        self.began = _clock()
        self.checked = 0  # the number of planned robots at the last check of the pace
        self.early_failed = 0

    def run(self) -> AttemptOutcome:
        queue, table = self.queue, self.table
        while queue:
            i = queue.popleft()
            if i in self.static:
                continue
            now = _clock()
            if now > self.deadline:
                raise SearchTimeout
            if self.rules.pace and self._out_of_pace(now):
                return self._ended([i, *queue])
            if self.rules.effort and table.expanded > self.rules.effort:
                return self._ended([i, *queue])
            path = plan_one(table, self.problem, i, self.deadline)
            if path is not None:
                table.reserve(i, path)
                self.planned.append(i)
                continue
            lost = self._try_repair(i)
            if lost is None:
                self.failed.append(i)
                if self.rules.stop_early and len(self.failed) >= max(1, self.order_len // 20):
                    break
                if self._early_end():
                    return self._ended(list(queue))
                continue
            # i is planned; the robots it displaced and could not replan go to the back again
            gone = set(lost)
            self.planned[:] = [j for j in self.planned if j not in gone]
            self.planned.append(i)
            queue.extend(lost)
        return self._ended([])

    def _out_of_pace(self, now: float) -> bool:
        """Whether the mean time per robot so far, times the robots still to plan, overruns
        the deadline (looked at from a fifth of the robots on, every twentieth)."""
        planned = len(self.planned)
        if planned < max(2 * self.tenth, self.checked + self.tenth // 2 + 1):
            return False
        self.checked = planned
        return now + (now - self.began) / planned * (self.total - planned) > self.deadline

    def _early_end(self) -> bool:
        if not self.rules.early or 4 * len(self.planned) >= 3 * self.total:
            return False
        self.early_failed += 1
        return self.early_failed >= self.rules.early

    def _try_repair(self, i: int) -> list[int] | None:
        if not self.rules.repair or self.repairs.get(i, 0) >= REPAIR_TRIES:
            return None
        self.repairs[i] = self.repairs.get(i, 0) + 1
        return _repair(self.table, self.problem, i, self.planned, self.deadline, self.rules.repair)

    def _ended(self, unplanned: list[int]) -> AttemptOutcome:
        """The outcome, the robots in `unplanned` (but the static ones) counted as failed."""
        paths = [self.table.paths[k] for k in range(self.problem.n)]
        failed = self.failed + [j for j in unplanned if j not in self.static]
        return AttemptOutcome(paths, failed, self.table.expanded)


def plan_one(
    table: ReservationTable, problem: Problem, i: int, deadline: float
) -> list[int] | None:
    """Agent i's path around the reservations (first with the start guard, then without)."""
    start, goal = problem.start_list[i], problem.goal_list[i]
    query = SippQuery(i, start, goal, problem.dist[i].tolist())
    limits = SippLimits(deadline, problem.budget)
    table.pending.discard(start)
    path = sipp(table, query, SippPolicy(weight=table.weight, guard=GUARD), limits)
    if path is None and GUARD:
        path = sipp(table, query, SippPolicy(weight=table.weight), limits)
    return path


def _repair(
    table: ReservationTable,
    problem: Problem,
    i: int,
    planned: list[int],
    deadline: float,
    limit: int,
) -> list[int] | None:
    """Agent i found no path: take back the plans of the robots most likely in its way (those
    parked on its shortest path, or soon passing its start), plan i first, then them again.

    Returns the robots that could not be replanned (i is planned), or None when i still has no
    path (then everything is as before). Each pair of robots is still checked by the one planned
    later, so the plan stays valid.
    """
    blockers = _blockers(table, problem, i, planned)[:limit]
    if not blockers:
        return None
    order = [j for j in planned if j in set(blockers)]
    old = {j: table.unreserve(j) for j in order}
    path = plan_one(table, problem, i, deadline)
    if path is None:
        for j in order:
            table.reserve(j, old[j])
            table.pending.discard(problem.start_list[j])
        return None
    table.reserve(i, path)
    lost: list[int] = []
    for j in order:
        pj = plan_one(table, problem, j, deadline)
        if pj is None:
            lost.append(j)
        else:
            table.reserve(j, pj)
    return lost


def _blockers(table: ReservationTable, problem: Problem, i: int, planned: list[int]) -> list[int]:
    """The robots parked on i's shortest path (the latest planned first), then those that
    pass i's start within the guard's steps."""
    start = problem.start_list[i]
    h = problem.dist[i].tolist()
    on_path = {start}
    v = start
    while h[v] > 0:
        v = next(w for w in table.nbr[v] if h[w] == h[v] - 1)
        on_path.add(v)
    g_list = problem.goal_list
    blockers = [j for j in reversed(planned) if g_list[j] in on_path]
    nv = table.nv
    for t in range(1, GUARD + 2):
        j = table.occ.get(t * nv + start, i)
        if j != i and j not in blockers:
            blockers.append(j)
    return blockers
