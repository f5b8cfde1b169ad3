"""LaCAM3's scatter: before the search, every agent gets a path that meets the others' little.

Each agent in turn, in random order, takes the path to its goal at most `ScatterSettings.margin`
longer than its shortest that meets the fewest others' paths, fewest meetings first and then
shortest (after Han and Yu's space utilisation optimisation). A meeting is one entry of the
table `_Meetings.move`: the same node at the same time, the same edge the other way, a node
where another agent already rests, and without right-angle following a move into a node whose
agent leaves it other than straight on, or out of one that an agent enters from the side. A
later round replans only the agents whose paths still meet others'. PIBT then tries the path's
next node first of all (`Scatter.detours`).

With a margin of 0, or when the paths stay too entangled to be followed first of all (without
right-angle following, more than `crowded_strict` meetings per agent at the end, or more than
`crowded_first` already during the first round, whose total only grows as agents are added),
the simplified scatter takes their place: shortest paths only, chosen among the equally short
to avoid the moves others make the opposite way and the goals where agents rest, preferred by
PIBT only among equally near candidates.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from heapq import heappop, heappush

import numpy as np

from robomove.mapf.graph import GraphTimeout, IntArray, node_chunks
from robomove.mapf.instance import Instance

_BIG = 1 << 30


@dataclass(frozen=True)
class ScatterSettings:
    """How the scatter spreads the paths; the defaults are the planners'."""

    margin: int = 10  # a path may be this much longer than the shortest (0: shortest only)
    rounds: int = 3  # at most this many rounds with right-angle following
    rounds_strict: int = 2  # ... and without it
    enough: float = 1.5  # from the second round on, stop at no more meetings per agent
    crowded_strict: float = 6.3  # without right-angle following, more per agent: shortest paths
    # ... and more per agent already in the first round: shortest paths at once (the later
    # rounds take away too little of that to end below crowded_strict; docs/planners.md)
    crowded_first: float = 8.0
    goal_weight: int = 8  # the simplified scatter's cost of passing a goal, in paths through
    # the scatter ends after this part of the time left at its start (LaCAM3 gives it half;
    # the search after it needs more on the largest maps; docs/planners.md)
    time_share: float = 1 / 3


@dataclass
class Scatter:
    """Per agent at a node, the direction its scatter path takes there: ``dirs[k]`` for the
    sorted keys ``keys[k] = agent * V + node``. `detours`: the paths may be longer than the
    shortest and PIBT takes them first of all (else they only break ties)."""

    keys: IntArray
    dirs: IntArray
    detours: bool
    paths: list[list[int]] = field(default_factory=list)  # per agent (detours only)
    meetings: int = -1  # of the detour paths kept
    rounds: int = 0
    retried: int = 0  # replans searched again without the old path's cut
    history: list[int] = field(default_factory=list)  # the meetings after each round
    crowded: bool = False  # detour paths were replaced by shortest ones


def build_scatter(
    inst: Instance, rng: np.random.Generator, deadline: float, settings: ScatterSettings
) -> Scatter:
    """The scatter of the module docstring, ended at `deadline` (the paths so far are kept).
    Its per-node tables are set up until the instance's own deadline (the run's): when that
    passes first, the scatter is empty."""
    empty = np.zeros(0, dtype=np.int64)
    if settings.margin <= 0:
        table = shortest_scatter(inst, deadline, settings.goal_weight)
        keys, dirs = table if table is not None else (empty, empty)
        return Scatter(keys, dirs, detours=False)
    try:
        detour = _DetourScatter(inst, rng, settings, deadline=inst.deadline)
    except GraphTimeout:
        return Scatter(empty, empty, detours=False, paths=[[] for _ in range(inst.n)])
    scatter = detour.run(deadline)
    if not inst.right_angle_follow and (
        scatter.crowded or scatter.meetings > settings.crowded_strict * inst.n
    ):
        scatter.detours = False
        scatter.crowded = True
        table = shortest_scatter(inst, deadline, settings.goal_weight)
        if table is not None:
            scatter.keys, scatter.dirs = table
    return scatter


def _sorted_table(keys: list[int], dirs: list[int]) -> tuple[IntArray, IntArray]:
    order = np.argsort(np.array(keys, dtype=np.int64), kind="stable")
    return np.array(keys, dtype=np.int64)[order], np.array(dirs, dtype=np.int64)[order]


def shortest_scatter(
    inst: Instance, deadline: float, goal_weight: int
) -> tuple[IntArray, IntArray] | None:
    """The simplified scatter: each agent walks its distance table down to the goal, choosing
    among equally short moves the one least used by the paths before it, and most of all
    avoiding moves that others make the opposite way (a use counts 4, a goal `goal_weight`).
    Returns the sorted (keys, dirs) table, or None when `deadline` passed first."""
    nbr = inst.nbr
    n_nodes = inst.n_nodes
    edge_use = [0] * (4 * n_nodes)
    node_use = [0] * n_nodes
    for g in inst.goal_list:
        node_use[g] += goal_weight  # agents rest there: pass elsewhere when as short
    keys: list[int] = []
    dirs: list[int] = []
    for i in range(inst.n):
        if time.monotonic() > deadline:
            return None
        row = inst.dist[i]
        goal = inst.goal_list[i]
        u = inst.start_list[i]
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
            keys.append(i * n_nodes + u)
            dirs.append(best_d)
            edge_use[4 * u + best_d] += 1
            node_use[best_w] += 1
            u = best_w
    return _sorted_table(keys, dirs)


class _Meetings:
    """The registered paths: ``body[v][t]`` the agents at node v at step t, ``rest[v]`` the
    arrival steps of the paths ending at v (they rest there from then on)."""

    def __init__(self, inst: Instance, *, deadline: float | None = None) -> None:
        self.nbr = inst.nbr
        self.strict = not inst.right_angle_follow
        self.body: list[dict[int, list[int]]] = []
        self.rest: list[list[int]] = []
        doing = "the scatter's meeting table was set up"
        for part in node_chunks(inst.n_nodes, deadline=deadline, doing=doing):
            count = part.stop - part.start
            self.body.extend({} for _ in range(count))
            self.rest.extend([] for _ in range(count))
        self.paths: list[list[int]] = [[] for _ in range(inst.n)]

    def came(self, v: int, t: int) -> tuple[list[int] | None, list[int] | None]:
        """The agents at v at step t + 1 (`back`) and, without right-angle following, where
        each of them is at t (`came`): what `move` needs of a move out of v at t."""
        back = self.body[v].get(t + 1)
        if not self.strict or not back:
            return back, None
        paths = self.paths
        return back, [paths[j][t] for j in back]

    def move(
        self, u: int, w: int, d: int, t: int, back: list[int] | None, came: list[int] | None
    ) -> int:
        """The meetings of a move u -> w (direction d) from step t with the registered paths:
        agents at w at t + 1, agents going w -> u (of `back`), agents resting at w; without
        right-angle following also agents at w at t that leave it other than straight on, and
        agents entering u at t + 1 from elsewhere than straight behind (from `came`)."""
        k = 0
        bw = self.body[w]
        if bw:
            at = bw.get(t + 1)
            if at:
                k += len(at)
            fore = bw.get(t)
            if fore:
                if back:
                    for j in back:
                        if j in fore:
                            k += 1  # a swap
                if self.strict:
                    ahead = self.nbr[w][d]
                    paths = self.paths
                    for j in fore:
                        pj = paths[j]
                        y = pj[t + 1] if t + 1 < len(pj) else pj[-1]
                        if y != w and y != ahead and (not back or j not in back):
                            k += 1  # j turns as the mover enters behind it
            for arrival in self.rest[w]:
                if t + 1 > arrival:
                    k += 1
        if came:
            nbr = self.nbr
            for x in came:
                if x != w and x != u and nbr[x][d] != u:
                    k += 1  # an agent enters u from the side as the mover leaves it
        return k

    def of_path(self, path: list[int]) -> tuple[int, int]:
        """The meetings of an unregistered `path`: of its moves (what the search counts), and
        all, with those of agents passing its goal after it arrived."""
        c = self._moves_met(path) if self.strict else self._moves_met_following(path)
        return c, c + self.after(path)

    def after(self, path: list[int]) -> int:
        """The meetings of agents passing the goal of an unregistered `path` after it arrived."""
        last = len(path) - 1
        return sum(len(at) for t, at in self.body[path[-1]].items() if t > last)

    def of_own_path(self, path: list[int]) -> tuple[int, int]:
        """With right-angle following, `of_path` of a registered `path` with the others':
        a scatter path never waits nor comes back to a node, so the only meeting with itself
        is its own presence at each node it enters."""
        moves_met, met = self.of_path(path)
        return moves_met - (len(path) - 1), met - (len(path) - 1)

    def _moves_met(self, path: list[int]) -> int:
        """The meetings of `path`'s moves, by `move`."""
        c = 0
        nbr = self.nbr
        for t in range(len(path) - 1):
            u, w = path[t], path[t + 1]
            back, came = self.came(u, t)
            c += self.move(u, w, nbr[u].index(w), t, back, came)
        return c

    def _moves_met_following(self, path: list[int]) -> int:
        """`_moves_met` with right-angle following: `move` inlined, without its checks of the
        turns (the same count, fewer calls)."""
        c = 0
        body, rest = self.body, self.rest
        u = path[0]
        for t in range(len(path) - 1):
            w = path[t + 1]
            bw = body[w]
            if bw:
                t1 = t + 1
                at = bw.get(t1)
                if at:
                    c += len(at)
                fore = bw.get(t)
                if fore:
                    back = body[u].get(t1)
                    if back:
                        for j in back:
                            if j in fore:
                                c += 1  # a swap
                for arrival in rest[w]:
                    if t1 > arrival:
                        c += 1
            u = w
        return c

    def enroll(self, i: int, path: list[int]) -> None:
        body = self.body
        for t, v in enumerate(path):
            there = body[v]
            agents = there.get(t)
            if agents is None:
                there[t] = [i]
            else:
                agents.append(i)
        self.rest[path[-1]].append(len(path) - 1)
        self.paths[i] = path

    def clear(self, i: int, path: list[int]) -> None:
        for t, v in enumerate(path):
            there = self.body[v]
            agents = there[t]
            if len(agents) == 1:
                del there[t]  # an empty table: nobody passes v, no look-ups there
            else:
                agents.remove(i)
        self.rest[path[-1]].remove(len(path) - 1)


class _PathSearch:
    """Best-first search for one agent's scatter path: key ``(margin + 1) * meetings + g + h``
    (a meeting costs more than any detour allowed), the deepest first among equal keys, within
    `margin` of the shortest, no key above the cut."""

    def __init__(
        self, inst: Instance, table: _Meetings, margin: int, *, deadline: float | None = None
    ) -> None:
        self.inst = inst
        self.table = table
        self.margin = margin
        self.weight = margin + 1
        self.moves: list[list[tuple[int, int]]] = []
        self.ends: list[list[int]] = []  # the nodes of `moves`, in the same order
        doing = "the scatter's moves were listed"
        for part in node_chunks(inst.n_nodes, deadline=deadline, doing=doing):
            rows = inst.nbr[part]
            self.moves.extend([(d, w) for d, w in enumerate(row[:4]) if w >= 0] for row in rows)
            self.ends.extend([w for w in row[:4] if w >= 0] for row in rows)
        n_nodes = inst.n_nodes
        self.seen = [0] * n_nodes  # == stamp: closed in the current search
        self.pushed = [0] * n_nodes  # == stamp: queued in the current search, with best_key
        self.best_key = [0] * n_nodes
        self.parent = [-1] * n_nodes
        self.stamp = 0
        self.retried = 0

    def path(self, i: int, cut: int) -> tuple[list[int], int]:
        """Agent i's path and the meetings of its moves; when no path within `cut` exists,
        searched again without it."""
        row = np.ascontiguousarray(self.inst.dist[i]).data  # fast int indexing
        s, goal = self.inst.start_list[i], self.inst.goal_list[i]
        bound = row[s] + self.margin
        met = self._search(row, s, goal, bound, cut)
        while met < 0 and cut != _BIG:
            cut = _BIG
            self.retried += 1
            met = self._search(row, s, goal, bound, cut)
        # the goal is always reached: the closed node nearest to it has a neighbour nearer
        # still within the bound, and that one is queued
        path = [goal]
        while path[-1] != s:
            path.append(self.parent[path[-1]])
        path.reverse()
        return path, met

    def _search(self, row: memoryview, s: int, goal: int, bound: int, cut: int) -> int:
        """One search from s to goal within `bound` steps and `cut`: the meetings of the moves
        of the path found (``parent`` then holds it), the `_Meetings.of_path` count, or -1."""
        if self.table.strict:
            return self._search_general(row, s, goal, bound, cut)
        return self._search_following(row, s, goal, bound, cut)

    def _search_general(self, row: memoryview, s: int, goal: int, bound: int, cut: int) -> int:
        """`_search` by `_Meetings.move`, under either rule."""
        self.stamp += 1
        stamp, seen, pushed = self.stamp, self.seen, self.pushed
        best_key, parent, moves = self.best_key, self.parent, self.moves
        table = self.table
        body, paths, move, weight = table.body, table.paths, table.move, self.weight
        strict = table.strict
        heap: list[tuple[int, int, int, int, int]] = [(0, 0, s, -1, 0)]
        best_key[s] = 0
        pushed[s] = stamp
        while heap:
            _key, neg_g, v, par, c = heappop(heap)
            if seen[v] == stamp:
                continue
            seen[v] = stamp
            parent[v] = par
            if v == goal:
                return c
            gv = -neg_g
            g1 = gv + 1
            # `_Meetings.came`, inlined: the agents at v next step and where they come from
            bv = body[v]
            back = bv.get(g1) if bv else None
            came = [paths[j][gv] for j in back] if strict and back else None
            for d, w in moves[v]:
                if seen[w] == stamp:  # (the start is closed first)
                    continue
                dw = row[w]
                if dw + g1 > bound:
                    continue
                k = c + move(v, w, d, gv, back, came) if body[w] or came else c
                key = weight * k + g1 + dw
                if key > cut or (pushed[w] == stamp and best_key[w] < key):
                    continue  # beyond the old path, or w waits with a better key
                pushed[w] = stamp
                best_key[w] = key
                heappush(heap, (key, -g1, w, v, k))
        return -1

    def _search_following(self, row: memoryview, s: int, goal: int, bound: int, cut: int) -> int:
        """`_search` with right-angle following, `_Meetings.move` inlined without its checks of
        the turns: the same pops in the same order, fewer calls."""
        self.stamp += 1
        stamp, seen, pushed = self.stamp, self.seen, self.pushed
        best_key, parent, ends = self.best_key, self.parent, self.ends
        body, rest, weight = self.table.body, self.table.rest, self.weight
        heap: list[tuple[int, int, int, int, int]] = [(0, 0, s, -1, 0)]
        best_key[s] = 0
        pushed[s] = stamp
        while heap:
            _key, neg_g, v, par, c = heappop(heap)
            if seen[v] == stamp:
                continue
            seen[v] = stamp
            parent[v] = par
            if v == goal:
                return c
            gv = -neg_g
            g1 = gv + 1
            neg_g1 = neg_g - 1
            room = bound - g1  # the largest distance left a neighbour may have
            met = weight * c + g1  # the key without meetings on the move, nor distance
            bv = body[v]
            back = bv.get(g1) if bv else None  # the agents at v next step
            for w in ends[v]:
                if seen[w] == stamp:  # (the start is closed first)
                    continue
                dw = row[w]
                if dw > room:
                    continue
                bw = body[w]
                k = c
                if not bw:  # nobody passes w: no meetings on this move
                    key = met + dw
                else:  # `_Meetings.move`
                    at = bw.get(g1)
                    if at:
                        k += len(at)
                    if back:
                        fore = bw.get(gv)
                        if fore:
                            for j in back:
                                if j in fore:
                                    k += 1  # a swap
                    for arrival in rest[w]:
                        if g1 > arrival:
                            k += 1
                    key = weight * k + g1 + dw
                if key > cut or (pushed[w] == stamp and best_key[w] < key):
                    continue  # beyond the old path, or w waits with a better key
                pushed[w] = stamp
                best_key[w] = key
                heappush(heap, (key, neg_g1, w, v, k))
        return -1


class _DetourScatter:
    """The rounds of LaCAM3's scatter over one instance."""

    def __init__(
        self,
        inst: Instance,
        rng: np.random.Generator,
        settings: ScatterSettings,
        *,
        deadline: float | None = None,
    ) -> None:
        """GraphTimeout once `deadline` has passed while the per-node tables are set up."""
        self.inst = inst
        self.rng = rng
        self.settings = settings
        self.table = _Meetings(inst, deadline=deadline)
        self.search = _PathSearch(inst, self.table, settings.margin, deadline=deadline)
        self.total = 0  # the meetings of the registered paths

    def run(self, deadline: float) -> Scatter:
        """Rounds until one does not reduce the meetings, none are left, the rounds are used
        up, or (from the second) at most `enough` per agent remain; the best round is kept."""
        s = self.settings
        n = self.inst.n
        max_rounds = s.rounds if self.inst.right_angle_follow else s.rounds_strict
        history: list[int] = []
        best_paths: list[list[int]] = self.table.paths
        rounds = 0
        # without right-angle following, the first round gives up once it is crowded
        give_up = _BIG if self.inst.right_angle_follow else s.crowded_first * n
        while True:
            rounds += 1
            prev_total = self.total
            expired = self._round(deadline, give_up if rounds == 1 else _BIG)
            history.append(self.total)
            if self.total > give_up:
                return self._crowded(rounds, history)
            if len(history) == 1 or self.total < min(history[:-1]):
                best_paths = [list(p) for p in self.table.paths]
            if (
                expired
                or self.total == 0
                or rounds >= max_rounds
                or (rounds > 1 and self.total >= prev_total)
                or (rounds >= 2 and self.total <= s.enough * n)
            ):
                break
        return self._result(best_paths, min(history), rounds, history)

    def _round(self, deadline: float, give_up: float) -> bool:
        """Replan every agent whose path meets others', in random order; True when the
        deadline ended the round. The round also ends once the meetings exceed `give_up`."""
        for i in self.rng.permutation(self.inst.n).tolist():
            if time.monotonic() > deadline:
                return True
            self._replan(i)
            if self.total > give_up:
                return False
        return False

    def _replan(self, i: int) -> None:
        table = self.table
        old = table.paths[i]
        # keys above the old path's are never popped before a path at least as good is
        # found: they are not queued (and if none is, the search runs again without)
        cut = _BIG
        if old:
            if table.strict:
                table.clear(i, old)
                moves_met, met = table.of_path(old)
                if met == 0:
                    table.enroll(i, old)  # it meets nobody: leave it as it is
                    return
            else:
                moves_met, met = table.of_own_path(old)
                if met == 0:
                    return  # it meets nobody: leave it as it is
                table.clear(i, old)
            self.total -= met
            cut = self.search.weight * moves_met + len(old) - 1
        path, moves_met = self.search.path(i, cut)
        self.total += moves_met + table.after(path)
        table.enroll(i, path)

    def _crowded(self, rounds: int, history: list[int]) -> Scatter:
        """The scatter of a first round that gave up: no table (the simplified scatter's
        takes its place), the paths so far."""
        empty = np.zeros(0, dtype=np.int64)
        paths = [list(p) for p in self.table.paths]
        meetings, retried = self.total, self.search.retried
        return Scatter(empty, empty, False, paths, meetings, rounds, retried, history, True)

    def _result(
        self, paths: list[list[int]], meetings: int, rounds: int, history: list[int]
    ) -> Scatter:
        nbr = self.inst.nbr
        n_nodes = self.inst.n_nodes
        keys: list[int] = []
        dirs: list[int] = []
        for i, path in enumerate(paths):
            for t in range(len(path) - 1):
                keys.append(i * n_nodes + path[t])
                dirs.append(nbr[path[t]].index(path[t + 1]))
        skeys, sdirs = _sorted_table(keys, dirs)
        return Scatter(skeys, sdirs, True, paths, meetings, rounds, self.search.retried, history)
