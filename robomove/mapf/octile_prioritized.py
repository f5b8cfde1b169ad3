"""Prioritized planning on the 8-connected lattice: robots one after another, each by
space-time A* (robomove.mapf.octile_search) around the footprints of those before it
(robomove.mapf.footprints), under the exact step rule of robomove.mapf.octile_conflict.

The order is the robots' own priorities first (higher first), then the shortest trips first
(robomove.mapf.orders.shortest_first on the 8-connected distances). A robot parks on its goal
for good once no robot before it passes there any more (with the tiles of its last leg, when
its goal is off the lattice). When a robot finds no path within its
search budget the attempt ends; the next attempt plans it first among the robots of its own
priority, so priorities are always honoured. After `attempts` attempts, or at the deadline,
the answer is "incomplete" or "timeout" with no plan: the caller has a complete fallback.
All the searches of all attempts share one count of expansions (`OctileOptions.work`), so the
attempt ends at the same point on any machine; the deadline is only the run's time limit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import numpy.typing as npt

from robomove.mapf.footprints import FootprintTable
from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray, MapfResult
from robomove.mapf.octile_search import SearchTimeout, Work, octile_path
from robomove.mapf.orders import shortest_first

__all__ = ["OctileOptions", "solve_octile_prioritized"]


@dataclass(frozen=True)
class OctileOptions:
    """`solve_octile_prioritized`'s choices; the defaults are the planner's."""

    attempts: int = 3  # orders tried before giving up
    guard: int = 3  # steps for which the starts of robots not planned yet stay closed
    effort: int = 16  # each search expands at most effort * nodes + 2000 states
    work: int = 60  # all searches expand at most work * (the agents' summed distances + 10 n)


def solve_octile_prioritized(
    graph: GridGraph,
    starts: IntArray | Sequence[int],
    goals: IntArray | Sequence[int],
    *,
    ratio: Fraction,
    deadline: float,
    distances: npt.NDArray[np.int32],
    priorities: Sequence[int] | None = None,
    held: Sequence[tuple[int, ...]] | None = None,
    ticks: Sequence[int] | None = None,
    options: OctileOptions | None = None,
) -> MapfResult:
    """Plan the agents on the octile `graph` (robomove.mapf.octile.octile_graph) in priority
    order (module docstring); `ratio` is robot size / pitch and `distances` the 8-connected
    ``distance_table(graph, goals)``. ``held[i]``, when given and not empty, are the tiles
    agent i holds from its arrival on, its goal's among them (for a last leg off the lattice).
    ``ticks[i]``, when given, is how many ticks a move of agent i takes (a wait takes one):
    the plan's rows are then ticks, and a move shows as its start node until the tick it
    arrives.

    Status "solved" with every path ((T+1, n) node ids, the last row the goals), else
    "incomplete" (``failed`` names the agent that found no path in the last attempt),
    "infeasible" (some goal unreachable even alone) or "timeout", each without paths.
    """
    opts = OctileOptions() if options is None else options
    s_list = [int(v) for v in np.asarray(starts).reshape(-1)]
    g_list = [int(v) for v in np.asarray(goals).reshape(-1)]
    n = len(s_list)
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64))
    d0 = distances[np.arange(n), np.asarray(s_list, dtype=np.int64)]
    if np.any(d0 < 0):
        bad = tuple(int(a) for a in np.nonzero(d0 < 0)[0])
        return MapfResult("infeasible", None, failed=bad, message="goal unreachable")
    prio = [0] * n if priorities is None else [int(p) for p in priorities]
    order = shortest_first(np.asarray(s_list, dtype=np.int64), distances, prio)
    span = [1] * n if ticks is None else [max(1, int(k)) for k in ticks]
    h_rows = [(distances[k] * span[k]).tolist() for k in range(n)]
    holds: list[tuple[int, ...]] = (
        [()] * n if held is None else [tuple(int(v) for v in x) for x in held]
    )
    budget = opts.effort * graph.num_nodes + 2000
    work = Work(opts.work * (int(np.sum(d0 * np.asarray(span))) + 10 * n))
    failed = -1
    for _ in range(max(1, opts.attempts)):
        try:
            table = FootprintTable(graph, ratio, s_list, opts.guard * max(span), deadline=deadline)
        except GraphTimeout as exc:
            return MapfResult("timeout", None, message=str(exc))
        paths: dict[int, list[int]] = {}
        failed = -1
        try:
            for i in order:
                path = octile_path(
                    table,
                    i,
                    s_list[i],
                    g_list[i],
                    h_rows[i],
                    budget=budget,
                    deadline=deadline,
                    held=holds[i],
                    ticks=span[i],
                    work=work,
                )
                if path is None:
                    failed = i
                    break
                table.reserve(i, path, holds[i], span[i])
                paths[i] = path
        except SearchTimeout:
            return MapfResult("timeout", None, message="time limit reached during octile planning")
        if failed < 0:
            return MapfResult("solved", _array(paths, n))
        if work.left <= 0 or time.monotonic() > deadline:
            break
        # the failed robot goes first among those of its own priority
        rest = [a for a in order if a != failed]
        order = sorted([failed, *rest], key=lambda a: -prio[a])
    return MapfResult(
        "incomplete", None, failed=(failed,), message=f"could not plan agent {failed}"
    )


def _array(paths: dict[int, list[int]], n: int) -> IntArray:
    """(T+1, n) node ids, each path held at its last node to the end."""
    horizon = max(len(p) for p in paths.values())
    out = np.empty((horizon, n), dtype=np.int64)
    for k in range(n):
        p = paths[k]
        out[: len(p), k] = p
        out[len(p) :, k] = p[-1]
    return out
