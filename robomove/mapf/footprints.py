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

import time
from fractions import Fraction

from robomove.mapf.graph import NODE_CHUNK, GraphTimeout, GridGraph
from robomove.mapf.octile import OCTILE, WAIT
from robomove.mapf.octile_conflict import REACH, conflict_table

__all__ = ["NEVER", "SHARED", "FootprintTable", "Move"]

Move = tuple[int, int, tuple[int, ...]]
"""A move out of a node: (direction, target node, the footprint's tiles as node ids)."""

_SPAN = 2 * REACH + 1
NEVER = 1 << 60
"""A step after every plan: the floor of a goal that can never be held."""
SHARED = -1
"""The agent of a tile parked by several agents (`FootprintTable.park`): no agent's own."""
# the first tick of the entries that close a tile (`FootprintTable.close`): no step starts there
_CLOSED_AT = -1


class FootprintTable:
    """The reserved steps on an octile graph (robomove.mapf.octile.octile_graph).

    `moves[v]` lists v's moves (the wait last) with their footprints; the side cells of a
    diagonal are nodes by construction of the graph, so tiles are node ids. `last[v]` is the
    latest step index whose footprint covers v (-1: none).
    """

    def __init__(
        self,
        graph: GridGraph,
        ratio: Fraction,
        starts: list[int],
        guard: int,
        *,
        deadline: float | None = None,
    ) -> None:
        """GraphTimeout once `deadline` has passed while the moves are listed."""
        self.nv = graph.num_nodes
        cells = _cells_of(graph)
        self.col: list[int] = [c for c, _ in cells]
        self.row: list[int] = [r for _, r in cells]
        self.moves: list[list[Move]] = _moves_of(graph, deadline)
        self.rule = conflict_table(ratio)
        # t * nv + tile -> (agent, u, d, first tick, ticks) of each reserved step there
        self.steps: dict[int, list[tuple[int, int, int, int, int]]] = {}
        # tile -> (agent, from step, whether the agent stands on that tile: the exact rule;
        # else it holds the tile for a last leg off the lattice, and every step there conflicts)
        # (`park`: the agent SHARED for a tile several agents park on, `owners` names them)
        self.parked: dict[int, tuple[int, int, bool]] = {}
        self.owners: dict[int, tuple[int, ...]] = {}
        self.last: list[int] = [-1] * self.nv
        self.guard_until: dict[int, tuple[int, int]] = {  # start tile -> (agent, until step)
            s: (k, guard) for k, s in enumerate(starts)
        }

    def blocked(self, i: int, u: int, d: int, tiles: tuple[int, ...], t: int, k: int = 1) -> bool:
        """Whether agent i's step from u in direction d over ticks t .. t + k - 1 collides with
        a reservation.

        Two steps over the same ticks move linearly over one interval: the exact rule. A wait
        against a step of other timing: the exact rule of the whole step (the robot that
        stands still is clear of the whole sweep, so of every part of it). Two moves of
        different timing: a conflict whenever their footprints share a tile (conservative).
        """
        rule, col, row, nv = self.rule, self.col, self.row, self.nv
        cu, ru = col[u], row[u]
        steps, parked, guards = self.steps, self.parked, self.guard_until
        base = d * 9
        moving = d != WAIT
        end = t + k - 1
        for tile in tiles:
            for tau in range(t, t + k):
                entries = steps.get(tau * nv + tile)
                if entries:
                    for j, uj, dj, sj, kj in entries:
                        if j == i:
                            continue
                        if moving and dj != WAIT and (sj != t or kj != k):
                            return True
                        o = ((col[uj] - cu + REACH) * _SPAN + row[uj] - ru + REACH) * 81
                        if rule[o + base + dj]:
                            return True
            o = ((col[tile] - cu + REACH) * _SPAN + row[tile] - ru + REACH) * 81 + base + WAIT
            pk = parked.get(tile)
            if pk is not None and end >= pk[1] and pk[0] != i and (rule[o] or not pk[2]):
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

    def reserve(self, i: int, path: list[int], held: tuple[int, ...] = (), k: int = 1) -> None:
        """Enter agent i's path (its node at every tick, ending on its goal for good; a move
        takes `k` ticks and shows as the start node until the tick it arrives) and the tiles
        `held` for its last leg from its arrival on; its start guard ends."""
        moving = [False] * len(path)
        for c in range(1, len(path)):
            if path[c] != path[c - 1]:  # a move that arrives at tick c, begun k ticks before
                d, tiles = self.move(i, path[c - 1], path[c])
                self._enter(i, path[c - 1], d, tiles, c - k, k)
                moving[c - k : c] = [True] * k
        for tau in range(len(path) - 1):
            if not moving[tau]:
                self._enter(i, path[tau], WAIT, (path[tau],), tau, 1)
        # off the lattice (`held`) the robot does not stand on its tile's position: no exact
        # rule there, its goal tile is held like the others
        self.park(i, path[-1], len(path) - 1, exact=not held)
        for tile in held:
            self.park(i, tile, len(path) - 1, exact=False)
        gd = self.guard_until.get(path[0])
        if gd is not None and gd[0] == i:
            del self.guard_until[path[0]]

    def park(self, i: int, tile: int, step: int, *, exact: bool) -> None:
        """Agent i holds `tile` for good from `step` on (`exact`: it stands on the tile's node,
        the exact rule of a wait applies; else every step over the tile conflicts). A tile
        already parked keeps one conservative entry: the earlier step, and the exact rule
        only when both are exact; parked by several agents it is SHARED (every agent's step
        there is judged against the entry, `parked_by` names them).

        >>> import numpy as np
        >>> from robomove.mapf.octile import octile_graph
        >>> g = octile_graph(GridGraph.from_free(np.ones((1, 3), dtype=bool)))
        >>> t = FootprintTable(g, Fraction(1), [], 0)
        >>> t.park(1, 1, 4, exact=False)  # holds tile 1 for a last leg from step 4
        >>> t.park(0, 1, 9, exact=True)  # stands on it from step 9: the earlier entry stays
        >>> t.parked[1], t.parked_by(1)
        ((-1, 4, False), (1, 0))
        >>> d, tiles = t.move(2, 0, 1)
        >>> t.blocked(2, 0, d, tiles, 3), t.blocked(2, 0, d, tiles, 5)
        (False, True)
        """
        pk = self.parked.get(tile)
        if pk is None:
            self.parked[tile] = (i, step, exact)
            return
        who = self.parked_by(tile)
        if i not in who:
            who = (*who, i)
            self.owners[tile] = who
        agent = who[0] if len(who) == 1 else SHARED
        self.parked[tile] = (agent, min(pk[1], step), pk[2] and exact)

    def parked_by(self, tile: int) -> tuple[int, ...]:
        """The agents parked on `tile` (`park`), in the order they were entered."""
        pk = self.parked.get(tile)
        if pk is None:
            return ()
        return self.owners.get(tile, (pk[0],))

    def close(self, i: int, tile: int, first: int, last: int) -> None:
        """Close `tile` to every other agent's step over ticks `first` .. `last`: the wait on
        it and every move onto, off or through it. The entry is agent i's move out of `tile`
        (direction 0, not a wait) from tick `_CLOSED_AT`, where no step starts: a move over
        the tile then differs in timing from it (a conflict when footprints share a tile),
        and a wait covers only its own node, so a wait there is at `tile` itself, which the
        exact rule never lets stand where a move starts.

        >>> import numpy as np
        >>> from robomove.mapf.octile import octile_graph
        >>> g = octile_graph(GridGraph.from_free(np.ones((2, 3), dtype=bool)))
        >>> t = FootprintTable(g, Fraction(1), [], 0)
        >>> t.close(9, 1, 2, 3)
        >>> steps = [(u, d, tiles) for u in range(t.nv) for d, _w, tiles in t.moves[u]]
        >>> over = [s for s in steps if 1 in s[2]]  # onto, off, through tile 1, or waiting on it
        >>> sorted({t.blocked(0, u, d, tiles, tau) for u, d, tiles in over for tau in (2, 3)})
        [True]
        >>> any(t.blocked(0, u, d, tiles, tau) for u, d, tiles in over for tau in (1, 4))
        False
        >>> any(t.blocked(0, u, d, tiles, 2) for u, d, tiles in steps if 1 not in tiles)
        False
        >>> t.blocked(9, 1, WAIT, (1,), 2)  # not to its own agent
        False
        """
        entry = (i, tile, 0, _CLOSED_AT, 1)
        steps, nv = self.steps, self.nv
        for tau in range(first, last + 1):
            steps.setdefault(tau * nv + tile, []).append(entry)
        if last > self.last[tile]:
            self.last[tile] = last

    def _enter(self, i: int, u: int, d: int, tiles: tuple[int, ...], t: int, k: int) -> None:
        """Enter agent i's step from u in direction d over ticks t .. t + k - 1."""
        steps, last, nv = self.steps, self.last, self.nv
        for tau in range(t, t + k):
            for tile in tiles:
                steps.setdefault(tau * nv + tile, []).append((i, u, d, t, k))
                if tau > last[tile]:
                    last[tile] = tau

    def move(self, i: int, u: int, w: int) -> tuple[int, tuple[int, ...]]:
        """The direction and footprint of agent i's move u -> w (ValueError: no move)."""
        for d, target, tiles in self.moves[u]:
            if target == w:
                return d, tiles
        raise ValueError(f"agent {i}: {u} -> {w} is no move of the octile graph")


def _cells_of(graph: GridGraph) -> list[list[int]]:
    """The graph's cells as lists, cached on the graph."""
    cells: list[list[int]] = graph.cached("cells_list", list, graph.cells.tolist)
    return cells


def _moves_of(graph: GridGraph, deadline: float | None = None) -> list[list[Move]]:
    """Each node's moves (the wait last) with their footprints, cached on the graph (tables
    only read them); GraphTimeout once `deadline` has passed while they are listed."""
    moves: list[list[Move]] = graph.cached(
        "footprint_moves", list, lambda: _list_moves(graph, deadline)
    )
    return moves


def _list_moves(graph: GridGraph, deadline: float | None) -> list[list[Move]]:
    """`_moves_of` built."""
    cells = _cells_of(graph)
    index = graph.index
    moves: list[list[Move]] = []
    for v, row in enumerate(graph.neighbors.tolist()):
        if v % NODE_CHUNK == 0 and v and deadline is not None and time.monotonic() > deadline:
            raise GraphTimeout("the octile reservation table was set up", graph.num_nodes)
        out: list[Move] = []
        c, r = cells[v]
        for d, w in enumerate(row):
            if w < 0:
                continue
            dc, dr = OCTILE[d]
            tiles = (
                (v, w) if not (dc and dr) else (v, w, int(index[r, c + dc]), int(index[r + dr, c]))
            )
            out.append((d, w, tiles))
        out.append((WAIT, v, (v,)))
        moves.append(out)
    return moves
