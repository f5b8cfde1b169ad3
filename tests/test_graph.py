"""The grid graph, the conflict rules and the vectorised plan checker."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.mapf.conflict import fast_plan_violations, plan_violations, step_violations
from robomove.mapf.graph import E, GridGraph, N, S, W, move_direction


def line_graph(length: int) -> GridGraph:
    return GridGraph.from_free(np.ones((1, length), dtype=bool))


def test_from_free_neighbours() -> None:
    free = np.array([[True, True], [True, False]])
    g = GridGraph.from_free(free)
    assert g.num_nodes == 3
    a, b, c = int(g.index[0, 0]), int(g.index[0, 1]), int(g.index[1, 0])
    assert g.neighbors[a].tolist() == [b, -1, c, -1]
    assert move_direction(g, a, b) == E
    assert move_direction(g, b, a) == W
    assert move_direction(g, a, c) == S
    assert move_direction(g, c, a) == N
    assert move_direction(g, b, c) == -1


def test_blocked_moves() -> None:
    blocked = np.zeros((1, 2, 4), dtype=bool)
    blocked[0, 0, E] = True
    g = GridGraph.from_free(np.ones((1, 2), dtype=bool), blocked_moves=blocked)
    assert g.neighbors[0, E] == -1
    assert g.neighbors[1, W] == 0


def test_step_rules() -> None:
    g = GridGraph.from_free(np.ones((3, 3), dtype=bool))
    ix = g.index
    # a train moving east is fine
    assert step_violations(g, np.array([ix[0, 0], ix[0, 1]]), np.array([ix[0, 1], ix[0, 2]])) == []
    # following at a right angle is not, unless right_angle_follow
    prev = np.array([ix[0, 0], ix[0, 1]])
    nxt = np.array([ix[0, 1], ix[1, 1]])
    assert "right angle" in step_violations(g, prev, nxt)[0]
    g2 = GridGraph.from_free(np.ones((3, 3), dtype=bool), right_angle_follow=True)
    assert step_violations(g2, prev, nxt) == []
    # swaps and vertex conflicts
    assert "swap" in step_violations(g, prev, prev[::-1].copy())[0]
    assert "vertex" in step_violations(g, prev, np.array([ix[0, 1], ix[0, 1]]))[0]
    assert "not a move" in step_violations(g, prev, np.array([ix[2, 2], ix[0, 1]]))[0]


@st.composite
def plans(draw: st.DrawFn) -> tuple[GridGraph, np.ndarray]:
    rows = draw(st.integers(1, 5))
    cols = draw(st.integers(2, 5))
    free = np.array(draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols)))
    free = free.reshape(rows, cols)
    free[0, 0] = True
    g = GridGraph.from_free(free, right_angle_follow=draw(st.booleans()))
    n = draw(st.integers(1, min(4, g.num_nodes)))
    steps = draw(st.integers(1, 6))
    # each agent walks at random (moves or waits); conflicts arise naturally
    starts = draw(st.permutations(range(g.num_nodes)))[:n]
    paths = [list(starts)]
    for _ in range(steps):
        row = []
        for u in paths[-1]:
            options = [u] + [v for v in g.neighbors[u].tolist() if v >= 0]
            row.append(options[draw(st.integers(0, len(options) - 1))])
        paths.append(row)
    if draw(st.booleans()):  # sometimes a jump that is no move at all
        paths[-1][0] = draw(st.integers(0, g.num_nodes - 1))
    return g, np.array(paths, dtype=np.int64)


@pytest.mark.slow
@settings(max_examples=300)
@given(plans())
def test_fast_checker_agrees(case: tuple[GridGraph, np.ndarray]) -> None:
    g, paths = case
    assert fast_plan_violations(g, paths) == plan_violations(g, paths)


def test_fast_checker_out_of_range() -> None:
    g = line_graph(3)
    assert "not a node" in fast_plan_violations(g, np.array([[0], [7]]))[0]
    assert fast_plan_violations(g, np.zeros((1, 2), dtype=np.int64)) == []
