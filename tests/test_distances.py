"""Batched BFS distance tables against a plain per-goal BFS."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.mapf.distances import distance_table, distances_from, lower_bound, reverse_neighbors
from robomove.mapf.graph import E, GridGraph


def plain_bfs(g: GridGraph, goal: int) -> list[int]:
    """Distances to `goal` by a textbook BFS over reversed moves."""
    dist = [-1] * g.num_nodes
    dist[goal] = 0
    preds: list[list[int]] = [[] for _ in range(g.num_nodes)]
    for u, row in enumerate(g.neighbors.tolist()):
        for v in row:
            if v >= 0:
                preds[v].append(u)
    queue = deque([goal])
    while queue:
        v = queue.popleft()
        for u in preds[v]:
            if dist[u] < 0:
                dist[u] = dist[v] + 1
                queue.append(u)
    return dist


@st.composite
def graphs(draw: st.DrawFn) -> GridGraph:
    rows = draw(st.integers(1, 7))
    cols = draw(st.integers(1, 7))
    cells = rows * cols
    free = np.array(draw(st.lists(st.booleans(), min_size=cells, max_size=cells)))
    free = free.reshape(rows, cols)
    free[0, 0] = True
    blocked = np.array(
        draw(st.lists(st.booleans(), min_size=cells * 4, max_size=cells * 4))
    ).reshape(rows, cols, 4)
    # thin one-way walls make the graph asymmetric, which the reversed search must handle
    return GridGraph.from_free(free, blocked_moves=blocked & draw(st.booleans()))


@pytest.mark.slow
@settings(max_examples=150)
@given(graphs(), st.data())
def test_table_matches_plain_bfs(g: GridGraph, data: st.DataObject) -> None:
    goals = data.draw(st.lists(st.integers(0, g.num_nodes - 1), min_size=1, max_size=5))
    table = distance_table(g, np.array(goals))
    assert table.dtype == np.int32
    assert table.shape == (len(goals), g.num_nodes)
    for k, goal in enumerate(goals):
        assert table[k].tolist() == plain_bfs(g, goal)


def test_unreachable_and_lower_bound() -> None:
    free = np.array([[True, False, True]])
    g = GridGraph.from_free(free)
    assert distances_from(g, 0).tolist() == [0, -1]
    assert lower_bound(g, np.array([0]), np.array([1])) == -1
    g2 = GridGraph.from_free(np.ones((2, 3), dtype=bool))
    assert lower_bound(g2, np.array([0, 5]), np.array([5, 0])) == 6
    assert distance_table(g2, np.array([], dtype=np.int64)).shape == (0, 6)


def test_reverse_neighbors_one_way() -> None:
    blocked = np.zeros((1, 2, 4), dtype=bool)
    blocked[0, 0, E] = True  # 0 -> 1 blocked, 1 -> 0 open
    g = GridGraph.from_free(np.ones((1, 2), dtype=bool), blocked_moves=blocked)
    rev = reverse_neighbors(g)
    assert rev[1, E] == -1
    assert distances_from(g, 1).tolist() == [-1, 0]
    assert distances_from(g, 0).tolist() == [0, 1]


def test_a_passed_deadline_stops_the_table() -> None:
    import time

    import pytest

    from robomove.mapf.distances import DistanceTimeout

    graph = GridGraph.from_free(np.ones((30, 30), dtype=bool))
    goals = np.arange(0, 900, 7, dtype=np.int64)
    with pytest.raises(DistanceTimeout):
        distance_table(graph, goals, deadline=time.monotonic() - 1.0)
    table = distance_table(graph, goals, deadline=time.monotonic() + 60.0)
    assert np.array_equal(table, distance_table(graph, goals))
