"""Space-time A* for one robot on the 8-connected lattice around a `FootprintTable`.

A state is (node, tick); a move takes the robot's `ticks` (one, when all robots share one
speed), a wait one tick, so a state's cost is its tick and the first path found to a state is as
short as any (states are closed when generated). The heuristic is the robot's 8-connected
distance to its goal; the key is max(tick + h, floor) with ties by h, where floor is the
earliest tick from which the robot may stay at its goal for good (`FootprintTable.floor`), a
bound on any arrival. The search ends at the goal at a tick at or after the floor; `budget` caps
the expansions (then None), and a shared `Work` the expansions of every search it is passed to.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

from robomove.mapf.footprints import NEVER, FootprintTable

__all__ = ["SearchTimeout", "Work", "octile_path"]

_CHECK_EVERY = 512  # expansions between looks at the clock


class SearchTimeout(Exception):
    """The deadline passed during a search."""


@dataclass
class Work:
    """The expansions left to the searches that share it: a count, so that where it ends the
    work is the same on any machine.

    >>> w = Work(5)
    >>> w.take(3), w.left, w.take(4), w.left
    (True, 2, False, 0)
    """

    left: int

    def take(self, spent: int) -> bool:
        """Takes `spent` expansions; False when that was more than was left (then none is)."""
        self.left -= spent
        if self.left >= 0:
            return True
        self.left = 0
        return False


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
    ticks: int = 1,
    work: Work | None = None,
    start_tick: int = 0,
) -> list[int] | None:
    """Agent's path (its node at every tick, ending at its goal for good, where it then holds
    the tiles `held` too) around `table`'s reservations, or None when the budget runs out
    first. Each move takes `ticks` ticks (a wait one) and shows as its start node until the
    tick it arrives; `h` is then in ticks too. With `held` tiles the robot never waits on its
    goal before it holds them: it arrives there for good by a move (or starts there), so the
    last leg, taken once it is on its goal, starts no earlier than the hold. `work`, when
    given, also caps the expansions and is charged with them. The robot stands at `start` at
    tick `start_tick` (0 unless the path before it is already fixed); the path returned
    begins there, at that tick."""
    if work is not None:
        budget = min(budget, work.left)
    path, spent = _search(table, agent, start, goal, h, budget, deadline, held, ticks, start_tick)
    if work is not None and not work.take(spent):
        return None
    return path


def _search(
    table: FootprintTable,
    agent: int,
    start: int,
    goal: int,
    h: list[int],
    budget: int,
    deadline: float,
    held: tuple[int, ...],
    ticks: int,
    start_tick: int = 0,
) -> tuple[list[int] | None, int]:
    """`octile_path`'s search: the path (None when none was found within `budget`) and the
    states it expanded."""
    floor = table.floor(agent, goal, held)
    if h[start] < 0 or floor >= NEVER:
        return None, 0
    nv = table.nv
    moves, blocked = table.moves, table.blocked
    t0 = start_tick
    seen: set[int] = {t0 * nv + start}
    parent: dict[int, int] = {}
    heap: list[tuple[int, int, int, int]] = [(max(t0 + h[start], floor), h[start], t0, start)]
    push, pop = heapq.heappush, heapq.heappop
    expansions = 0
    while heap:
        _f, _h, t, v = pop(heap)
        if v == goal and t >= floor:
            return _unfold(parent, t * nv + v, nv), expansions
        expansions += 1
        if expansions > budget:
            return None, expansions
        if expansions % _CHECK_EVERY == 0 and time.monotonic() > deadline:
            raise SearchTimeout
        here = t * nv + v
        for d, w, tiles in moves[v]:
            if w == v == goal and held:
                continue  # a robot with a last leg does not wait on its goal before holding
            hw = h[w]
            span = 1 if w == v else ticks
            nt = t + span
            key = nt * nv + w
            if hw < 0 or key in seen or blocked(agent, v, d, tiles, t, span):
                continue
            seen.add(key)
            parent[key] = here
            f = nt + hw
            push(heap, (f if f > floor else floor, hw, nt, w))
    return None, expansions


def _unfold(parent: dict[int, int], key: int, nv: int) -> list[int]:
    """The nodes, tick by tick, of the path that ends in state `key` (a move shows as its
    start node until the tick it arrives)."""
    chain = [key]
    while chain[-1] in parent:
        chain.append(parent[chain[-1]])
    chain.reverse()
    out: list[int] = []
    for a, b in itertools.pairwise(chain):
        out.extend([a % nv] * (b // nv - a // nv))
    out.append(chain[-1] % nv)
    return out
