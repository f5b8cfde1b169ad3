"""LaCAM3's swap test (Okumura, AAMAS 2024): when two agents meet head-on in a corridor,
pushing the other back is hopeless; the agent retreats instead and pulls the other behind it.
"""

from __future__ import annotations

import numpy as np

from robomove.mapf.graph import node_chunks
from robomove.mapf.instance import Instance


class SwapTest:
    """The corridor tests of PIBT's swap, over the occupancy `occ_now` (node -> agent or -1)
    that the generator keeps for the current configuration; GraphTimeout once the instance's
    deadline has passed while its per-node tables are built."""

    def __init__(self, inst: Instance, occ_now: list[int]) -> None:
        graph = inst.graph
        # each agent's distance table as a memoryview: its items index as Python ints, fast
        self.dist_rows: list[memoryview] = [
            np.ascontiguousarray(inst.dist[i]).data for i in range(inst.n)
        ]
        self.goal_list = inst.goal_list
        self.nbr = inst.nbr
        self.occ_now = occ_now
        nbr = graph.neighbors
        deg_arr = np.append((nbr >= 0).sum(axis=1), 0)  # index -1 (no neighbour) reads the 0
        self.degree: list[int] = deg_arr[:-1].tolist()
        # nodes with three neighbours that are no dead ends: a corridor test always finds a
        # branch there, whatever the occupancy
        self.branchy: list[bool] = []
        self.adj: list[list[int]] = []
        self.near_dead_end: list[bool] = []
        doing = "the swap test's corridor tables were built"
        for part in node_chunks(inst.n_nodes, deadline=inst.deadline, doing=doing):
            around = deg_arr[nbr[part]]
            self.branchy.extend(((around >= 2).sum(axis=1) >= 3).tolist())
            self.adj.extend([w for w in row[:4] if w >= 0] for row in inst.nbr[part])
            dead = (around == 1) & (nbr[part] >= 0)
            self.near_dead_end.extend(dead.any(axis=1).tolist())

    def partner(self, i: int, u: int, best: int, dirs: list[int]) -> int:
        """The agent that i (at u, whose best next node is `best`) should swap with by
        retreating and pulling it, or -1. `dirs[j] < 0`: j has not moved yet this step."""
        occ_now = self.occ_now
        j = occ_now[best]
        if (
            j >= 0
            and j != i
            and dirs[j] < 0
            and self.required(i, j, u, best)
            and self.possible(best, u)
        ):
            return j
        if best != u:
            for w in self.adj[u]:
                if w == best:
                    continue
                k = occ_now[w]
                if k >= 0 and self.required(k, i, u, best) and self.possible(best, u):
                    return k
        return -1

    def _others(self, v: int, came: int) -> tuple[int, int]:
        """Neighbours of v other than `came` and than dead ends where an agent rests at its
        goal: how many, and (when that is one) which."""
        ws = self.adj[v]
        if not self.near_dead_end[v]:
            count = len(ws) - (came in ws)
            if count != 1:
                return count, -1
            return 1, ws[0] if ws[0] != came else ws[1]
        count = 0
        last = -1
        occ_now, deg, goal_list = self.occ_now, self.degree, self.goal_list
        for w in ws:
            if w == came:
                continue
            a = occ_now[w]
            if deg[w] == 1 and a >= 0 and goal_list[a] == w:
                continue
            count += 1
            last = w
        return count, last

    def required(self, pusher: int, puller: int, v_pusher: int, v_puller: int) -> bool:
        """Whether pushing the puller back is hopeless: behind it a corridor without branches
        runs the way the pusher must go."""
        dp = self.dist_rows[pusher]
        branchy = self.branchy
        while dp[v_puller] < dp[v_pusher]:
            if branchy[v_puller]:
                return False
            count, nxt = self._others(v_puller, v_pusher)
            if count >= 2:
                return False
            if count == 0:
                break
            v_pusher, v_puller = v_puller, nxt
        dq = self.dist_rows[puller]
        return bool(
            dq[v_pusher] < dq[v_puller] and (dp[v_pusher] == 0 or dp[v_puller] < dp[v_pusher])
        )

    def possible(self, v_pusher: int, v_puller: int) -> bool:
        """Whether retreating from v_pusher through v_puller reaches a branch."""
        origin = v_pusher
        branchy = self.branchy
        while v_puller != origin:
            if branchy[v_puller]:
                return True
            count, nxt = self._others(v_puller, v_pusher)
            if count >= 2:
                return True
            if count == 0:
                return False
            v_pusher, v_puller = v_puller, nxt
        return False
