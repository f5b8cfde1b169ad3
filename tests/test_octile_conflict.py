"""The step rule of the 8-connected lattice (robomove.mapf.octile_conflict): it agrees with the
4-connected rule on straight moves, its footprints are a sound broad phase, its exact minimum
agrees with the motion sampled finely, and the octile prioritized planner's plans keep it."""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.mapf.conflict import may_follow
from robomove.mapf.distances import distance_table
from robomove.mapf.graph import STAY, GridGraph
from robomove.mapf.octile import OCTILE, WAIT, octile_graph
from robomove.mapf.octile_conflict import footprint, plan_collisions, steps_overlap
from robomove.mapf.octile_prioritized import solve_octile_prioritized

RATIOS = (Fraction(1), Fraction(3, 4), Fraction(1, 2), Fraction(1, 3))
OFFSETS: list[tuple[int, int]] = [
    (x, y) for x in range(-3, 4) for y in range(-3, 4) if (x, y) != (0, 0)
]


def _four_connected_conflict(o: tuple[int, int], da: int, db: int, ratio: Fraction) -> bool:
    """robomove.mapf.conflict's rule for robot a at the origin and b at offset o (4-connected
    directions, WAIT for a wait): one end node, a swap, or entering a node being left."""
    ax, ay = OCTILE[da]
    bx, by = OCTILE[db]
    end_a, end_b = (ax, ay), (o[0] + bx, o[1] + by)
    if end_a == end_b:
        return True
    if end_a == o and end_b == (0, 0):
        return True  # a swap
    code = {d: (d if d < 4 else STAY) for d in range(9)}
    rule = ratio <= Fraction(1, 2)
    if end_a == o and not may_follow(code[db], code[da], right_angle_follow=rule):
        return True
    return end_b == (0, 0) and not may_follow(code[da], code[db], right_angle_follow=rule)


def test_straight_moves_collide_exactly_as_on_the_four_connected_lattice() -> None:
    straight = (0, 1, 2, 3, WAIT)
    for ratio, o, da, db in itertools.product(RATIOS, OFFSETS, straight, straight):
        expected = _four_connected_conflict(o, da, db, ratio)
        assert steps_overlap(o, da, db, ratio) == expected, (ratio, o, da, db)


@pytest.mark.slow
def test_steps_whose_footprints_share_no_tile_never_overlap() -> None:
    for ratio, o, da, db in itertools.product(RATIOS, OFFSETS, range(9), range(9)):
        mine = set(footprint(0, 0, da))
        theirs = set(footprint(o[0], o[1], db))
        if not mine & theirs:
            assert not steps_overlap(o, da, db, ratio), (ratio, o, da, db)


@pytest.mark.slow
def test_exact_minimum_agrees_with_the_motion_sampled_finely() -> None:
    ts = np.linspace(0.0, 1.0, 2001)
    for ratio, o, da, db in itertools.product(RATIOS, OFFSETS, range(9), range(9)):
        wx = OCTILE[db][0] - OCTILE[da][0]
        wy = OCTILE[db][1] - OCTILE[da][1]
        gap = np.maximum(np.abs(o[0] + ts * wx), np.abs(o[1] + ts * wy))
        least = float(gap.min())
        if least < float(ratio) - 1e-3:
            assert steps_overlap(o, da, db, ratio), (ratio, o, da, db)
        elif least > float(ratio) + 1e-3:
            assert not steps_overlap(o, da, db, ratio), (ratio, o, da, db)


@st.composite
def _instances(draw: st.DrawFn) -> tuple[np.ndarray, list[int], list[int], Fraction]:
    """A small free grid with some cells taken, robots on distinct starts and goals."""
    cols, rows = draw(st.integers(2, 7)), draw(st.integers(2, 7))
    cells = cols * rows
    taken = draw(st.sets(st.integers(0, cells - 1), max_size=cells // 4))
    free = np.ones(cells, dtype=bool)
    free[list(taken)] = False
    nodes = int(free.sum())
    n = draw(st.integers(1, max(1, min(6, nodes // 2))))
    starts = draw(st.permutations(range(nodes)))[:n]
    goals = draw(st.permutations(range(nodes)))[:n]
    ratio = draw(st.sampled_from(RATIOS))
    return free.reshape(rows, cols), list(starts), list(goals), ratio


def _plan_keeps_the_rule(case: tuple[np.ndarray, list[int], list[int], Fraction]) -> None:
    free, starts, goals, ratio = case
    graph = octile_graph(GridGraph.from_free(free))
    dist = distance_table(graph, np.asarray(goals, dtype=np.int64))
    res = solve_octile_prioritized(
        graph, starts, goals, ratio=ratio, deadline=float("inf"), distances=dist
    )
    reachable = bool(np.all(dist[np.arange(len(starts)), starts] >= 0))
    assert res.status in (("solved", "incomplete") if reachable else ("infeasible",))
    if res.paths is not None:
        assert res.paths[0].tolist() == starts and res.paths[-1].tolist() == goals
        assert plan_collisions(graph, res.paths, ratio) == []


@settings(max_examples=15)
@given(_instances())
def test_octile_prioritized_plans_keep_the_step_rule(
    case: tuple[np.ndarray, list[int], list[int], Fraction],
) -> None:
    _plan_keeps_the_rule(case)


@pytest.mark.slow
@settings(max_examples=80)
@given(_instances())
def test_octile_prioritized_plans_keep_the_step_rule_on_many_instances(
    case: tuple[np.ndarray, list[int], list[int], Fraction],
) -> None:
    _plan_keeps_the_rule(case)


def test_higher_priority_keeps_its_shortest_trip() -> None:
    # two robots cross diagonally through one 2 x 2 block: the one of higher priority goes
    # straight through, the other waits or goes round
    graph = octile_graph(GridGraph.from_free(np.ones((4, 4), dtype=bool)))
    a_start, a_goal = int(graph.index[0, 0]), int(graph.index[3, 3])
    b_start, b_goal = int(graph.index[0, 3]), int(graph.index[3, 0])
    starts, goals = [a_start, b_start], [a_goal, b_goal]
    dist = distance_table(graph, np.asarray(goals, dtype=np.int64))
    for prio in ([0, 5], [5, 0]):
        res = solve_octile_prioritized(
            graph,
            starts,
            goals,
            ratio=Fraction(1),
            deadline=float("inf"),
            distances=dist,
            priorities=prio,
        )
        assert res.paths is not None
        first = int(np.argmax(prio))
        arrive = np.flatnonzero(res.paths[:, first] != goals[first])
        assert int(arrive[-1]) + 1 == 3  # the diagonal: 3 steps
        assert plan_collisions(graph, res.paths, Fraction(1)) == []
