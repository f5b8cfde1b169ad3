"""The reservation table of the 8-connected lattice: which robot's step covers which tile, when.

Every step of a reserved path (robomove.mapf.octile_conflict: a wait, a straight move or a
diagonal) is entered under each tile of its footprint at its step index; a robot that has
arrived parks on its goal tile for good (`parked`); a robot whose goal is off the lattice also
holds, from its arrival on, every tile that its last leg and its goal square reach. Robots not
planned yet stand on their starts for the first `guard` steps (`guard_until`), so that the
robots planned before them do not run them over before they can step aside. A candidate step
conflicts (`blocked`) when some entry under a tile of its footprint fails the exact rule of
robomove.mapf.octile_conflict (the footprint is the broad phase, the table the narrow one).
"""

from __future__ import annotations

from fractions import Fraction

from robomove.mapf.graph import GridGraph
from robomove.mapf.octile import OCTILE, WAIT
from robomove.mapf.octile_conflict import REACH, conflict_table

__all__ = ["NEVER", "FootprintTable", "Move"]

Move = tuple[int, int, tuple[int, ...]]
"""A move out of a node: (direction, target node, the footprint's tiles as node ids)."""

_SPAN = 2 * REACH + 1
NEVER = 1 << 60
"""A step after every plan: the floor of a goal that can never be held."""


class FootprintTable:
    """The reserved steps on an octile graph (robomove.mapf.octile.octile_graph).

    `moves[v]` lists v's moves (the wait last) with their footprints; the side cells of a
    diagonal are nodes by construction of the graph, so tiles are node ids. `last[v]` is the
    latest step index whose footprint covers v (-1: none).
    """

    def __init__(self, graph: GridGraph, ratio: Fraction, starts: list[int], guard: int) -> None:
        self.nv = graph.num_nodes
        cells = graph.cells.tolist()
        self.col: list[int] = [c for c, _ in cells]
        self.row: list[int] = [r for _, r in cells]
        index = graph.index
        nbr = graph.neighbors.tolist()
        self.moves: list[list[Move]] = []
        for v, row in enumerate(nbr):
            out: list[Move] = []
            c, r = cells[v]
            for d, w in enumerate(row):
                if w < 0:
                    continue
                dc, dr = OCTILE[d]
                tiles = (
                    (v, w)
                    if not (dc and dr)
                    else (v, w, int(index[r, c + dc]), int(index[r + dr, c]))
                )
                out.append((d, w, tiles))
            out.append((WAIT, v, (v,)))
            self.moves.append(out)
        self.rule = conflict_table(ratio)
        self.steps: dict[int, list[tuple[int, int, int]]] = {}  # t * nv + tile -> (agent, u, d)
        # tile -> (agent, from step, whether the agent stands on that tile: the exact rule;
        # else it holds the tile for a last leg off the lattice, and every step there conflicts)
        self.parked: dict[int, tuple[int, int, bool]] = {}
        self.last: list[int] = [-1] * self.nv
        self.guard_until: dict[int, tuple[int, int]] = {  # start tile -> (agent, until step)
            s: (k, guard) for k, s in enumerate(starts)
        }

    def blocked(self, i: int, u: int, d: int, tiles: tuple[int, ...], t: int) -> bool:
        """Whether agent i's step from u in direction d at step t collides with a reservation."""
        rule, col, row, nv = self.rule, self.col, self.row, self.nv
        cu, ru = col[u], row[u]
        steps, parked, guards = self.steps, self.parked, self.guard_until
        base = d * 9
        for tile in tiles:
            entries = steps.get(t * nv + tile)
            if entries:
                for j, uj, dj in entries:
                    o = ((col[uj] - cu + REACH) * _SPAN + row[uj] - ru + REACH) * 81
                    if j != i and rule[o + base + dj]:
                        return True
            o = ((col[tile] - cu + REACH) * _SPAN + row[tile] - ru + REACH) * 81 + base + WAIT
            pk = parked.get(tile)
            if pk is not None and t >= pk[1] and pk[0] != i and (rule[o] or not pk[2]):
                return True
            gd = guards.get(tile)
            if gd is not None and t < gd[1] and gd[0] != i and rule[o]:
                return True
        return False

    def floor(self, i: int, goal: int, held: tuple[int, ...] = ()) -> int:
        """The earliest step from which agent i may stay at `goal` (and hold the tiles
        `held`) for good: after every reserved step that covers one of them, and after the
        guard of a robot not planned yet there; `NEVER` when another robot holds one."""
        out = 0
        for tile in (goal, *held):
            pk = self.parked.get(tile)
            if pk is not None and pk[0] != i:
                return NEVER
            gd = self.guard_until.get(tile)
            guard = gd[1] if gd is not None and gd[0] != i else 0
            out = max(out, self.last[tile] + 1, guard)
        return out

    def reserve(self, i: int, path: list[int], held: tuple[int, ...] = ()) -> None:
        """Enter agent i's path (one node per step, ending on its goal for good) and the tiles
        `held` for its last leg from its arrival on; its start guard ends."""
        steps, last, nv = self.steps, self.last, self.nv
        for t in range(len(path) - 1):
            u, w = path[t], path[t + 1]
            d, tiles = self.move(i, u, w)
            for tile in tiles:
                steps.setdefault(t * nv + tile, []).append((i, u, d))
                if t > last[tile]:
                    last[tile] = t
        self.parked[path[-1]] = (i, len(path) - 1, True)
        for tile in held:
            if tile != path[-1]:
                self.parked[tile] = (i, len(path) - 1, False)
        gd = self.guard_until.get(path[0])
        if gd is not None and gd[0] == i:
            del self.guard_until[path[0]]

    def move(self, i: int, u: int, w: int) -> tuple[int, tuple[int, ...]]:
        """The direction and footprint of agent i's move u -> w (ValueError: no move)."""
        for d, target, tiles in self.moves[u]:
            if target == w:
                return d, tiles
        raise ValueError(f"agent {i}: {u} -> {w} is no move of the octile graph")
