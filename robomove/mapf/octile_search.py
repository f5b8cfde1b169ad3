"""Space-time A* for one robot on the 8-connected lattice around a `FootprintTable`.

A state is (node, step); every move, the wait included, takes one step, so a state's cost is
its step and the first path found to a state is as short as any (states are closed when
generated). The heuristic is the robot's 8-connected distance to its goal; the key is
max(step + h, floor) with ties by h, where floor is the earliest step from which the robot may
stay at its goal for good (`FootprintTable.floor`), a bound on any arrival. The search ends at
the goal at a step at or after the floor; `budget` caps the expansions (then None).
"""

from __future__ import annotations

import heapq
import time

from robomove.mapf.footprints import NEVER, FootprintTable

__all__ = ["SearchTimeout", "octile_path"]

_CHECK_EVERY = 512  # expansions between looks at the clock


class SearchTimeout(Exception):
    """The deadline passed during a search."""


def octile_path(
    table: FootprintTable,
    agent: int,
    start: int,
    goal: int,
    h: list[int],
    *,
    budget: int,
    deadline: float,
    held: tuple[int, ...] = (),
) -> list[int] | None:
    """Agent's path (one node per step, ending at its goal for good, where it then holds the
    tiles `held` too) around `table`'s reservations, or None when the budget runs out first."""
    floor = table.floor(agent, goal, held)
    if h[start] < 0 or floor >= NEVER:
        return None
    nv = table.nv
    moves, blocked = table.moves, table.blocked
    seen: set[int] = {start}
    parent: dict[int, int] = {}
    heap: list[tuple[int, int, int, int]] = [(max(h[start], floor), h[start], 0, start)]
    push, pop = heapq.heappush, heapq.heappop
    expansions = 0
    while heap:
        _f, _h, t, v = pop(heap)
        if v == goal and t >= floor:
            return _unfold(parent, t * nv + v, nv)
        expansions += 1
        if expansions > budget:
            return None
        if expansions % _CHECK_EVERY == 0 and time.monotonic() > deadline:
            raise SearchTimeout
        nt = t + 1
        here = t * nv + v
        for d, w, tiles in moves[v]:
            hw = h[w]
            key = nt * nv + w
            if hw < 0 or key in seen or blocked(agent, v, d, tiles, t):
                continue
            seen.add(key)
            parent[key] = here
            f = nt + hw
            push(heap, (f if f > floor else floor, hw, nt, w))
    return None


def _unfold(parent: dict[int, int], key: int, nv: int) -> list[int]:
    """The nodes, step by step, of the path that ends in state `key`."""
    out = [key % nv]
    while key in parent:
        key = parent[key]
        out.append(key % nv)
    out.reverse()
    return out
