"""The reservation table of decoupled planning: where the robots planned so far are, when.

A robot's reserved path holds it at each node from step to step, and at its last node (its
goal) for good from its arrival on: it parks there. Robots not planned yet are assumed to stay
at their starts. `busy[v]` lists the steps at which some robot is at v, sorted: the safe
intervals of v (robomove.mapf.sipp) are the gaps between them, cut off where a robot parks.
"""

from __future__ import annotations

import bisect

from robomove.mapf.conflict import follow_table
from robomove.mapf.graph import GridGraph, node_chunks

INF = 1 << 60  # a step after every plan: "never"


class ReservationTable:
    """The robots' reserved paths, plus the graph as Python lists for the searches.

    `occ[t * V + v]` is the robot at v at step t; `parked_from[v]` the step from which a robot
    parks at v (INF: none); `pending` the starts of the robots not planned yet; `expanded`
    counts the search states expanded in this table (a measure of effort); ``key[v]`` is
    ``row * (cols + 1) + col``, so that ``key[w] - key[v]`` names the direction of a move
    (`move_direction`); `follow` is the conflict rule's `follow_table` for the graph's rule."""

    def __init__(
        self,
        graph: GridGraph,
        starts: list[int],
        static: set[int],
        *,
        deadline: float | None = None,
    ) -> None:
        """With `deadline` (a time.monotonic() value), GraphTimeout once it has passed while the
        per-node lists are built (looked at every `NODE_CHUNK` nodes)."""
        self.nv = graph.num_nodes
        cols = graph.shape[1] + 1
        self.nbr: list[list[int]] = []
        self.key: list[int] = []
        self.busy: list[list[int]] = []
        doing = "the reservation table was set up"
        for part in node_chunks(self.nv, deadline=deadline, doing=doing):
            self.nbr.extend([w for w in row if w >= 0] for row in graph.neighbors[part].tolist())
            self.key.extend([r * cols + c for c, r in graph.cells[part].tolist()])
            self.busy.extend([] for _ in range(part.stop - part.start))
        # direction of a move by its key difference (E, W, S, N, and 0 for a wait: STAY)
        self.direction: dict[int, int] = {1: 0, -1: 1, cols: 2, -cols: 3, 0: 4}
        self.right_angle_follow = bool(graph.right_angle_follow)
        self.follow = follow_table(right_angle_follow=self.right_angle_follow)
        self.occ: dict[int, int] = {}
        self.paths: dict[int, list[int]] = {}
        self.parked_from: list[int] = [INF] * self.nv
        self.pending: set[int] = set(starts)
        self.expanded = 0
        self.weight = 1.0  # the heuristic's weight in the robots' searches (prioritized's)
        for k, s in enumerate(starts):
            self.busy[s].append(0)
            self.occ[s] = k  # t = 0: everyone is at its start
            self.paths[k] = [s]  # until planned: assumed to stay
            if k in static:
                self.parked_from[s] = 0

    def move_direction(self, u: int, v: int) -> int:
        """The direction of the move u -> v between neighbours (STAY when u == v)."""
        return self.direction[self.key[v] - self.key[u]]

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
        self.parked_from[path[-1]] = INF
        self.paths[i] = [path[0]]
        self.pending.add(path[0])
        return path

    def goal_floor(self, i: int, goal: int) -> int:
        """The earliest step agent i can park at `goal`: one after the last other robot there
        (0 when there is none)."""
        times = self.busy[goal]
        last = times[-1] if times else -1
        return last + 1 if last >= 0 and self.occ.get(last * self.nv + goal, i) != i else 0
