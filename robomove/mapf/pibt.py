"""PIBT (Okumura et al., AIJ 2022): one synchronous step for all agents, by priority
inheritance, under the conflict rule of robomove.mapf.conflict. LaCAM's configuration
generator.

Agents are taken in priority order; each tries its candidate moves (`candidates`) in turn:

- priority inheritance as in LaCAM3's PIBT: an agent i that wants the node of an undecided
  agent j pushes it, and j chooses among all its candidates but staying and going back, as if
  it were free (a pushed agent in a corridor may need to retreat as much as a free one). When
  the rule does not let i follow j's move (j steps aside at a right angle), i tries its next
  candidates and the node j freed is kept empty this step, so that i can enter it next step.
  While j decides, i is marked BUSY, so that no third agent follows i into a node i may not
  leave after all;
- LaCAM3's swap for head-on meetings in corridors (robomove.mapf.swap): the agent retreats
  and pulls the other behind it when the rule lets the other follow; when it does not (the
  agent stepped aside), the pull is spread over two steps (`pulls`): its node stays empty, and
  next step the partner enters it first and goes before the agent that stepped aside, so it
  passes before that one returns;
- candidates are ordered by distance to the goal, ties going to nodes nobody occupies now,
  then at random; the next move of the agent's scatter path comes first of all when the
  scatter has detours, else first among the equally near.

Agents a constraint fixes are placed first and may clash; the step is then checked against the
rule as a whole (`valid`). A push chain takes two Python frames per agent, so the recursion
limit is raised to fit the number of agents while a step runs.
"""

from __future__ import annotations

import sys

import numpy as np

from robomove.mapf.conflict import follow_table
from robomove.mapf.graph import STAY, IntArray
from robomove.mapf.instance import Instance
from robomove.mapf.scatter import Scatter
from robomove.mapf.swap import SwapTest

BUSY = 5  # the direction code of an agent whose move is not settled yet: nobody follows it
_BIG = 1 << 30

Constraint = tuple[int, tuple[int, ...], tuple[int, ...]]  # (depth, who, where)
Pull = tuple[int, int, int]  # (partner, agent that stepped aside, node the partner enters)


class Pibt:
    """The configuration generator of one LaCAM run: the instance as lists, the occupancy of
    the current and the next configuration, and the state of the step under way."""

    def __init__(self, inst: Instance, rng: np.random.Generator) -> None:
        self.inst = inst
        self.rng = rng
        self.n = inst.n
        self.nbr = inst.nbr
        self.rows = np.arange(self.n)[:, None]
        self.occ_now: list[int] = [-1] * inst.n_nodes
        self.occ_next: list[int] = [-1] * inst.n_nodes
        # leader x follower; an agent marked BUSY is followed by nobody
        self.follow: list[tuple[bool, ...]] = [
            *follow_table(right_angle_follow=inst.right_angle_follow),
            (False,) * 4,
        ]
        self.swap = SwapTest(inst, self.occ_now)
        self.scatter: Scatter | None = None
        self.generated = 0
        # the step under way
        self.q_from: list[int] = []
        self.q_to: list[int] = []
        self.dirs: list[int] = []  # -1 undecided, 0-3 a move, STAY, or BUSY
        self.cand: list[list[int]] = []
        self.held: list[int] = []  # nodes kept empty this step
        self.pulls: list[Pull] = []
        self.node_pulls: dict[int, int] = {}  # agent -> node it is to enter first this step

    def candidates(self, q: IntArray) -> list[list[int]]:
        """Per agent, its move directions (0-3, STAY) in the order it tries them (see the
        module docstring); moves that do not exist come last."""
        inst = self.inst
        cand = inst.nbr5[q]
        valid = cand >= 0
        d = inst.dist[self.rows, np.where(valid, cand, 0)].astype(np.float64)
        d[~valid | (d < 0)] = _BIG
        key = d + 0.5 * self.rng.random(d.shape)
        occupied = np.zeros(inst.n_nodes, dtype=bool)
        occupied[q] = True
        taken = occupied[np.where(valid, cand, 0)]
        taken[:, STAY] = False
        key += 0.25 * taken
        sc = self.scatter
        if sc is not None and len(sc.keys):
            want = self.rows[:, 0] * inst.n_nodes + q
            pos = np.minimum(np.searchsorted(sc.keys, want), len(sc.keys) - 1)
            hit = np.nonzero(sc.keys[pos] == want)[0]
            sdir = sc.dirs[pos[hit]]
            if sc.detours:
                key[hit, sdir] = -1.0  # first of all (the path may make a detour)
            else:
                key[hit, sdir] = d[hit, sdir] - 0.5  # first among the equally near
        order: list[list[int]] = np.argsort(key, axis=1).tolist()
        return order

    def step(
        self, q_arr: IntArray, order: list[int], pulls: dict[int, int], constraint: Constraint
    ) -> list[int] | None:
        """The next configuration from `q_arr` (agents taken in `order`, `pulls` the second
        halves of swaps due now) that respects `constraint`, or None when there is none this
        way. The swaps it leaves for the next step are in `self.pulls`."""
        q_from: list[int] = q_arr.tolist()
        occ_now = self.occ_now
        for i, u in enumerate(q_from):
            occ_now[u] = i
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 4 * self.n + 200))
        try:
            q_to = self._run(q_from, q_arr, order, pulls, constraint)
        finally:
            sys.setrecursionlimit(limit)
            for u in q_from:
                occ_now[u] = -1
        self.generated += 1
        return q_to

    def _run(
        self,
        q_from: list[int],
        q_arr: IntArray,
        order: list[int],
        pulls: dict[int, int],
        constraint: Constraint,
    ) -> list[int] | None:
        n = self.n
        _, who, where = constraint
        self.q_from, self.q_to, self.dirs = q_from, [-1] * n, [-1] * n
        self.held, self.pulls, self.node_pulls = [], [], pulls
        q_to, dirs, occ_next = self.q_to, self.dirs, self.occ_next
        ok = self._place(who, where)
        if ok:
            self.cand = self.candidates(q_arr)
            try:
                for i in order:
                    if q_to[i] < 0:
                        forced = -1
                        k = occ_next[q_from[i]]
                        if k >= 0 and not self.inst.right_angle_follow:
                            forced = dirs[k]  # a constrained agent enters i's node straight on
                        if not self.push(i, forced):
                            ok = False
                            break
            except RecursionError:
                ok = False  # a push chain deeper than Python allows: leave it to constraints
            if ok and who:
                ok = self.valid()
        for v in q_to:
            if v >= 0:
                occ_next[v] = -1
        for v in self.held:
            occ_next[v] = -1
        return q_to if ok else None

    def _place(self, who: tuple[int, ...], where: tuple[int, ...]) -> bool:
        """Put the agents the constraint fixes on their nodes; False at a vertex or swap clash."""
        q_from, q_to, occ_now, occ_next = self.q_from, self.q_to, self.occ_now, self.occ_next
        for c, v in zip(who, where, strict=True):
            if occ_next[v] >= 0:
                return False
            j = occ_now[v]
            if j >= 0 and j != c and q_to[j] == q_from[c]:
                return False  # a swap
            q_to[c] = v
            self.dirs[c] = self.nbr[q_from[c]].index(v)
            occ_next[v] = c
        return True

    def push(self, i: int, forced: int) -> bool:
        """Give agent i its next node; False when it has to stay although its node is taken
        (the caller then tries its own next candidate). `forced` >= 0 is the only direction
        allowed (an agent constrained to enter i's node moves that way)."""
        q_to, dirs, occ_now, occ_next = self.q_to, self.dirs, self.occ_now, self.occ_next
        u = self.q_from[i]
        nu = self.nbr[u]
        cands, partner = self._order(i, u, nu, forced)
        first = True
        for d in cands:
            v = nu[d]
            if v < 0:
                continue
            if occ_next[v] >= 0 or (
                d != STAY and occ_now[v] >= 0 and not self._may_enter(i, u, v, d)
            ):
                first = False
                continue
            occ_next[v] = i
            q_to[i] = v
            dirs[i] = d
            if first and partner >= 0:
                self._pull(i, u, d, partner)
            return True
        occ_next[u] = i
        q_to[i] = u
        dirs[i] = STAY
        return False

    def _order(self, i: int, u: int, nu: list[int], forced: int) -> tuple[list[int], int]:
        """Agent i's candidates in the order tried, and its swap partner (or -1): a pull due
        this step goes first; a swap partner reverses the order (i retreats)."""
        if forced >= 0:
            return [forced], -1
        cands = self.cand[i]
        target = self.node_pulls.get(i, -1) if self.node_pulls else -1
        if target >= 0 and target in nu:
            # the second half of a swap whose retreat stepped aside: enter its node
            dt = nu.index(target)
            return [dt] + [c for c in cands if c != dt], -1
        partner = self.swap.partner(i, u, nu[cands[0]], self.dirs)
        if partner >= 0:
            return cands[::-1], partner
        return cands, -1

    def _may_enter(self, i: int, u: int, v: int, d: int) -> bool:
        """Whether i may move u -> v (direction d) past the agent j now at v: not a swap, and
        j's move lets i follow it; an undecided j is pushed out first."""
        j = self.occ_now[v]
        if self.q_to[j] == u:
            return False  # a swap
        dj = self.dirs[j]
        if dj >= 0:
            return self.follow[dj][d]
        # priority inheritance: i claims v and pushes j out of it
        self.occ_next[v] = i
        self.q_to[i] = v
        self.dirs[i] = BUSY  # nobody may follow i until this is settled
        if not self.push(j, -1):
            return False  # j stays (it took back v)
        if not self.follow[self.dirs[j]][d]:
            # j stepped aside and i may not follow it: v stays empty this step, kept for i
            self.occ_next[v] = self.n
            self.held.append(v)
            self.q_to[i] = -1
            self.dirs[i] = -1
            return False
        return True

    def _pull(self, i: int, u: int, d: int, partner: int) -> None:
        """LaCAM3's swap: i retreated from u in direction d; the partner enters u behind it."""
        if self.dirs[partner] >= 0 or self.occ_next[u] >= 0:
            return
        ds = self.nbr[self.q_from[partner]].index(u)
        if self.follow[d][ds]:
            self.occ_next[u] = partner
            self.q_to[partner] = u
            self.dirs[partner] = ds
        else:
            # the partner may not follow i at once: u stays empty this step and the partner
            # enters it first thing next step
            self.occ_next[u] = self.n
            self.held.append(u)
            self.pulls.append((partner, i, u))

    def valid(self) -> bool:
        """Whether the step q_from -> q_to keeps the conflict rule (occ_now still set)."""
        q_to, dirs, occ_now, follow = self.q_to, self.dirs, self.occ_now, self.follow
        if len(set(q_to)) != len(q_to):
            return False
        for i, v in enumerate(q_to):
            d = dirs[i]
            if d == STAY:
                continue
            j = occ_now[v]
            if j >= 0 and not follow[dirs[j]][d]:
                return False
        return True
