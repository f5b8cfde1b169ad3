"""Shortest-path distance tables on a `GridGraph`, for many goals at once.

`distance_table(graph, goals)[k, v]` is the number of moves from node v to node goals[k]
(-1 where the goal cannot be reached). All goals are searched together by one level-synchronous
breadth-first search over flattened (goal, node) indices, so numpy's per-call overhead is paid
once per BFS level rather than once per goal (docs/benchmarks.md has its speed). Searches run
along reversed moves, so the table is right on graphs whose moves are not
symmetric.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import numpy.typing as npt

from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray, node_chunks

Int32Array = npt.NDArray[np.int32]

UNREACHABLE = -1


class DistanceTimeout(Exception):
    """The deadline passed while a distance table was being computed (planners turn it into
    a "timeout" answer; a thousand goals on a large map take a second or more). Its text is
    the answer's message."""

    def __init__(self) -> None:
        super().__init__("the deadline passed while the distance tables were computed")


def reverse_neighbors(graph: GridGraph, *, deadline: float | None = None) -> IntArray:
    """``rev[v, d]`` is the node u with ``neighbors[u, d] == v`` (or -1): the move into v.
    With `deadline`, DistanceTimeout once it has passed (looked at every `NODE_CHUNK` nodes);
    only a finished table is cached."""
    key = "reverse_neighbors"
    cached = graph._cache.get(key)
    if isinstance(cached, np.ndarray):
        return cached
    nbr = graph.neighbors
    rev = np.full_like(nbr, -1)
    for part in _pieces(len(nbr), deadline):
        here = np.arange(part.start, part.stop)
        for d in range(nbr.shape[1]):
            to = nbr[part, d]
            ok = to >= 0
            rev[to[ok], d] = here[ok]
    graph._cache[key] = rev
    return rev


def _pieces(n: int, deadline: float | None) -> Iterator[slice]:
    """`node_chunks` whose GraphTimeout is this module's DistanceTimeout."""
    try:
        yield from node_chunks(n, deadline=deadline, doing="the distance tables were computed")
    except GraphTimeout:
        raise DistanceTimeout from None


def distance_table(
    graph: GridGraph, goals: IntArray, *, deadline: float | None = None
) -> Int32Array:
    """(len(goals), V) int32 distances to each goal; -1 where unreachable.

    With `deadline` (a time.monotonic() value), raises DistanceTimeout once it has passed
    (checked once the reverse moves are known and at every BFS level).
    """
    goals = np.asarray(goals, dtype=np.int64)
    n_goals, n_nodes = len(goals), graph.num_nodes
    out = np.empty((n_goals, n_nodes), dtype=np.int32)
    # goals in chunks whose table stays in cache (2M entries, 4 MB as int16), one BFS each
    chunk = max(1, min(n_goals, (1 << 21) // max(1, n_nodes)))
    moves_in = _moves_in(graph, deadline)
    if deadline is not None and time.monotonic() > deadline:
        raise DistanceTimeout
    for lo in range(0, n_goals, chunk):
        _batched_bfs(moves_in, n_nodes, goals[lo : lo + chunk], out[lo : lo + chunk], deadline)
    return out


def _moves_in(graph: GridGraph, deadline: float | None = None) -> list[IntArray]:
    """Per direction d, ``rev[:, d]`` with a missing move pointing at the sentinel node V (one
    past the last): the BFS reads it as a node that is always reached already. DistanceTimeout
    once `deadline` has passed (see `reverse_neighbors`)."""
    key = "moves_in"
    cached = graph._cache.get(key)
    if isinstance(cached, list):
        return cached
    rev = reverse_neighbors(graph, deadline=deadline)
    sentinel = graph.num_nodes
    moves = [np.empty(len(rev), dtype=rev.dtype) for _ in range(rev.shape[1])]
    for part in _pieces(len(rev), deadline):
        for d, out in enumerate(moves):
            col = rev[part, d]
            out[part] = np.where(col >= 0, col, sentinel)
    graph._cache[key] = moves
    return moves


def _batched_bfs(
    moves_in: list[IntArray],
    n_nodes: int,
    goals: IntArray,
    out: Int32Array,
    deadline: float | None = None,
) -> None:
    """Level-synchronous BFS from all `goals` at once over flattened (goal, node) indices,
    written into `out` (len(goals), V)."""
    n_goals = len(goals)
    stride = n_nodes + 1  # node V of each goal's row is the sentinel, reached from the start
    level_type = np.int16 if n_nodes < 2**15 - 1 else np.int32
    dist = np.full((n_goals, stride), UNREACHABLE, dtype=level_type)
    dist[:, n_nodes] = 0
    flat_dist = dist.reshape(-1)
    # frontier as flattened indices g * stride + v (kept as base = g * stride and v); one
    # pass per direction keeps it duplicate-free (within a direction the map v -> rev[v, d] is
    # injective, and later directions see the distances that earlier ones just wrote).
    frontier_base = np.arange(n_goals, dtype=np.int64) * stride
    frontier_v = goals.astype(np.int64)
    flat_dist[frontier_base + frontier_v] = 0
    level = 0
    while len(frontier_v):
        if deadline is not None and time.monotonic() > deadline:
            raise DistanceTimeout
        level += 1
        new_base: list[IntArray] = []
        new_v: list[IntArray] = []
        for rev_d in moves_in:
            nv = rev_d[frontier_v]
            flat = frontier_base + nv
            fresh = flat_dist[flat] == UNREACHABLE
            flat_dist[flat[fresh]] = level
            new_base.append(frontier_base[fresh])
            new_v.append(nv[fresh])
        frontier_base = np.concatenate(new_base)
        frontier_v = np.concatenate(new_v)
    out[:] = dist[:, :n_nodes]


def path_visits(graph: GridGraph, starts: IntArray, dist: Int32Array) -> IntArray:
    """(V,) how many of the robots' greedy shortest paths pass each node (start and goal
    included): robot k walks from ``starts[k]`` down row k of the distance table `dist`,
    always to its first neighbour one step nearer (all robots stepped together with numpy).
    Robots whose goal is unreachable (distance -1) count only their start."""
    n = len(starts)
    nbr = graph.neighbors
    agents = np.arange(n)
    cur = np.asarray(starts, dtype=np.int64).copy()
    d = dist[agents, cur].astype(np.int64)
    through = np.zeros(graph.num_nodes, dtype=np.int64)
    np.add.at(through, cur, 1)
    while True:
        moving = np.nonzero(d > 0)[0]
        if len(moving) == 0:
            return through
        cand = nbr[cur[moving]]  # (m, 4)
        cd = np.where(cand >= 0, dist[moving[:, None], np.maximum(cand, 0)], -1)
        pick = np.argmax(cd == (d[moving] - 1)[:, None], axis=1)
        cur[moving] = cand[np.arange(len(moving)), pick]
        d[moving] -= 1
        np.add.at(through, cur[moving], 1)


def distances_from(graph: GridGraph, goal: int) -> Int32Array:
    """(V,) int32 distances from every node to `goal` (-1 where unreachable)."""
    table = distance_table(graph, np.array([goal], dtype=np.int64))
    row: Int32Array = table[0]
    return row


def lower_bound(
    graph: GridGraph, starts: IntArray, goals: IntArray, *, deadline: float | None = None
) -> int:
    """Sum of single-agent shortest path lengths (the usual sum-of-costs lower bound);
    -1 when some goal is unreachable from its start. DistanceTimeout after `deadline` (see
    distance_table)."""
    table = distance_table(graph, goals, deadline=deadline)
    d = table[np.arange(len(starts)), np.asarray(starts, dtype=np.int64)]
    if np.any(d < 0):
        return -1
    return int(d.sum())
