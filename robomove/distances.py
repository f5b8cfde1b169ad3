"""Shortest-path distance tables on a `GridGraph`, for many goals at once.

`distance_table(graph, goals)[k, v]` is the number of moves from node v to node goals[k]
(-1 where the goal cannot be reached). All goals are searched together by one level-synchronous
breadth-first search over flattened (goal, node) indices, so numpy's per-call overhead is paid
once per BFS level rather than once per goal: on den520d (28 178 nodes), 1000 goals take about a
second. Searches run along reversed moves, so the table is right on graphs whose moves are not
symmetric.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robomove.graph import GridGraph, IntArray

Int32Array = npt.NDArray[np.int32]

UNREACHABLE = -1


def reverse_neighbors(graph: GridGraph) -> IntArray:
    """``rev[v, d]`` is the node u with ``neighbors[u, d] == v`` (or -1): the move into v."""
    key = "reverse_neighbors"
    cached = graph._cache.get(key)
    if isinstance(cached, np.ndarray):
        return cached
    nbr = graph.neighbors
    rev = np.full_like(nbr, -1)
    for d in range(nbr.shape[1]):
        src = np.nonzero(nbr[:, d] >= 0)[0]
        rev[nbr[src, d], d] = src
    graph._cache[key] = rev
    return rev


def distance_table(graph: GridGraph, goals: IntArray) -> Int32Array:
    """(len(goals), V) int32 distances to each goal; -1 where unreachable."""
    goals = np.asarray(goals, dtype=np.int64)
    n_goals, n_nodes = len(goals), graph.num_nodes
    dist = np.full(n_goals * n_nodes, UNREACHABLE, dtype=np.int32)
    if n_goals == 0:
        return dist.reshape(0, n_nodes)
    rev = reverse_neighbors(graph)
    # frontier as flattened indices g * V + v; one pass per direction keeps it duplicate-free
    # (within a direction the map v -> rev[v, d] is injective, and later directions see the
    # distances that earlier ones just wrote).
    frontier_g = np.arange(n_goals, dtype=np.int64)
    frontier_v = goals.copy()
    dist[frontier_g * n_nodes + frontier_v] = 0
    level = 0
    while len(frontier_v):
        level += 1
        new_g: list[IntArray] = []
        new_v: list[IntArray] = []
        for d in range(rev.shape[1]):
            nv = rev[frontier_v, d]
            ok = nv >= 0
            ng = frontier_g[ok]
            nv = nv[ok]
            flat = ng * n_nodes + nv
            fresh = dist[flat] == UNREACHABLE
            flat = flat[fresh]
            dist[flat] = level
            new_g.append(ng[fresh])
            new_v.append(nv[fresh])
        frontier_g = np.concatenate(new_g)
        frontier_v = np.concatenate(new_v)
    return dist.reshape(n_goals, n_nodes)


def distances_from(graph: GridGraph, goal: int) -> Int32Array:
    """(V,) int32 distances from every node to `goal` (-1 where unreachable)."""
    table = distance_table(graph, np.array([goal], dtype=np.int64))
    row: Int32Array = table[0]
    return row


def lower_bound(graph: GridGraph, starts: IntArray, goals: IntArray) -> int:
    """Sum of single-agent shortest path lengths (the usual sum-of-costs lower bound);
    -1 when some goal is unreachable from its start."""
    table = distance_table(graph, goals)
    d = table[np.arange(len(starts)), np.asarray(starts, dtype=np.int64)]
    if np.any(d < 0):
        return -1
    return int(d.sum())
