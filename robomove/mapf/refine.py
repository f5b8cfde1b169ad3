"""Refinement of a valid plan by large neighbourhood search (MAPF-LNS).

Follows Li et al., "Anytime Multi-Agent Path Finding via Large Neighborhood Search" (IJCAI
2021): repeatedly choose a *neighbourhood* of a few agents, take back their paths, replan them
one by one (the least delayed first in a crowd, else in a random order: `_Lns.least_first`)
by safe interval path planning (robomove.mapf.sipp) around everyone else, and keep the new
paths when the neighbourhood's sum of costs did not get worse (else restore the old ones).
Every accepted step keeps the plan valid under the conflict rule (robomove.mapf.conflict), so
the plan can be handed out at any time.

Tightening (robomove.mapf.tighten, before the search, again and again during it, and once at
its end) moves every robot as early as the plan's orders allow; the LNS replans a few robots
at a time with everyone else's timing fixed, while a tightening moves everyone at once. The
interval between tightenings is counted in effort; it doubles when the last one bought less
per unit of work than the search did meanwhile and halves when it bought more.

Neighbourhoods (the paper's section 4.2, simplified):

- *agent-based*: the agent with the largest delay (cost minus its shortest-path distance) that
  is not taboo (chosen in one of the latest `taboo_size` agent-based turns), plus the agents
  in its way: first those that pass its goal after it could
  first be there or park on its shortest path (they force it to finish late), then those on
  that path around the time it would pass; grown from those agents' paths when too few;
- *goal-based*: the agent held longest at its goal by others (from the step it could first
  be there to one after the last visit of another; not taken before in the same situation:
  `goal_candidate`), and the agents at its goal from that step on, up to the size drawn;
  replanned with that agent first, searched exactly (weight 1), so that it parks as early as
  it can and the others are routed round its goal. Not drawn while the crowd order is used
  (`least_first`) or nobody is left to take (`_Lns.heuristic_weights`): its stock is spent
  early, later only new situations are taken. On the 300-robot warehouse floor these are the
  cheapest gains of the first iterations (docs/benchmarks.md);
- *intersection-based*: a random node of degree three or more and the agents that pass through
  the nodes around it (breadth-first), so that robots crossing at one junction are replanned
  together;
- *random*: agents drawn uniformly.

Which heuristic, which neighbourhood size (2, 4 or 8 agents: larger ones rarely pay, as the
replanning of many agents one by one mostly fails) and which search weight are tried
is adapted by what has worked (adaptive LNS, the paper's section 4.3): each choice has a weight,
is drawn in proportion to it, and its weight moves towards the gain per unit of effort it just
bought. Effort is counted, not timed, so that a seed gives the same plan whatever the load of
the machine: the states the single-agent searches expanded plus the path steps taken back and
put in, plus a constant per iteration and per heuristic list made.

The single-agent search runs under SIPP's refinement policy: states whose earliest final
arrival exceeds what the neighbourhood can afford are dropped (`bound`: a neighbourhood that
cannot win is given up at once), and the search is weighted (``ties="to_go"``, f = t + w *
time to go, ties by least time to go, no patience): with the exact heuristic, plain A* expands
the whole plateau of equally good states each time a crowd delays the agent. Its expansions
are capped by an adaptive budget (`_Lns.search_budget`) and counted into the effort. When a
replanned agent's old path still fits around the new paths of the agents replanned before it
(`_fits`), the search's bound is that path's cost and the old path is its fallback: the
iteration goes on instead of failing, and the search ends sooner; when that cost is the
agent's floor (no path can be cheaper) the old path is kept without a search.

The semantics of the replanning are those of prioritized planning: agents outside the
neighbourhood keep their paths and park at their goals forever once they arrive; a replanned
agent may only finish at its goal once nobody passes there any more. Costs are final-arrival
steps (robomove.mapf.lacam.sum_of_costs), so the sum of costs of the returned plan is never
larger than that of the input.

Stopping rule (`refine_plan`): at the deadline, at the lower bound (no plan can be cheaper), once
the effort counted so far reaches `RefineOptions.max_effort` (looked at before each iteration,
so the last one may overrun it), after `RefineOptions.max_iterations`, or when the search has
stalled: the last W iterations lowered the sum of costs by less than
`RefineOptions.min_gain` times it, where W = `stall_window(n)` = 4 n for n agents, at least 50
(or `RefineOptions.stall_iterations`). Four iterations per agent give every delayed agent a few
turns of the agent-based neighbourhoods before the rule judges. A stall with the least delayed
first (a plan above `_NEAR` times the lower bound) is followed by one more window in a random
order before the search stops. Only the deadline reads the clock (the search's, and whether a
tightening round still fits before it), so for a given seed the plan is the same on any
machine unless the deadline cuts the run short.
"""

from __future__ import annotations

import bisect
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from robomove.mapf.conflict import fast_plan_violations, follow_table
from robomove.mapf.distances import DistanceTimeout, distance_table
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray, arrivals
from robomove.mapf.reservations import INF, ReservationTable
from robomove.mapf.sipp import SearchTimeout, SippLimits, SippPolicy, SippQuery, sipp
from robomove.mapf.tighten import retime, tighten, unloop

__all__ = [
    "RefineResult",
    "RefineStats",
    "StopReason",
    "refine_plan",
    "retime",
    "stall_window",
    "taboo_size",
    "tighten",
    "unloop",
]

StopReason = Literal[
    "deadline", "lower_bound", "stalled", "iterations", "effort", "no_agents", "interrupted"
]

HEURISTICS: tuple[str, ...] = ("agent", "goal", "intersection", "random")
# the neighbourhood sizes (16 and 32 took two thirds of the search on the 300-robot warehouse
# floor for a fifth of its gain: docs/planners.md)
SIZES: tuple[int, ...] = (2, 4, 8)
# how fast the adaptive weights follow the latest gains (the paper's reaction factor)
_REACTION = 0.1
# no weight falls below this fraction of the largest in its group
_FLOOR = 0.1
# a search may expand this many times the 90th percentile of recent successful ones, at least
_BUDGET_FACTOR = 3
_MIN_BUDGET = 500
# the effort (in expansion equivalents) of an iteration besides its searches and path steps
_ITERATION_EFFORT = 20
# the stall window: this many iterations per agent, never fewer than _MIN_STALL
_STALL_PER_AGENT = 4
_MIN_STALL = 50
# making an agent's heuristic list counts as one expansion per this many nodes
_H_EFFORT = 256
# the heuristic tables of this many agents are kept as Python lists
_H_CACHE = 64
# the search tightens the plan again (see `tighten`) after this much effort per step of the
# sum of costs
_RETIME_EVERY = 2
# the first tightening stops once a round gains less than this fraction of the sum of costs
_TIGHT_GAIN = 0.002
# a neighbourhood is replanned least delayed agent first while the plan costs more than this
# many times the lower bound, in a random order below (see `_Lns.least_first`)
_NEAR = 1.5
# the agent-based heuristic passes over the agents it chose in its latest `taboo_size` turns:
# one in this many of the agents, at least `_MIN_TABOO`. On the 300-robot warehouse floor a
# third of the gain of 12 s comes from its 10 most delayed robots and four fifths from its 30
# most delayed: a short taboo brings the search back to them (a taboo of every delayed robot
# visits each once before any again)
_TABOO_SHARE = 12
_MIN_TABOO = 4


@dataclass
class RefineStats:
    """What a refinement did. `history` holds (seconds since the start, sum of costs) at the
    start and after every improvement; `weights` the final adaptive weights by name; `effort`
    the work counted for the adaptive rewards."""

    initial_soc: int
    final_soc: int
    lower_bound: int
    iterations: int = 0
    improved: int = 0  # iterations that lowered the sum of costs
    failed: int = 0  # iterations in which some agent found no path (old paths restored)
    seconds: float = 0.0
    setup_seconds: float = 0.0
    stop_reason: StopReason = "deadline"
    history: list[tuple[float, int]] = field(default_factory=list)
    weights: dict[str, float] = field(default_factory=dict)
    effort: int = 0  # expansions plus path steps (the measure of the adaptive rewards)
    retime_gain: int = 0  # what `tighten` took off the sum of costs, in all
    retimes: int = 0  # the times `tighten` lowered the sum of costs (each is in `history`)

    @property
    def iterations_per_second(self) -> float:
        search = self.seconds - self.setup_seconds
        return self.iterations / search if search > 0 else 0.0


def _arrivals(paths: IntArray, goals: IntArray) -> list[int]:
    """Per agent, the step of its final arrival at its goal (robomove.mapf.graph.arrivals)."""
    return arrivals(paths, goals).tolist()  # type: ignore[no-any-return]


@dataclass
class RefineResult:
    """The refined plan (T+1, n) node ids, last row the goals, and how it was found."""

    paths: IntArray
    stats: RefineStats


def _fits(table: ReservationTable, i: int, path: list[int]) -> bool:
    """Whether agent i's `path` (ending at its goal for good) breaks none of the conflict rules
    against the paths reserved in `table` (i's own taken back): no shared node, no node of an
    agent parked there, no move the rule forbids with an agent leaving the node entered or
    entering the node left, nobody at its goal afterwards."""
    nv = table.nv
    occ = table.occ.get
    parked = table.parked_from
    paths = table.paths
    right_angle_follow = table.right_angle_follow
    follow = follow_table(right_angle_follow=right_angle_follow)
    direction = table.move_direction
    for t in range(1, len(path)):
        u, v = path[t - 1], path[t]
        j = occ(t * nv + v)
        if (j is not None and j != i) or parked[v] <= t:
            return False
        if u == v:
            continue
        j = occ((t - 1) * nv + v)
        if j is not None and j != i:  # j leaves v as i enters it
            pj = paths[j]
            x = pj[t] if t < len(pj) else pj[-1]
            if x == v:
                # j is not replanned yet (its reservation is its start): under the standard
                # rules only its own search, later, can judge the pair; not straight on
                if not right_angle_follow:
                    return False
            elif not follow[direction(v, x)][direction(u, v)]:
                return False
        j = occ(t * nv + u)
        if j is not None and j != i:  # j enters u as i leaves it
            pj = paths[j]
            y = pj[t - 1] if t - 1 < len(pj) else pj[-1]
            if not follow[direction(u, v)][direction(y, u)]:
                return False
    goal, arrival = path[-1], len(path) - 1
    times = table.busy[goal]
    return not (times and times[-1] > arrival and occ(times[-1] * nv + goal, i) != i)


@dataclass(frozen=True)
class RefineOptions:
    """When the refinement stops and how it searches; the defaults are the planners'."""

    stall_iterations: int | None = None  # the stall window (None: `stall_window`'s rule)
    min_gain: float = 0.001  # a window that gains less than this fraction is a stall (0: off)
    max_iterations: int | None = None  # stop after this many iterations (None: no limit)
    max_effort: int | None = None  # stop once the counted effort reaches this (None: no limit)
    search_weights: tuple[float, ...] = (1.2, 1.5, 2.0)  # the SIPP weights adapted among
    sizes: tuple[int, ...] = SIZES  # the neighbourhood sizes adapted among
    expansions: int = 5000  # the most states one single-agent search may expand
    check: bool = True  # verify the input and the result (fast_plan_violations)
    retiming: bool = True  # tighten before the search, during it and at its end


class _Lns:
    """The state of one refinement: the reservation world, costs, adaptive weights."""

    def __init__(
        self,
        graph: GridGraph,
        paths: IntArray,
        goals: IntArray,
        dist: npt.NDArray[np.int32],
        rng: np.random.Generator,
        options: RefineOptions,
        *,
        deadline: float | None = None,
    ) -> None:
        """`paths` the plan to start from; `options` give the search's expansion cap and
        weights; GraphTimeout once `deadline` passed while the reservation table is set up."""
        self.graph = graph
        self.rng = rng
        self.n = paths.shape[1]
        self.dist = dist
        budget = self.budget = options.expansions
        self.search_weights = options.search_weights
        # expansions of the latest successful searches: a search that has gone on several
        # times longer than most successful ones is given up (failures run to the budget)
        self.tally: list[int] = []
        self.recent: deque[int] = deque(maxlen=256)
        # the work done so far, in state expansions plus path steps taken back and put in:
        # the deterministic measure of effort by which choices are rewarded
        self.effort = [0]
        self.cap = budget
        self.starts: list[int] = paths[0].tolist()
        self.goals: list[int] = goals.tolist()
        self.goal_arr = goals
        self.world = ReservationTable(graph, self.starts, set(), deadline=deadline)
        self.cost: list[int] = []
        self.soc = 0
        self.load(paths)
        self.lb: list[int] = dist[np.arange(self.n), paths[0]].tolist()
        self.nbr = self.world.nbr
        degree = (graph.neighbors >= 0).sum(axis=1)
        junctions = np.nonzero(degree >= 3)[0]
        self.junctions: list[int] = (
            junctions if len(junctions) else np.arange(graph.num_nodes)
        ).tolist()
        self.h_cache: dict[int, list[int]] = {}
        # the agents chosen by the latest agent-based neighbourhoods, kept from the next ones
        self.taboo: set[int] = set()
        self.taboo_order: deque[int] = deque(maxlen=taboo_size(self.n))
        # per agent, its cost and the steps it was held at its goal when the goal-based
        # neighbourhood last took it: it is taken again only once either has changed
        self.goal_tried: dict[int, tuple[int, int]] = {}
        # the latest `goal_candidate` of `heuristic_weights`, for the neighbourhood drawn next
        self.goal_next = -1
        self.h_weights = [1.0] * len(HEURISTICS)
        self.sizes = options.sizes
        self.s_weights = [1.0] * len(self.sizes)
        self.w_weights = [1.0] * len(self.search_weights)
        self.lb_sum = int(sum(self.lb))
        # set when the search stalled with the least delayed first: a random order from then
        self.random_phase = False

    def load(self, paths: IntArray) -> None:
        """Make `paths` (a valid plan from the same starts to the goals) the current plan: the
        reservations are rebuilt in bulk, as `_World.reserve` would have made them agent by
        agent (the same occupancy, sorted busy times and parking), costs and sum of costs."""
        world = self.world
        nv = world.nv
        arrive = _arrivals(paths, self.goal_arr)
        steps = len(paths)
        held = np.arange(steps)[:, None] <= np.asarray(arrive)[None, :]
        t_idx, a_idx = np.nonzero(held)
        nodes = paths[t_idx, a_idx]
        world.occ = dict(zip((t_idx * nv + nodes).tolist(), a_idx.tolist(), strict=True))
        by_node = np.lexsort((t_idx, nodes))
        times = t_idx[by_node].tolist()
        cuts = np.searchsorted(nodes[by_node], np.arange(nv + 1)).tolist()
        world.busy = [times[cuts[v] : cuts[v + 1]] for v in range(nv)]
        cols = paths.T.tolist()
        world.paths = {i: cols[i][: arrive[i] + 1] for i in range(self.n)}
        world.parked_from = [INF] * nv
        for i, g in enumerate(self.goals):
            world.parked_from[g] = arrive[i]
        world.pending = set()
        self.cost = arrive
        self.soc = sum(arrive)

    # -- neighbourhoods ------------------------------------------------------------------

    def heuristic(self, i: int) -> list[int]:
        """Agent i's distances to its goal as a list (cached for the most recent agents)."""
        h = self.h_cache.get(i)
        if h is None:
            if len(self.h_cache) >= _H_CACHE:
                self.h_cache.pop(next(iter(self.h_cache)))
            h = self.dist[i].tolist()
            self.h_cache[i] = h
            self.effort[0] += len(h) // _H_EFFORT
        return h

    def blockers(self, a: int, out: set[int], size: int) -> None:
        """Add to `out` (up to `size` agents) the agents in a's way, the worst first: those
        that pass a's goal after a could first reach it or park on a's shortest path (they force
        a to arrive late), then those at a node of that path from the step a could reach it
        until that step plus a's delay."""
        world = self.world
        h = self.heuristic(a)
        nv = world.nv
        occ = world.occ
        busy = world.busy
        parked_from = world.parked_from
        slack = self.cost[a] - self.lb[a] + 1
        v = self.starts[a]
        t = 0
        hard: list[int] = []
        soft: list[int] = []
        while True:
            times = busy[v]
            lo = bisect.bisect_left(times, t)
            at_goal = h[v] == 0
            for tt in times[lo:]:
                if tt > t + slack and not at_goal:
                    break
                j = occ.get(tt * nv + v, a)
                if j != a:
                    (hard if at_goal else soft).append(j)
            if parked_from[v] < INF:
                j = occ.get(parked_from[v] * nv + v, a)
                if j != a:
                    hard.append(j)
            if at_goal:
                break
            nxt = [w for w in self.nbr[v] if h[w] == h[v] - 1]
            v = nxt[int(self.rng.integers(len(nxt)))] if len(nxt) > 1 else nxt[0]
            t += 1
        for group in (hard, soft):
            uniq = [j for j in dict.fromkeys(group) if j not in out]
            room = size - len(out)
            if room <= 0:
                return
            if len(uniq) > room:
                pick = self.rng.choice(len(uniq), room, replace=False).tolist()
                uniq = [uniq[k] for k in pick]
            out.update(uniq)

    def _make_taboo(self, agent: int) -> None:
        """Make `agent` taboo, freeing the one made taboo longest ago when there are
        `taboo_size` already (an agent taboo already keeps its place)."""
        if agent in self.taboo:
            return
        if len(self.taboo_order) == self.taboo_order.maxlen:
            self.taboo.discard(self.taboo_order[0])
        self.taboo_order.append(agent)
        self.taboo.add(agent)

    def agent_based(self, size: int) -> list[int]:
        """The most delayed agent not taboo (not among the latest `taboo_size` chosen here; the
        most delayed of all when every delayed one is) and the agents in its way (see
        blockers)."""
        delays = [c - b for c, b in zip(self.cost, self.lb, strict=True)]
        best, best_delay = -1, 0
        for i, d in enumerate(delays):
            if d > best_delay and i not in self.taboo:
                best, best_delay = i, d
        if best < 0:
            for i, d in enumerate(delays):
                if d > best_delay:
                    best, best_delay = i, d
        if best < 0:
            return self.random_agents(size)
        self._make_taboo(best)
        out = {best}
        self.blockers(best, out, size)
        tries = 0
        while len(out) < size and tries < size:
            tries += 1
            seeds = list(out)
            self.blockers(seeds[int(self.rng.integers(len(seeds)))], out, size)
        return list(out)

    def held_at_goal(self, a: int) -> int:
        """The steps agent a waits for its goal: from its distance (its earliest possible
        arrival) to one after the last step another agent is at its goal, at most its delay
        (0 when nobody else is there after a could first arrive)."""
        world = self.world
        goal, nv, occ = self.goals[a], world.nv, world.occ
        times = world.busy[goal]
        k = len(times) - 1
        while k >= 0 and occ.get(times[k] * nv + goal) == a:
            k -= 1
        if k < 0:
            return 0
        return max(0, min(times[k] + 1, self.cost[a]) - self.lb[a])

    def goal_candidate(self) -> int:
        """The agent held longest at its goal (`held_at_goal` > 0) that the goal-based
        neighbourhood has not taken in its present situation (its cost and the steps it is
        held, see `goal_tried`); -1 when there is none."""
        best, best_held = -1, 0
        cost, lb, tried = self.cost, self.lb, self.goal_tried
        for a in range(self.n):
            if cost[a] - lb[a] > best_held:
                held = self.held_at_goal(a)
                if held > best_held and tried.get(a) != (cost[a], held):
                    best, best_held = a, held
        return best

    def goal_based(self, size: int) -> list[int]:
        """`goal_candidate` first, then the agents at its goal from the step it could first
        arrive, in the order of their visits, up to `size` agents (the agent-based
        neighbourhood when there is no candidate). Replanned with that agent first, the others
        must keep off its goal once it parks there."""
        best = self.goal_next if self.goal_next >= 0 else self.goal_candidate()
        self.goal_next = -1
        if best < 0:
            return self.agent_based(size)
        self.goal_tried[best] = (self.cost[best], self.held_at_goal(best))
        world = self.world
        goal, nv, start = self.goals[best], world.nv, self.lb[best]
        out: dict[int, None] = {best: None}
        if size <= 1:
            return list(out)
        for t in world.busy[goal]:
            j = world.occ.get(t * nv + goal)
            if t >= start and j is not None and j not in out:
                out[j] = None
                if len(out) >= size:
                    break
        return list(out)

    def intersection_based(self, size: int) -> list[int]:
        """Agents through the nodes around a random junction, nearest nodes first."""
        world = self.world
        nv = world.nv
        occ = world.occ
        start = self.junctions[int(self.rng.integers(len(self.junctions)))]
        seen = {start}
        frontier = [start]
        out: dict[int, None] = {}
        while frontier and len(out) < size:
            nxt: list[int] = []
            for v in frontier:
                times = world.busy[v]
                if times:
                    order = self.rng.permutation(len(times)).tolist()
                    for k in order:
                        j = occ.get(times[k] * nv + v)
                        if j is not None:
                            out[j] = None
                            if len(out) >= size:
                                break
                if len(out) >= size:
                    break
                for w in self.nbr[v]:
                    if w not in seen:
                        seen.add(w)
                        nxt.append(w)
            frontier = nxt
        return list(out)

    def neighbourhood(self, name: str, size: int) -> list[int]:
        """The agents of a neighbourhood of heuristic `name` (see the module docstring)."""
        if name == "agent":
            return self.agent_based(size)
        if name == "goal":
            return self.goal_based(size)
        if name == "intersection":
            return self.intersection_based(size)
        return self.random_agents(size)

    def random_agents(self, size: int) -> list[int]:
        """Agents drawn uniformly, half of them (when there are) among the delayed ones."""
        size = min(size, self.n)
        delayed = [i for i in range(self.n) if self.cost[i] > self.lb[i]]
        out: set[int] = set()
        if delayed:
            k = min(len(delayed), (size + 1) // 2)
            out.update(self.rng.choice(delayed, k, replace=False).tolist())
        while len(out) < size:
            out.add(int(self.rng.integers(self.n)))
        return list(out)

    # -- one iteration -------------------------------------------------------------------

    def replan(
        self, agents: list[int], deadline: float, weight: float, *, lead: bool = False
    ) -> int | None:
        """Replan `agents` in the order of `least_first` (with `lead`, ``agents[0]`` before
        them all); keep the new paths when their sum of costs is no larger. Returns the gain
        (>= 0), or None when some agent found no path or the partial sum exceeded the old one
        (the old paths are back)."""
        world = self.world
        old = {i: world.unreserve(i) for i in agents}
        old_sum = sum(self.cost[i] for i in agents)
        # taking back, restoring or reserving paths and choosing the neighbourhood walk them:
        # their steps count as effort besides the expansions of the searches
        self.effort[0] += _ITERATION_EFFORT + sum(len(p) for p in old.values())
        # in a crowd the least delayed first (ties in a random order): they mostly find their
        # old way again, and the delayed ones then search around them; near the lower bound a
        # random order (see `least_first`)
        rest = agents[1:] if lead else agents
        order = [rest[k] for k in self.rng.permutation(len(rest)).tolist()]
        if self.least_first():
            order.sort(key=lambda a: self.cost[a] - self.lb[a])
        if lead:
            order.insert(0, agents[0])
        # each agent's earliest final arrival: its distance, and the step after the last
        # visit of its goal by an agent outside the neighbourhood (more reservations can only
        # make it later); when these already add up to more than before, give up at once
        floor = {i: max(self.lb[i], world.goal_floor(i, self.goals[i])) for i in agents}
        done: list[int] = []
        new_sum: int | None = None
        try:
            if sum(floor.values()) <= old_sum:
                new_sum = self._replan_in_order(
                    order, old, floor, old_sum, done, deadline, weight, lead=lead
                )
        finally:
            if new_sum is None:  # also on SearchTimeout: the old paths are back before it goes on
                for i in done:
                    world.unreserve(i)
                for i in agents:
                    world.reserve(i, old[i])
        if new_sum is None:
            return None
        for i in agents:
            self.cost[i] = len(world.paths[i]) - 1
        gain = old_sum - new_sum
        self.soc -= gain
        return gain

    def _replan_in_order(
        self,
        order: list[int],
        old: dict[int, list[int]],
        floor: dict[int, int],
        old_sum: int,
        done: list[int],
        deadline: float,
        weight: float,
        *,
        lead: bool,
    ) -> int | None:
        """Plan the agents of `order` one by one, each within what the neighbourhood can still
        afford (the old sum less the new paths so far and the floors of those to come); the new
        sum of costs, or None when an agent found no path (`done` lists those reserved). The
        searches use `weight`; with `lead` the first of `order` is searched exactly."""
        world = self.world
        rest_lb = sum(floor.values())
        new_sum = 0
        policy = SippPolicy(ties="to_go", weight=weight)
        exact = SippPolicy(ties="to_go", weight=1.0)
        for i in order:
            rest_lb -= floor[i]
            bound = old_sum - new_sum - rest_lb
            # the old path, when it still fits around the new ones and the bound: the search
            # need not do worse (a tighter bound) and falls back on it
            keep = len(old[i]) - 1 <= bound and _fits(world, i, old[i])
            if keep:
                bound = len(old[i]) - 1
                if bound <= floor[i]:  # no path can beat it: no search
                    world.reserve(i, old[i])
                    done.append(i)
                    new_sum += len(old[i]) - 1
                    continue
            query = SippQuery(i, self.starts[i], self.goals[i], self.heuristic(i))
            limits = SippLimits(deadline, self.search_budget(), bound)
            before = world.expanded
            path = sipp(world, query, exact if lead and i == order[0] else policy, limits)
            self.effort[0] += world.expanded - before
            if path is not None:
                self.tally.append(world.expanded - before)
            elif keep:
                path = old[i]
            else:
                return None
            world.reserve(i, path)
            done.append(i)
            new_sum += len(path) - 1
        return new_sum

    def least_first(self) -> bool:
        """Whether a neighbourhood is replanned least delayed agent first (else in a random
        order, the paper's): while the plan costs more than `_NEAR` times the lower bound and
        the search has not stalled in that order. In a crowd the least delayed mostly find
        their old way again and the delayed ones then search around them; near the optimum
        that order gets stuck."""
        return not self.random_phase and self.soc > _NEAR * self.lb_sum

    def search_budget(self) -> int:
        """The expansions a search may take: `_BUDGET_FACTOR` times the 90th percentile of
        the latest successful searches (between `_MIN_BUDGET` and the caller's cap), renewed
        every 64 successes."""
        if len(self.tally) >= 64:
            self.recent.extend(self.tally)
            self.tally.clear()
            ranked = sorted(self.recent)
            p90 = ranked[(9 * len(ranked)) // 10]
            self.cap = min(self.budget, max(_MIN_BUDGET, _BUDGET_FACTOR * p90))
        return self.cap

    def heuristic_weights(self) -> list[float]:
        """The weights the heuristic is drawn by: the adaptive ones, the goal-based one left out
        while the neighbourhoods are replanned least delayed first (`least_first`: in a crowd
        far above the lower bound, where the held agent first does not pay) and while it has
        no candidate (`goal_candidate`: every held agent was taken in its present situation)."""
        self.goal_next = -1 if self.least_first() else self.goal_candidate()
        if self.goal_next >= 0:
            return self.h_weights
        return [0.0 if h == "goal" else w for h, w in zip(HEURISTICS, self.h_weights, strict=True)]

    def choose(self, weights: list[float]) -> int:
        total = sum(weights)
        x = float(self.rng.random()) * total
        for k, w in enumerate(weights):
            x -= w
            if x < 0:
                return k
        return len(weights) - 1

    def plan(self) -> IntArray:
        paths = [self.world.paths[i] for i in range(self.n)]
        horizon = max(len(p) for p in paths)
        arr = np.empty((horizon, self.n), dtype=np.int64)
        for k, p in enumerate(paths):
            arr[: len(p), k] = p
            arr[len(p) :, k] = p[-1]
        return arr


def taboo_size(agents: int) -> int:
    """How many of the latest agents chosen by the agent-based heuristic it passes over:
    one in `_TABOO_SHARE` of the agents, at least `_MIN_TABOO` (never all of them).

    >>> taboo_size(300), taboo_size(30), taboo_size(3)
    (25, 4, 2)
    """
    return max(1, min(agents - 1, max(_MIN_TABOO, agents // _TABOO_SHARE)))


def stall_window(agents: int, stall_iterations: int | None = None) -> int:
    """The number of iterations over which `refine_plan` judges a stall: `stall_iterations`
    when given, else `_STALL_PER_AGENT` per agent and at least `_MIN_STALL` (see the module
    docstring)."""
    if stall_iterations is not None:
        return max(stall_iterations, 1)
    return max(_STALL_PER_AGENT * agents, _MIN_STALL)


def refine_plan(
    graph: GridGraph,
    paths: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32] | None = None,
    options: RefineOptions | None = None,
    progress: Callable[[int], None] | None = None,
) -> RefineResult:
    """Lower the sum of costs of a valid plan `paths` (T+1, n; last row `goals`) until
    `deadline` (a time.monotonic() value) or the stopping rule of the module docstring.

    `progress`, when given, is called with the sum of costs of the current plan once the
    search starts and after every iteration. A KeyboardInterrupt (Ctrl-C) raised during an
    iteration, or by `progress`, ends the search with the best plan so far (stop reason
    ``interrupted``, no final tightening); a second one while the search winds up propagates.
    Its subclasses (a termination request) propagate at once.

    `distances`, if given, is ``robomove.mapf.distances.distance_table(graph, goals)``. With
    `options.check`, the input and the result are verified with
    robomove.mapf.conflict.fast_plan_violations; should the result fail, the input is returned
    instead (a safety net). Raises InvalidInstance when the input is not a valid plan of the
    graph ending at `goals`. For a given `rng` seed the result is the same on every machine as
    long as the deadline does not stop the run.
    """
    t0 = time.monotonic()
    opts = RefineOptions() if options is None else options
    paths, goals = _checked_plan(graph, paths, goals, opts.check)
    n = len(goals)
    initial = int(sum(_arrivals(paths, goals)))
    if distances is not None and distances.shape == (n, graph.num_nodes):
        dist = distances
    else:
        try:
            dist = distance_table(graph, goals, deadline=deadline)
        except DistanceTimeout:  # no time even for the tables: the plan as it came
            stats = RefineStats(initial, initial, 0, seconds=time.monotonic() - t0)
            return RefineResult(paths, stats)
    lower = int(dist[np.arange(n), paths[0]].sum()) if n else 0
    stats = RefineStats(initial, initial, lower)
    stats.history.append((0.0, initial))
    if n == 0:
        stats.stop_reason = "no_agents"
        return RefineResult(paths, stats)
    tight = paths
    if opts.retiming:
        tight = tighten(graph, paths, goals, deadline, min_gain=_TIGHT_GAIN)
    soc = int(sum(_arrivals(tight, goals)))
    if soc < initial:
        stats.history.append((time.monotonic() - t0, soc))
        stats.retime_gain = initial - soc
        stats.retimes = 1
    try:
        lns = _Lns(graph, tight, goals, dist, rng, opts, deadline=deadline)
    except GraphTimeout:  # no time to set up on a large graph: the plan as tightened
        stats.final_soc, stats.seconds = soc, time.monotonic() - t0
        return RefineResult(tight, stats)
    stats.setup_seconds = time.monotonic() - t0
    run = _Refinement(lns, paths, opts, stats, (t0, deadline))
    run.progress = progress
    return run.finish(run.search())


def _checked_plan(
    graph: GridGraph, paths: IntArray, goals: IntArray, check: bool
) -> tuple[IntArray, IntArray]:
    """`paths` and `goals` as int64 arrays; InvalidInstance when they are no complete plan
    (with `check`, also when the plan breaks the conflict rule)."""
    paths = np.asarray(paths, dtype=np.int64)
    goals = np.asarray(goals, dtype=np.int64).reshape(-1)
    if paths.ndim != 2 or paths.shape[1] != len(goals) or len(paths) == 0:
        raise InvalidInstance(
            f"a plan for {len(goals)} agents must be (T+1, {len(goals)}), got {paths.shape}"
        )
    if not np.array_equal(paths[-1], goals):
        raise InvalidInstance("the plan's last row is not the goals: not a complete plan")
    if check:
        bad = fast_plan_violations(graph, paths)
        if bad:
            raise InvalidInstance(f"the plan to refine is not valid: {bad[0]}")
    return paths, goals


class _Refinement:
    """One run of `refine_plan`: the LNS state, the stall window and the tightening rhythm."""

    def __init__(
        self,
        lns: _Lns,
        paths: IntArray,
        opts: RefineOptions,
        stats: RefineStats,
        clock: tuple[float, float],
    ) -> None:
        """`paths` the input plan (returned should the result fail its check); `clock` the
        start and the deadline of the run."""
        self.lns, self.paths, self.opts, self.stats = lns, paths, opts, stats
        self.graph, self.goals = lns.graph, lns.goal_arr
        self.t0, self.deadline = clock
        # the sum of costs before each of the latest `window` iterations, for the stall rule
        self.window = stall_window(paths.shape[1], opts.stall_iterations)
        self.marks: deque[int] = deque(maxlen=self.window)
        # tightening again: every `every` units of effort (see `_RETIME_EVERY`)
        self.every: int = _RETIME_EVERY * self.lns.soc
        self.retime_at = self.every
        self.since = (self.lns.soc, 0)  # the sum of costs and effort after the last tightening
        self.reserve = 0.0  # the seconds of the latest tightening: kept for the last one
        self.progress: Callable[[int], None] | None = None
        # the latest complete plan (its sum of costs and paths), restored after a Ctrl-C that
        # cut an iteration short
        self.best: tuple[int, dict[int, list[int]]] = (lns.soc, dict(lns.world.paths))

    def search(self) -> StopReason:
        """Iterations until the stopping rule; the reason it stopped."""
        try:
            self._tell()
            return self._loop()
        except SearchTimeout:
            return "deadline"
        except KeyboardInterrupt as exc:
            if type(exc) is not KeyboardInterrupt:  # a termination request: no grace
                raise
            self._restore_best()
            return "interrupted"

    def _loop(self) -> StopReason:
        lns, stats = self.lns, self.stats
        while True:
            if time.monotonic() >= self.deadline - self.reserve:
                return "deadline"
            if self.opts.retiming and lns.effort[0] >= self.retime_at:
                self._retighten()
                self._keep()
            reason = self._stop()
            if reason is not None:
                return reason
            self.marks.append(lns.soc)
            self._iterate()
            stats.iterations += 1
            self._keep()
            self._tell()

    def _tell(self) -> None:
        if self.progress is not None:
            self.progress(self.lns.soc)

    def _keep(self) -> None:
        """Remember the current plan as the best when it is cheaper (the paths are lists
        that the search replaces, never changes, so a copy of the mapping keeps them)."""
        if self.lns.soc < self.best[0]:
            self.best = (self.lns.soc, dict(self.lns.world.paths))

    def _restore_best(self) -> None:
        """Make the latest remembered complete plan the current one (an iteration cut short
        may have left some agents taken back)."""
        kept = self.best[1]
        n = self.lns.n
        horizon = max(len(kept[i]) for i in range(n))
        arr = np.empty((horizon, n), dtype=np.int64)
        for k in range(n):
            p = kept[k]
            arr[: len(p), k] = p
            arr[len(p) :, k] = p[-1]
        self.lns.load(arr)

    def _stop(self) -> StopReason | None:
        """The reason to stop before the next iteration, or None. A stall with the least
        delayed first is followed by one more window in a random order (the paper's), which
        keeps finding gains on near-optimal plans."""
        lns = self.lns
        if lns.soc <= self.stats.lower_bound:
            return "lower_bound"
        cap = self.opts.max_iterations
        if cap is not None and self.stats.iterations >= cap:
            return "iterations"
        work = self.opts.max_effort
        if work is not None and lns.effort[0] >= work:
            return "effort"
        marks = self.marks
        if len(marks) == self.window and marks[0] - lns.soc < self.opts.min_gain * lns.soc:
            if not lns.least_first():
                return "stalled"
            lns.random_phase = True
            marks.clear()
        return None

    def _retighten(self) -> None:
        """Tighten the current plan; the interval to the next doubles when this one bought less
        per unit of work than the search did meanwhile, and halves (to no less than twice its
        work) when it bought more."""
        lns, stats = self.lns, self.stats
        started = time.monotonic()
        plan = lns.plan()
        # its work, counted in visits (about one expansion's time each)
        cells = int(np.count_nonzero(plan[1:] != plan[:-1])) + plan.shape[1]
        searched = (self.since[0] - lns.soc, lns.effort[0] - self.since[1])
        cand = tighten(self.graph, plan, self.goals, self.deadline)
        soc = int(sum(_arrivals(cand, self.goals)))
        if soc < lns.soc:
            stats.retime_gain += lns.soc - soc
            stats.retimes += 1
            lns.load(cand)
            stats.history.append((time.monotonic() - self.t0, soc))
        if (self.since[0] - soc - searched[0]) * searched[1] < searched[0] * cells:
            self.every *= 2
        else:
            self.every = max(self.every // 2, 2 * cells)
        self.since = (lns.soc, lns.effort[0])
        self.retime_at = lns.effort[0] + self.every
        self.reserve = time.monotonic() - started

    def _iterate(self) -> None:
        """One LNS iteration: choose heuristic, size and weight by their adaptive weights,
        replan the neighbourhood, and reward the choices by the gain per unit of effort. The
        goal-based neighbourhood takes the size drawn, its held agent first and searched
        exactly (weight 1); only its heuristic's weight is rewarded."""
        lns, stats = self.lns, self.stats
        hk = lns.choose(lns.heuristic_weights())
        sk = lns.choose(lns.s_weights)
        wk = lns.choose(lns.w_weights)
        size = min(lns.sizes[sk], lns.n)
        effort0 = lns.effort[0]
        name = HEURISTICS[hk]
        agents = lns.neighbourhood(name, size)
        goal = name == "goal"
        gain = lns.replan(agents, self.deadline, lns.search_weights[wk], lead=goal)
        if gain is None:
            stats.failed += 1
            gain = 0
        elif gain > 0:
            stats.improved += 1
            stats.history.append((time.monotonic() - self.t0, lns.soc))
        # the reward is the gain per unit of effort (expansions and path steps): what a
        # budget of work buys, counted so that a seed always gives the same run
        reward = 1000.0 * gain / max(lns.effort[0] - effort0, 1)
        rewarded = [(lns.h_weights, hk)]
        if not goal:
            rewarded += [(lns.s_weights, sk), (lns.w_weights, wk)]
        for weights, k in rewarded:
            _reward(weights, k, reward)

    def finish(self, reason: StopReason) -> RefineResult:
        """The result: the plan tightened once more, checked, and the figures."""
        lns, stats, goals = self.lns, self.stats, self.goals
        out = lns.plan()
        stats.final_soc = lns.soc
        if self.opts.retiming and stats.iterations and reason != "interrupted":
            cand = tighten(self.graph, out, goals, self.deadline)
            soc = int(sum(_arrivals(cand, goals)))
            if soc < stats.final_soc:
                stats.retime_gain += stats.final_soc - soc
                stats.retimes += 1
                stats.history.append((time.monotonic() - self.t0, soc))
                out, stats.final_soc = cand, soc
        if self.opts.check and (
            fast_plan_violations(self.graph, out) or not np.array_equal(out[-1], goals)
        ):
            out = self.paths  # pragma: no cover - a safety net, see refine_plan
            stats.final_soc = stats.initial_soc
        stats.stop_reason = reason
        stats.seconds = time.monotonic() - self.t0
        stats.effort = lns.effort[0]
        stats.weights = {f"h:{h}": w for h, w in zip(HEURISTICS, lns.h_weights, strict=True)}
        stats.weights.update({f"n:{s}": w for s, w in zip(lns.sizes, lns.s_weights, strict=True)})
        stats.weights.update(
            {f"w:{s}": w for s, w in zip(lns.search_weights, lns.w_weights, strict=True)}
        )
        return RefineResult(out, stats)


def _reward(weights: list[float], k: int, reward: float) -> None:
    """Move choice k's weight towards `reward`; weights never die out: every choice keeps a
    chance to be retried."""
    weights[k] = (1 - _REACTION) * weights[k] + _REACTION * reward
    floor = _FLOOR * max(weights)
    for q in range(len(weights)):
        weights[q] = max(weights[q], floor, 1e-6)
