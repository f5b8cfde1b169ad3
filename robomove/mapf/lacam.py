"""LaCAM: complete search over joint configurations with a PIBT configuration generator.

Follows Okumura, "LaCAM: Search-Based Algorithm for Quick Multi-Agent Pathfinding" (AAAI 2023)
and "Improving LaCAM for Scalable Eventually Optimal Multi-Agent Pathfinding" (IJCAI 2023,
LaCAM*), in the papers' names:

- a *high-level node* holds a configuration (every agent's node), its parent, the agents'
  PIBT priorities and ``order``, and a queue ``tree`` of *low-level nodes*;
- a *low-level node* is a constraint: for the first ``depth`` agents of ``order`` it fixes
  where they go next (``who``/``where`` tuples, immutable);
- each expansion pops one low-level node, pushes its children (the next agent of ``order``
  to each of its candidate nodes), and asks the configuration generator for a successor that
  respects the constraint. New configurations become high-level nodes on the depth-first
  ``open`` stack; known ones are pushed again (LaCAM*'s re-insertion).

Every successor of a configuration is reachable through some constraint (a full-depth
constraint fixes all agents, and the generator returns it when it is valid), so the search is
complete: it ends with a plan when one exists and with "infeasible" when every configuration
reachable from the start has been expanded with all its constraints.

The generator is PIBT (Okumura et al., AIJ 2022) under robomove's conflict rules (see
robomove.mapf.graph): no vertex or swap conflicts and, unless ``graph.right_angle_follow``, an agent
enters a node that another agent leaves only when both move in the same direction. Adapted so:

- priority inheritance as in LaCAM3's PIBT: an agent i that wants the node of an undecided
  agent j pushes it, and j chooses among all its candidates but staying and going back, as
  if it were free (with its own swap test below: a pushed agent in a corridor may need to
  retreat as much as a free one; measured, leaving that out is what jammed warehouse aisles).
  Without right-angle following, i may follow j this step only if j goes straight on; if j
  steps aside, i tries its next candidates (often waiting) and the node j freed is kept
  empty this step so that i can enter it next step (``hold_freed``). While j decides, i is
  marked busy, so that no third agent follows i into a node i may not leave after all;
- LaCAM3's swap emulation (Okumura, AAMAS 2024) for head-on meetings in corridors: the agent
  retreats and pulls the other behind it when that is a straight move; when it steps aside
  instead (the partner may not follow at a right angle), the pull is spread over two steps
  (``pending_pulls``): its node stays empty, and next step the partner enters it first and
  goes before the agent that stepped aside, so it passes before that one returns;
- LaCAM3's scatter: before the search every agent gets a path that may be up to
  ``scatter_margin`` longer than its shortest, chosen (in random order, two or three rounds)
  to meet the fewest other paths: the same node at the same time, the same edge the other way, a
  node where another agent already rests, and without right-angle following also a move
  into a node whose agent leaves it other than straight on. PIBT tries the path's next node
  first of all. It is what closed most of the gap to the C++ LaCAM3 (warehouse 1000 SoC/LB
  under the standard rules 2.97 -> 2.09, under the strict rule 4.25 -> 3.45). With a margin
  of 0 the simplified variant of before remains: shortest paths only, chosen among the
  equally short to avoid the others' (above all moves others make the opposite way) and
  resting goals, preferred by PIBT only among equally near candidates;
- candidates are ordered by distance to the goal, ties mostly going to free nodes, then at
  random (measured on warehouse 1000: always free first takes 3 times as long, never free
  first costs sum of costs on the small maps).

LacamOptions switches these parts. An agent whose node a constrained agent enters must move
the same way (without right-angle following). A push chain takes one Python frame per agent,
so the recursion limit is raised to fit the number of agents while PIBT runs.

Every PIBT step is checked against the rules when constraints are present (constrained agents
are placed first and may clash); without constraints PIBT keeps them by construction, and the
tests check every returned plan with `robomove.mapf.graph.plan_violations`.

Configurations are hashed as the bytes of int32 arrays. Distances come from one batched BFS
(robomove.mapf.distances); the PIBT loop itself runs in plain Python over lists, with each agent's
candidates sorted for all agents at once by numpy.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field
from heapq import heappop, heappush

import numpy as np
import numpy.typing as npt

from robomove.mapf.distances import DistanceTimeout, distance_table
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GridGraph, IntArray, MapfResult, arrivals

STAY = 4
BUSY = 5
_BIG = 1 << 30
_CHECK_EVERY = 16

Constraint = tuple[int, tuple[int, ...], tuple[int, ...]]  # (depth, who, where)


@dataclass(frozen=True)
class LacamOptions:
    """Switches of the configuration generator and the search; the defaults are the measured
    best on the MovingAI benchmark (bench/mapf_bench.py). Completeness does not depend on them.

    - swap: LaCAM3's swap emulation for head-on meetings in corridors;
    - scatter: spread the agents' paths apart before the search and let PIBT prefer them;
    - scatter_margin (with right-angle following) and scatter_margin_strict (without): how
      much longer than the shortest a scatter path may be. Above 0 the paths are LaCAM3's
      (fewest meetings with the others' paths within the margin, PIBT takes the path's next
      node first of all), 0 the simplified ones (shortest paths only, preferred among
      equally near moves; scatter_goal_weight is how much they avoid resting agents' goals);
    - scatter_rounds: at most this many rounds of LaCAM3's scatter (each replans the agents
      whose paths still meet others'; stops early when a round does not reduce the meetings,
      and after the second when no more than scatter_enough meetings per agent remain:
      measured, a third round then costs a second on den520d 1000 (0.1 per agent) and gains
      nothing, 0.15 s on random-32-32-10 400 (1.4) for 0.5 %, while room-32-32-4 200 (3.5)
      gains 4 % and warehouse 1000 (3.1) 1 %); scatter_rounds_strict
      likewise without right-angle following (a third round there: as many losses as gains,
      and on random-32-32-10 400 a slower search);
    - scatter_first: PIBT tries the next node of an agent's scatter path first of all (else
      only among equally near candidates; measured, warehouse 500 strict 1.68 -> 2.12);
    - scatter_crowded_strict: without right-angle following, when LaCAM3's scatter leaves
      more than this many meetings per agent, its paths are too entangled to be followed
      first of all and the simplified scatter (shortest paths, ties only) replaces them
      (measured, strict rule, seeds 0-5 SoC/LB: maze-32-32-2 100, about 7 meetings per
      agent, 2.87 -> 2.46; room-32-32-4 200, about 5.8, keeps its detours: 5.29);
    - free_first: among equally near candidates, nodes nobody occupies now come first;
    - hold_freed: (without right-angle following) a node whose agent stepped aside for a
      pusher that may not follow it stays empty this step, kept for that pusher;
    - pending_pulls: (likewise) when a swap's retreat steps aside, the partner may not
      follow it at once: the freed node stays empty and the partner enters it first thing
      next step, going before the agent that stepped aside;
    - pibt_runs: PIBT runs per low-level node, the one with the least g + h kept (LaCAM3: 10);
    - restart_rate: chance that a known configuration sends the search back to the start
      instead of re-inserting the known node (LaCAM3: 0.1; more costs time on random-32-32-10).
    """

    swap: bool = True
    scatter: bool = True
    scatter_goal_weight: int = 8
    free_first: bool = True
    hold_freed: bool = True
    pending_pulls: bool = True
    pibt_runs: int = 1
    restart_rate: float = 0.01
    scatter_margin: int = 10
    scatter_margin_strict: int = 10
    scatter_rounds: int = 3
    scatter_rounds_strict: int = 2
    scatter_enough: float = 1.5
    scatter_first: bool = True
    scatter_crowded_strict: float = 6.3


@dataclass(eq=False)
class HighLevelNode:
    """A configuration reached by the search (LaCAM's high-level node)."""

    key: bytes  # int32 node ids of the agents, the hash of the configuration
    parent: HighLevelNode | None
    g: int  # LaCAM* cost from the start: agent-steps not spent resting at the goal
    h: int  # sum of the agents' distances to their goals
    priorities: npt.NDArray[np.float64]
    order: list[int]
    tree: deque[Constraint] = field(default_factory=deque)
    neighbors: dict[bytes, HighLevelNode] = field(default_factory=dict)
    pulls: dict[int, int] = field(default_factory=dict)  # agent -> node it is to enter next

    def config(self) -> IntArray:
        return np.frombuffer(self.key, dtype=np.int32).astype(np.int64)


class _Search:
    """The state of one LaCAM run: preloaded graph lists, distance tables, the search."""

    def __init__(
        self,
        graph: GridGraph,
        starts: IntArray,
        goals: IntArray,
        dist: npt.NDArray[np.int32],
        rng: np.random.Generator,
        options: LacamOptions,
    ) -> None:
        self.graph = graph
        self.n = len(starts)
        self.starts = starts
        self.goals = goals
        self.goal_list: list[int] = goals.tolist()
        self.rng = rng
        n_nodes = graph.num_nodes
        nbr5 = np.concatenate(
            [graph.neighbors, np.arange(n_nodes, dtype=np.int64)[:, None]], axis=1
        )
        self.nbr5 = nbr5
        self.nbr: list[list[int]] = nbr5.tolist()
        self.dist = dist
        self.rows = np.arange(self.n)[:, None]
        self.occ_now: list[int] = [-1] * n_nodes
        self.occ_next: list[int] = [-1] * n_nodes
        self.goal_key = goals.astype(np.int32).tobytes()
        self.right_angle_follow = graph.right_angle_follow
        self.generated = 0
        # the scatter paths as sorted keys agent * V + node and the direction taken there
        self.scatter_keys: IntArray | None = None
        self.scatter_dirs: IntArray | None = None
        self.options = options
        # the scatter paths' allowance over the shortest (0: shortest paths, no detours)
        self.margin = (
            options.scatter_margin if graph.right_angle_follow else options.scatter_margin_strict
        )
        self.scatter_meetings = -1  # of LaCAM3's scatter paths, when built
        self.scatter_paths: list[list[int]] = []  # per agent its node sequence (or empty)
        self.scatter_history: list[int] = []  # the meetings after each round
        self.scatter_rounds = 0
        self.scatter_retried = 0  # replans searched again without the old path's cut
        self.first_paths: IntArray | None = None
        # swap pulls left for the next step: (partner, agent that stepped aside, node)
        self.pulls: list[tuple[int, int, int]] = []  # of the last generated configuration
        self.last_pulls: list[tuple[int, int, int]] = []  # of the last PIBT run
        self.degree: list[int] = (graph.neighbors >= 0).sum(axis=1).tolist()
        # nodes with three neighbours that are no dead ends: a corridor test (the swap's)
        # always finds a branch there, whatever the occupancy
        deg_arr = np.asarray([*self.degree, 0])  # index -1 (no neighbour) reads the 0
        self.branchy: list[bool] = ((deg_arr[graph.neighbors] >= 2).sum(axis=1) >= 3).tolist()
        self.adj: list[list[int]] = [[w for w in row[:4] if w >= 0] for row in self.nbr]
        self.near_dead_end: list[bool] = (
            ((deg_arr[graph.neighbors] == 1) & (graph.neighbors >= 0)).any(axis=1).tolist()
        )

    def build_scatter(self, deadline: float) -> None:
        """Spread the agents' shortest paths apart (after LaCAM3's scatter, without its detours):
        each agent follows its distance table down to the goal, choosing among equally short
        moves the one least used by the other agents' paths, and most of all avoiding moves
        that others make the opposite way (head-on meetings in corridors). The paths only
        break ties among PIBT's candidates."""
        nbr = self.nbr
        n_nodes = self.graph.num_nodes
        edge_use = [0] * (4 * n_nodes)
        node_use = [0] * n_nodes
        for g in self.goal_list:
            node_use[g] += (
                self.options.scatter_goal_weight
            )  # agents rest there: pass elsewhere when as short
        paths: list[list[tuple[int, int]]] = [[] for _ in range(self.n)]
        starts: list[int] = self.starts.tolist()
        for i in range(self.n):
            if time.monotonic() > deadline:
                return
            row = self.dist[i]
            goal = self.goal_list[i]
            u = starts[i]
            path: list[tuple[int, int]] = []
            while u != goal:
                here = row[u]
                best_d, best_w, best_c = -1, -1, -1
                for d in range(4):
                    w = nbr[u][d]
                    if w < 0 or row[w] != here - 1:
                        continue
                    c = 4 * edge_use[4 * w + (d ^ 1)] + node_use[w]
                    if best_d < 0 or c < best_c:
                        best_d, best_w, best_c = d, w, c
                path.append((u, best_d))
                edge_use[4 * u + best_d] += 1
                node_use[best_w] += 1
                u = best_w
            paths[i] = path
        keys = [i * n_nodes + u for i, path in enumerate(paths) for u, _ in path]
        dirs = [d for path in paths for _, d in path]
        order = np.argsort(np.array(keys, dtype=np.int64), kind="stable")
        self.scatter_keys = np.array(keys, dtype=np.int64)[order]
        self.scatter_dirs = np.array(dirs, dtype=np.int64)[order]

    def build_scatter_detours(self, deadline: float) -> None:
        """LaCAM3's scatter (after Han and Yu's space utilisation optimisation): each agent in
        turn, in random order, takes the path to its goal at most `scatter_margin` longer
        than the shortest that meets the fewest others' paths (same node at the same time,
        the same edge the other way, a node where another agent already rests, and without
        right-angle following a move into a node whose agent leaves it other than straight
        on, or out of one that an agent enters from the side), fewest meetings first and
        then shortest. A later round replans only the agents whose paths still meet others',
        and the rounds stop after `scatter_rounds` (`scatter_rounds_strict`), when one does
        not reduce the meetings, or after the second when at most `scatter_enough` meetings
        per agent remain. PIBT then tries the path's next node first. Stops at `deadline`
        (the paths so far are kept)."""
        n_nodes = self.graph.num_nodes
        margin = self.margin
        # a meeting costs this many steps of detour; above the margin, fewest meetings first
        weight = margin + 1
        max_rounds = (
            self.options.scatter_rounds
            if self.right_angle_follow
            else self.options.scatter_rounds_strict
        )
        starts: list[int] = self.starts.tolist()
        goals = self.goal_list
        # node -> {time step -> agents there then}: small tables, read twice per move tried
        body: list[dict[int, list[int]]] = [{} for _ in range(n_nodes)]
        rest: list[list[int]] = [[] for _ in range(n_nodes)]  # node -> arrival times (goals)
        paths: list[list[int]] = [[] for _ in range(self.n)]

        nbr = self.nbr
        moves = [[(d, w) for d, w in enumerate(row[:4]) if w >= 0] for row in nbr]
        strict = not self.right_angle_follow

        def follows(fore: list[int], back: list[int] | None, w: int, d: int, t: int) -> int:
            """Without right-angle following: of the agents at w at time t (`fore`), those
            that leave it at t + 1 other than straight on in direction d, while an agent
            enters w from direction d (swaps, in `back`, are counted apart)."""
            ahead = nbr[w][d]
            c = 0
            for j in fore:
                pj = paths[j]
                y = pj[t + 1] if t + 1 < len(pj) else pj[-1]
                if y != w and y != ahead and (not back or j not in back):
                    c += 1
            return c

        def followed(back: list[int], u: int, w: int, d: int, t: int) -> int:
            """Without right-angle following: of the agents that enter u at t + 1 (`back`)
            while an agent leaves it for w in direction d, those coming from elsewhere than
            straight behind (swaps from w, and agents already at u, are counted apart)."""
            c = 0
            for j in back:
                x = paths[j][t]
                if x != w and x != u and nbr[x][d] != u:
                    c += 1
            return c

        def cost(u: int, w: int, t: int) -> int:
            """Meetings of a move u -> w at time t with the registered paths."""
            c = 0
            at = body[w].get(t + 1)
            if at:
                c += len(at)
            back = body[u].get(t + 1)
            fore = body[w].get(t)
            if back and fore:
                c += sum(1 for j in back if j in fore)
            if strict:
                d = nbr[u].index(w)
                if fore:
                    c += follows(fore, back, w, d, t)
                if back:
                    c += followed(back, u, w, d, t)
            for arrival in rest[w]:
                if t + 1 > arrival:
                    c += 1
            return c

        def meetings(i: int, path: list[int]) -> tuple[int, int]:
            """Meetings of agent i's path with the others' (i not registered): those of its
            moves (what the search counts), and all, with those at its goal after it."""
            c = 0
            for t in range(len(path) - 1):
                c += cost(path[t], path[t + 1], t)
            last = len(path) - 1
            after = 0
            for t, at in body[path[-1]].items():
                if t > last:
                    after += len(at)
            return c, c + after

        def enroll(i: int, path: list[int]) -> None:
            for t, v in enumerate(path):
                body[v].setdefault(t, []).append(i)
            rest[path[-1]].append(len(path) - 1)

        def clear(i: int, path: list[int]) -> None:
            for t, v in enumerate(path):
                there = body[v]
                agents = there[t]
                if len(agents) == 1:
                    del there[t]  # an empty table: nobody passes v, no look-ups there
                else:
                    agents.remove(i)
            rest[path[-1]].remove(len(path) - 1)

        seen = [0] * n_nodes  # == stamp: closed in the current search
        pushed = [0] * n_nodes  # == stamp: queued in the current search, with best_key
        best_key = [0] * n_nodes
        parent = [-1] * n_nodes
        stamp = 0
        total = 0
        best_total = -1
        best_paths: list[list[int]] = paths
        rounds = 0
        retried = 0  # replans whose cut search found no path (searched again uncut)
        while True:
            rounds += 1
            prev_total = total
            order = self.rng.permutation(self.n).tolist()
            expired = False
            for i in order:
                if time.monotonic() > deadline:
                    expired = True
                    break
                old = paths[i]
                # keys above the old path's are never popped before a path at least as good
                # is found: they are not queued (and if none is, the search runs again without)
                cut = _BIG
                met = 0
                if old:
                    clear(i, old)
                    moves_met, met = meetings(i, old)
                    if met == 0:
                        enroll(i, old)  # it meets nobody: leave it as it is
                        continue
                    total -= met
                    cut = weight * moves_met + len(old) - 1
                row = np.ascontiguousarray(self.dist[i]).data  # fast int indexing
                s = starts[i]
                goal = goals[i]
                base = row[s]
                bound = base + margin
                for _attempt in range(2):
                    stamp += 1
                    # a priority queue on weight * meetings + f, then the deepest first
                    heap: list[tuple[int, int, int, int, int]] = [(0, 0, s, -1, 0)]
                    best_key[s] = 0
                    pushed[s] = stamp
                    found = False
                    while heap:
                        _key, neg_g, v, par, c = heappop(heap)
                        if seen[v] == stamp:
                            continue
                        seen[v] = stamp
                        parent[v] = par
                        if v == goal:
                            found = True
                            break
                        gv = -neg_g
                        g1 = gv + 1
                        back = body[v].get(g1)  # who is at v next: a swap if it comes from w
                        # where the agents entering v come from (the strict rule's `followed`)
                        came = [paths[j][gv] for j in back] if strict and back else None
                        for d, w in moves[v]:
                            if seen[w] == stamp:  # (the start is closed first)
                                continue
                            dw = row[w]
                            if dw + g1 > bound:
                                continue
                            k = c
                            bw = body[w]
                            if bw:  # some path passes w (else no look-ups)
                                at = bw.get(g1)
                                if at:
                                    k += len(at)
                                fore = bw.get(gv)
                                if fore:
                                    if back:
                                        for j in back:
                                            if j in fore:
                                                k += 1
                                    if strict:
                                        ahead = nbr[w][d]  # `follows`, inlined
                                        for j in fore:
                                            pj = paths[j]
                                            y = pj[g1] if g1 < len(pj) else pj[-1]
                                            if (
                                                y != w
                                                and y != ahead
                                                and (not back or j not in back)
                                            ):
                                                k += 1
                                rw = rest[w]
                                if rw:
                                    for arrival in rw:
                                        if g1 > arrival:
                                            k += 1
                            if came:
                                for x in came:  # `followed`, inlined
                                    if x != w and x != v and nbr[x][d] != v:
                                        k += 1
                            key = weight * k + g1 + dw
                            if key > cut or (pushed[w] == stamp and best_key[w] < key):
                                continue  # beyond the old path, or w waits with a better key
                            pushed[w] = stamp
                            best_key[w] = key
                            heappush(heap, (key, -g1, w, v, k))
                    if found or cut == _BIG:
                        break
                    # no path as good as the old one within the cut: search again uncut (the
                    # old path kept instead was measured worse: room-32-32-4 2.39 -> 2.54)
                    cut = _BIG
                    retried += 1
                # the goal is always reached: the closed node nearest to it has a neighbour
                # nearer still within the bound, and that one is queued
                path = [goal]
                while path[-1] != s:
                    path.append(parent[path[-1]])
                path.reverse()
                total += meetings(i, path)[1]
                enroll(i, path)
                paths[i] = path
            self.scatter_history.append(total)
            if best_total < 0 or total < best_total:
                best_total = total
                best_paths = [list(p) for p in paths]
            if (
                expired
                or total == 0
                or rounds >= max_rounds
                or (rounds > 1 and total >= prev_total)
                or (rounds >= 2 and total <= self.options.scatter_enough * self.n)
            ):
                break
        self.scatter_meetings = best_total
        self.scatter_paths = best_paths
        self.scatter_rounds = rounds
        self.scatter_retried = retried
        keys: list[int] = []
        dirs: list[int] = []
        for i, path in enumerate(best_paths):
            for t in range(len(path) - 1):
                keys.append(i * n_nodes + path[t])
                dirs.append(nbr[path[t]].index(path[t + 1]))
        order_k = np.argsort(np.array(keys, dtype=np.int64), kind="stable")
        self.scatter_keys = np.array(keys, dtype=np.int64)[order_k]
        self.scatter_dirs = np.array(dirs, dtype=np.int64)[order_k]

    # ----- high-level nodes -----

    def h_value(self, q: IntArray) -> int:
        return int(self.dist[np.arange(self.n), q].sum())

    def root(self) -> HighLevelNode:
        q = self.starts
        d0 = self.dist[np.arange(self.n), q].astype(np.float64)
        prio = d0 / max(1, self.graph.num_nodes)
        return self._node(q.astype(np.int32).tobytes(), None, 0, prio, q)

    def _node(
        self,
        key: bytes,
        parent: HighLevelNode | None,
        g: int,
        priorities: npt.NDArray[np.float64],
        q: IntArray,
    ) -> HighLevelNode:
        order = np.argsort(-priorities, kind="stable").tolist()
        node = HighLevelNode(key, parent, g, self.h_value(q), priorities, order)
        node.tree.append((0, (), ()))
        return node

    def child(self, parent: HighLevelNode, key: bytes) -> HighLevelNode:
        q = np.frombuffer(key, dtype=np.int32).astype(np.int64)
        at_goal = q == self.goals
        prio = parent.priorities + 1.0
        prio[at_goal] = parent.priorities[at_goal] - np.floor(parent.priorities[at_goal])
        for partner, puller, _ in self.pulls:
            # the pulled partner goes before the agent that stepped aside for it
            if not at_goal[partner]:
                prio[partner] = max(prio[partner], prio[puller] + 1.0)
        g = parent.g + self.edge_cost(parent.key, key)
        node = self._node(key, parent, g, prio, q)
        node.pulls = {partner: u for partner, _, u in self.pulls}
        return node

    def edge_cost_arrays(self, a: IntArray, b: IntArray) -> int:
        """`edge_cost` of two configurations given as arrays."""
        rest = (a == self.goals) & (b == self.goals)
        return int(self.n - np.count_nonzero(rest))

    def edge_cost(self, key_from: bytes, key_to: bytes) -> int:
        """LaCAM*'s transition cost: agents that are not resting at their goal."""
        a = np.frombuffer(key_from, dtype=np.int32)
        b = np.frombuffer(key_to, dtype=np.int32)
        rest = (a == self.goals) & (b == self.goals)
        return int(self.n - np.count_nonzero(rest))

    # ----- the configuration generator -----

    def sorted_candidates(self, q: IntArray) -> list[list[int]]:
        """Per agent, its move directions (0-3, STAY): the next move of its scatter path first
        of all when the scatter has detours (`scatter_margin` > 0 and `scatter_first`), else
        nearest-to-goal first with that move first among equally near ones; then (with
        free_first) nodes nobody occupies now, then at random. Moves that do not exist come
        last."""
        cand = self.nbr5[q]
        valid = cand >= 0
        d = self.dist[self.rows, np.where(valid, cand, 0)].astype(np.float64)
        d[~valid | (d < 0)] = _BIG
        key = d + 0.5 * self.rng.random(d.shape)
        if self.options.free_first:
            occupied = np.zeros(self.graph.num_nodes, dtype=bool)
            occupied[q] = True
            taken = occupied[np.where(valid, cand, 0)]
            taken[:, STAY] = False
            key += 0.25 * taken
        skeys, sdirs = self.scatter_keys, self.scatter_dirs
        if skeys is not None and sdirs is not None and len(skeys):
            # LaCAM3's scatter: the next node of the agent's spread-out path comes first
            want = self.rows[:, 0] * self.graph.num_nodes + q
            pos = np.minimum(np.searchsorted(skeys, want), len(skeys) - 1)
            hit = np.nonzero(skeys[pos] == want)[0]
            sdir = sdirs[pos[hit]]
            if self.margin > 0 and self.options.scatter_first:
                key[hit, sdir] = -1.0  # first of all (the path may make a detour)
            else:
                key[hit, sdir] = d[hit, sdir] - 0.5  # first among the equally near
        order: list[list[int]] = np.argsort(key, axis=1).tolist()
        return order

    def generate(self, node: HighLevelNode, constraint: Constraint) -> bytes | None:
        """PIBT successor of `node` under `constraint`, or None when there is none this way.

        Runs `LacamOptions.pibt_runs` times (different random tie-breaks) and keeps the
        successor with the least g + h, as LaCAM3 does."""
        q_arr = node.config()
        q_from: list[int] = q_arr.tolist()
        occ_now = self.occ_now
        for i, u in enumerate(q_from):
            occ_now[u] = i
        best: list[int] | None = None
        best_f = -1
        best_pulls: list[tuple[int, int, int]] = []
        runs = self.options.pibt_runs
        # a push chain takes one Python frame per agent (a thousand robots in one corridor):
        # allow that much recursion while PIBT runs (Python frames do not use the C stack)
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 2 * self.n + 200))
        try:
            for _run in range(runs):
                q_to = self._pibt_step(node, q_from, q_arr, constraint)
                self.generated += 1
                if q_to is None:
                    continue
                if runs == 1:
                    best, best_pulls = q_to, self.last_pulls
                    break
                arr = np.array(q_to, dtype=np.int64)
                f = self.h_value(arr) + self.edge_cost_arrays(q_arr, arr)
                if best is None or f < best_f:
                    best, best_f, best_pulls = q_to, f, self.last_pulls
        finally:
            sys.setrecursionlimit(limit)
            for u in q_from:
                occ_now[u] = -1
        if best is None:
            return None
        self.pulls = best_pulls
        return np.array(best, dtype=np.int32).tobytes()

    def _pibt_step(
        self, node: HighLevelNode, q_from: list[int], q_arr: IntArray, constraint: Constraint
    ) -> list[int] | None:
        """One PIBT run from `node`'s configuration (occ_now set by the caller): the next
        configuration, or None when the constraint cannot be completed this way."""
        n = self.n
        nbr = self.nbr
        occ_now = self.occ_now
        occ_next = self.occ_next
        dist = self.dist
        deg = self.degree
        branchy = self.branchy
        adj = self.adj
        near_dead_end = self.near_dead_end
        goal_list = self.goal_list
        follow_any = self.right_angle_follow
        use_swap = self.options.swap
        hold_freed = self.options.hold_freed
        pending_pulls = self.options.pending_pulls and not follow_any
        node_pulls = node.pulls
        held: list[int] = []
        pulls: list[tuple[int, int, int]] = []
        self.last_pulls = pulls
        _, who, where = constraint
        q_to = [-1] * n
        dirs = [-1] * n  # -1 undecided, 0-3 a move, STAY, or BUSY (move not settled yet)
        cand: list[list[int]] = []

        def others(v: int, came: int) -> tuple[int, int]:
            """Neighbours of v other than `came` and than dead ends where an agent rests at
            its goal: how many, and (when that is one) which."""
            ws = adj[v]
            if not near_dead_end[v]:
                count = len(ws) - (came in ws)
                if count != 1:
                    return count, -1
                return 1, ws[0] if ws[0] != came else ws[1]
            count = 0
            last = -1
            for w in ws:
                if w == came:
                    continue
                a = occ_now[w]
                if deg[w] == 1 and a >= 0 and goal_list[a] == w:
                    continue
                count += 1
                last = w
            return count, last

        def swap_required(pusher: int, puller: int, v_pusher: int, v_puller: int) -> bool:
            """Whether pushing the puller back is hopeless: behind it a corridor without
            branches runs the way the pusher must go (LaCAM3's swap test)."""
            dp = dist[pusher]
            while dp[v_puller] < dp[v_pusher]:
                if branchy[v_puller]:
                    return False
                count, nxt = others(v_puller, v_pusher)
                if count >= 2:
                    return False
                if count == 0:
                    break
                v_pusher, v_puller = v_puller, nxt
            dq = dist[puller]
            return bool(
                dq[v_pusher] < dq[v_puller] and (dp[v_pusher] == 0 or dp[v_puller] < dp[v_pusher])
            )

        def swap_possible(v_pusher: int, v_puller: int) -> bool:
            """Whether retreating from v_pusher through v_puller reaches a branch."""
            origin = v_pusher
            while v_puller != origin:
                if branchy[v_puller]:
                    return True
                count, nxt = others(v_puller, v_pusher)
                if count >= 2:
                    return True
                if count == 0:
                    return False
                v_pusher, v_puller = v_puller, nxt
            return False

        def swap_partner(i: int, u: int, best: int) -> int:
            """The agent i should swap with by retreating and pulling it, or -1."""
            j = occ_now[best]
            if (
                j >= 0
                and j != i
                and dirs[j] < 0
                and swap_required(i, j, u, best)
                and swap_possible(best, u)
            ):
                return j
            if best != u:
                for w in nbr[u][:4]:
                    if w < 0 or w == best:
                        continue
                    k = occ_now[w]
                    if k >= 0 and swap_required(k, i, u, best) and swap_possible(best, u):
                        return k
            return -1

        def pibt(i: int, forced: int) -> bool:
            """Give agent i its next node; False when it has to stay although its node is
            taken (the caller then tries its own next candidate). `forced` >= 0 is the only
            direction allowed (an agent constrained to enter i's node moves that way)."""
            u = q_from[i]
            nu = nbr[u]
            cands = cand[i] if forced < 0 else [forced]
            partner = -1
            target = node_pulls.get(i, -1) if forced < 0 else -1
            if target >= 0 and target in nu:
                # the second half of a swap whose retreat stepped aside: enter its node
                dt = nu.index(target)
                cands = [dt] + [c for c in cands if c != dt]
            elif use_swap and forced < 0:
                partner = swap_partner(i, u, nu[cands[0]])
                if partner >= 0:
                    cands = cands[::-1]
            first = True
            for d in cands:
                v = nu[d]
                if v < 0:
                    continue
                if occ_next[v] >= 0:
                    first = False
                    continue
                if d != STAY:
                    j = occ_now[v]
                    if j >= 0:
                        if q_to[j] == u:
                            first = False
                            continue  # a swap
                        dj = dirs[j]
                        if dj < 0:
                            # priority inheritance: push j out of v
                            occ_next[v] = i
                            q_to[i] = v
                            dirs[i] = BUSY  # nobody may follow i until this is settled
                            if not pibt(j, -1):
                                first = False
                                continue  # j stays (it took back v)
                            if dirs[j] != d and not follow_any:
                                # j stepped aside: i may not follow it at a right angle
                                if hold_freed:
                                    occ_next[v] = n  # nobody else takes v this step
                                    held.append(v)
                                else:
                                    occ_next[v] = -1
                                q_to[i] = -1
                                dirs[i] = -1
                                first = False
                                continue
                        elif dj == BUSY or (dj != d and not follow_any):
                            first = False
                            continue
                occ_next[v] = i
                q_to[i] = v
                dirs[i] = d
                if first and partner >= 0 and dirs[partner] < 0 and occ_next[u] < 0:
                    # LaCAM3's swap: i retreats and pulls the partner into u behind it
                    ds = nbr[q_from[partner]].index(u)
                    if ds == d or follow_any:
                        occ_next[u] = partner
                        q_to[partner] = u
                        dirs[partner] = ds
                    elif pending_pulls:
                        # i stepped aside and the partner may not follow it at a right angle:
                        # u stays empty this step and the partner enters it first next step
                        occ_next[u] = n
                        held.append(u)
                        pulls.append((partner, i, u))
                return True
            occ_next[u] = i
            q_to[i] = u
            dirs[i] = STAY
            return False

        ok = True
        for c, v in zip(who, where, strict=True):
            if occ_next[v] >= 0:
                ok = False
                break
            j = occ_now[v]
            if j >= 0 and j != c and q_to[j] == q_from[c]:
                ok = False  # a swap
                break
            q_to[c] = v
            dirs[c] = nbr[q_from[c]].index(v)
            occ_next[v] = c
        if ok:
            cand = self.sorted_candidates(q_arr)
            try:
                for i in node.order:
                    if q_to[i] < 0:
                        forced = -1
                        k = occ_next[q_from[i]]
                        if k >= 0 and not follow_any:
                            forced = dirs[k]  # a constrained agent enters i's node
                        if not pibt(i, forced):
                            ok = False
                            break
            except RecursionError:
                ok = False  # a push chain deeper than Python allows: leave it to constraints
            if ok and who:
                ok = self._valid(q_from, q_to, dirs)
        for v in q_to:
            if v >= 0:
                occ_next[v] = -1
        for v in held:
            occ_next[v] = -1
        return q_to if ok else None

    def _compatible(
        self, key: bytes, who: tuple[int, ...], where: tuple[int, ...], u: int, v: int
    ) -> bool:
        """Whether one more agent moving u -> v keeps the conflict rules with the agents that
        `who`/`where` already fix. A constraint that breaks them cannot be completed to a
        valid step, nor can any longer one, so the search need not hold it (completeness is
        kept: every valid step still has its chain of constraints)."""
        nbr = self.nbr
        follow_any = self.right_angle_follow
        d_i = nbr[u].index(v)
        for c, w in zip(who, where, strict=True):
            if w == v:
                return False  # both end at v
            qc = _agent_node(key, c)
            if v == qc:  # i enters c's node while c leaves it
                if w == u or (not follow_any and nbr[qc].index(w) != d_i):
                    return False  # a swap, or following at a right angle
            elif w == u and (not follow_any and nbr[qc].index(w) != d_i):
                return False  # c follows i at a right angle (i moves: else w == v above)
        return True

    def _valid(self, q_from: list[int], q_to: list[int], dirs: list[int]) -> bool:
        """Whether the step q_from -> q_to keeps the conflict rules (occ_now still set)."""
        if len(set(q_to)) != len(q_to):
            return False
        occ_now = self.occ_now
        for i, v in enumerate(q_to):
            d = dirs[i]
            if d == STAY:
                continue
            j = occ_now[v]
            if j < 0:
                continue
            dj = dirs[j]
            if dj == STAY or dj == d ^ 1:  # vertex (j stays) or swap (opposite direction)
                return False
            if dj != d and not self.right_angle_follow:
                return False
        return True

    # ----- the search -----

    def run(
        self, deadline: float, anytime: bool, t_start: float
    ) -> tuple[HighLevelNode | None, str, dict[str, float | int | str]]:
        rng = self.rng
        nbr = self.nbr
        root = self.root()
        explored: dict[bytes, HighLevelNode] = {root.key: root}
        open_: list[HighLevelNode] = [root]
        goal: HighLevelNode | None = None
        stats: dict[str, float | int | str] = {}
        iterations = 0
        status = "infeasible"
        while open_:
            iterations += 1
            if iterations % _CHECK_EVERY == 0 and time.monotonic() > deadline:
                status = "timeout"
                break
            node = open_[-1]
            if goal is None and node.key == self.goal_key:
                goal = node
                stats["first_seconds"] = time.monotonic() - t_start
                self.first_paths = _backtrack(node)
                stats["first_sum_of_costs"] = sum_of_costs(self.first_paths, self.goals)
                if not anytime:
                    break
            if goal is not None and node.g + node.h >= goal.g:
                open_.pop()
                continue
            if not node.tree:
                open_.pop()
                continue
            constraint = node.tree.popleft()
            depth, who, where = constraint
            if depth < self.n:
                i = node.order[depth]
                u = int(node.config()[i]) if depth == 0 else _agent_node(node.key, i)
                cands = [v for v in nbr[u] if v >= 0]
                perm = rng.permutation(len(cands)).tolist()
                for k in perm:
                    v = cands[k]
                    if self._compatible(node.key, who, where, u, v):
                        node.tree.append((depth + 1, (*who, i), (*where, v)))
            key = self.generate(node, constraint)
            if key is None:
                continue
            found = explored.get(key)
            if found is None:
                new = self.child(node, key)
                explored[key] = new
                node.neighbors[key] = new
                open_.append(new)
            else:
                node.neighbors[key] = found
                if anytime:
                    self._rewrite(node, open_, goal)
                # LaCAM3's random restarts: now and then a known configuration sends the
                # search back to the start instead (the nodes on the stack stay), which breaks
                # PIBT's endless loops near the goals (room-32-32-4)
                restart = rng.random() < self.options.restart_rate
                target = root if restart else found
                if goal is None or target.g + target.h < goal.g:
                    open_.append(target)
        else:
            status = "infeasible" if goal is None else "solved"
        if goal is not None:
            status = "solved"
        stats["iterations"] = iterations
        stats["high_level_nodes"] = len(explored)
        stats["generated"] = self.generated
        return goal, status, stats

    def _rewrite(
        self, node: HighLevelNode, open_: list[HighLevelNode], goal: HighLevelNode | None
    ) -> None:
        """LaCAM*: propagate cheaper costs from `node` through the explored graph (Dijkstra
        on the known edges), re-opening improved nodes that may still lead to a better goal."""
        queue: deque[HighLevelNode] = deque([node])
        while queue:
            a = queue.popleft()
            for b in a.neighbors.values():
                g = a.g + self.edge_cost(a.key, b.key)
                if g < b.g:
                    b.g = g
                    b.parent = a
                    queue.append(b)
                    if goal is not None and b.g + b.h < goal.g:
                        open_.append(b)


def _agent_node(key: bytes, i: int) -> int:
    return int.from_bytes(key[4 * i : 4 * i + 4], "little", signed=True)


def _backtrack(node: HighLevelNode) -> IntArray:
    rows: list[IntArray] = []
    cur: HighLevelNode | None = node
    while cur is not None:
        rows.append(cur.config())
        cur = cur.parent
    rows.reverse()
    return np.stack(rows)


def sum_of_costs(paths: IntArray, goals: IntArray) -> int:
    """For each agent, the time step of its final arrival at its goal, summed."""
    return int(arrivals(paths, goals).sum())


def solve_lacam(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    anytime: bool = False,
    distances: npt.NDArray[np.int32] | None = None,
    options: LacamOptions | None = None,
) -> MapfResult:
    """Plan all agents from `starts` to `goals` (node ids) on `graph`, completely.

    Returns "solved" with paths (T+1, n) whose last row is `goals`, "infeasible" (at once, with
    the agent named, when a goal cannot be reached from its start; else when the search space
    is exhausted), or "timeout" when `deadline` (a time.monotonic() value) passes first. With
    `anytime`, LaCAM* goes on improving the first plan until the deadline or until it is
    proven optimal for its cost; stats then carry the first solution's figures too.
    `options` tunes the configuration generator (see LacamOptions). `distances`, if given,
    is ``robomove.mapf.distances.distance_table(graph, goals)`` computed already by the caller.
    Raises InvalidInstance for malformed input (node ids out of range, two agents on one start).
    """
    t_start = time.monotonic()
    opts = LacamOptions() if options is None else options
    starts = np.asarray(starts, dtype=np.int64).reshape(-1)
    goals = np.asarray(goals, dtype=np.int64).reshape(-1)
    n = len(starts)
    if len(goals) != n:
        raise InvalidInstance(f"{n} starts but {len(goals)} goals")
    n_nodes = graph.num_nodes
    for label, arr in (("start", starts), ("goal", goals)):
        bad = np.nonzero((arr < 0) | (arr >= n_nodes))[0]
        if len(bad):
            i = int(bad[0])
            raise InvalidInstance(f"agent {i}'s {label} {int(arr[i])} is not a node of the graph")
    uniq, first, counts = np.unique(starts, return_index=True, return_counts=True)
    if np.any(counts > 1):
        v = int(uniq[counts > 1][0])
        who = np.nonzero(starts == v)[0].tolist()
        raise InvalidInstance(f"agents {who[0]} and {who[1]} start on the same node {v}")
    del first
    stats: dict[str, float | int | str] = {"agents": n}
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64), stats=stats)
    uniq, counts = np.unique(goals, return_counts=True)
    if np.any(counts > 1):
        v = int(uniq[counts > 1][0])
        who = np.nonzero(goals == v)[0].tolist()
        return MapfResult(
            "infeasible",
            None,
            message=f"agents {who[0]} and {who[1]} have the same goal node {v}",
            stats=stats,
        )
    if distances is not None and distances.shape == (n, n_nodes):
        dist = distances
    else:
        try:
            dist = distance_table(graph, goals, deadline=deadline)
        except DistanceTimeout as exc:
            message = str(exc)
            return MapfResult("timeout", None, message=message, stats=stats)
    stats["distance_seconds"] = time.monotonic() - t_start
    d0 = dist[np.arange(n), starts]
    if np.any(d0 < 0):
        i = int(np.nonzero(d0 < 0)[0][0])
        cells = graph.cells
        return MapfResult(
            "infeasible",
            None,
            message=(
                f"agent {i} cannot reach its goal: no path from {tuple(cells[starts[i]].tolist())}"
                f" to {tuple(cells[goals[i]].tolist())}"
            ),
            stats=stats,
        )
    stats["lower_bound"] = int(d0.sum())
    search = _Search(graph, starts, goals, dist, rng, opts)
    if opts.scatter:
        now = time.monotonic()
        scatter_deadline = now + (deadline - now) / 2  # LaCAM3 gives it half the time left
        if search.margin > 0:
            search.build_scatter_detours(scatter_deadline)
            stats["scatter_meetings"] = search.scatter_meetings
            stats["scatter_rounds"] = search.scatter_rounds
            stats["scatter_retried"] = search.scatter_retried
            crowded = opts.scatter_crowded_strict * n
            if not graph.right_angle_follow and search.scatter_meetings > crowded:
                search.margin = 0  # PIBT takes the paths below as tie-breaks only
                search.build_scatter(scatter_deadline)
                stats["scatter_crowded"] = 1
        else:
            search.build_scatter(scatter_deadline)
        stats["scatter_seconds"] = time.monotonic() - t_start - float(stats["distance_seconds"])
    goal, status, run_stats = search.run(deadline, anytime, t_start)
    stats.update(run_stats)
    stats["seconds"] = time.monotonic() - t_start
    if goal is None:
        message = (
            "the deadline passed before a plan was found"
            if status == "timeout"
            else "every reachable configuration was searched: no plan exists"
        )
        return MapfResult(
            "timeout" if status == "timeout" else "infeasible", None, message=message, stats=stats
        )
    paths = _backtrack(goal)
    first_plan = search.first_paths
    if first_plan is not None and sum_of_costs(first_plan, goals) <= sum_of_costs(paths, goals):
        # LaCAM*'s cost (agent-steps away from rest) is not the sum of costs: keep the first
        # plan when the refined one is no better by the final-arrival measure
        paths = first_plan
    stats["sum_of_costs"] = sum_of_costs(paths, goals)
    stats["makespan"] = len(paths) - 1
    return MapfResult("solved", paths, stats=stats)


__all__ = ["HighLevelNode", "LacamOptions", "solve_lacam", "sum_of_costs"]
