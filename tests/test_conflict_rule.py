"""The conflict rule between two moves (robomove.mapf.conflict): its table agrees with the
step checker on every two-robot step, and through the whole pipeline four robots turning
round a 2 x 2 block are one step under the standard rules and impossible under the strict one.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robomove.mapf.conflict import follow_table, may_follow, step_violations
from robomove.mapf.graph import DIRECTIONS, STAY, GridGraph
from robomove.model import Robot, Scenario
from robomove.planners import get_planner
from robomove.planners.roadmap import build_lattice
from robomove.simulate import simulate
from robomove.verify import verify

MOVES = range(len(DIRECTIONS))


@pytest.mark.parametrize("rule", [False, True])
def test_the_table_is_the_rule(rule: bool) -> None:
    table = follow_table(right_angle_follow=rule)
    assert len(table) == len(DIRECTIONS) + 1  # the four moves and STAY
    for leader in (*MOVES, STAY):
        for follower in MOVES:
            assert table[leader][follower] == may_follow(leader, follower, right_angle_follow=rule)
    assert not any(table[STAY])  # nobody enters a node whose robot stays


@given(
    st.sampled_from(list(MOVES)),
    st.sampled_from([*MOVES, STAY]),
    st.booleans(),
)
def test_a_robot_entering_a_node_being_left_is_judged_by_the_table(
    follower: int, leader: int, rule: bool
) -> None:
    """Robot 1 at the centre of a 3 x 3 grid moves `leader` (or stays); robot 0 enters the
    centre from the side that moving `follower` needs. The step checker finds a violation
    exactly when the table says the move may not follow (a stay is a vertex conflict, the
    opposite direction a swap)."""
    g = GridGraph.from_free(np.ones((3, 3), dtype=bool), right_angle_follow=rule)
    centre = int(g.index[1, 1])
    dc, dr = DIRECTIONS[follower]
    behind = int(g.index[1 - dr, 1 - dc])  # robot 0 comes from there
    if leader == STAY:
        ahead = centre
    else:
        lc, lr = DIRECTIONS[leader]
        ahead = int(g.index[1 + lr, 1 + lc])
    prev = np.array([behind, centre])
    nxt = np.array([centre, ahead])
    allowed = may_follow(leader, follower, right_angle_follow=rule)
    assert (step_violations(g, prev, nxt) == []) == allowed


def _rotation(size: float) -> Scenario:
    """Four robots on a full 2 x 2 lattice, each to the next corner clockwise."""
    corners = [(0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0)]
    robots = tuple(Robot(f"r{k}", corners[k], corners[(k + 1) % 4]) for k in range(4))
    return Scenario(
        workspace=((0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0)),
        robots=robots,
        robot_size_setting=size,
        grid_setting=20.0,
    )


@pytest.mark.parametrize("planner", ["hybrid", "lacam"])
def test_rotation_is_one_step_under_the_standard_rules(planner: str) -> None:
    sc = _rotation(10.0)  # pitch = 2 x size: right-angle following is safe
    assert build_lattice(sc, sc.walls, sc.blocks).graph.right_angle_follow
    out = simulate(sc, get_planner(planner), time_limit=10.0, rng=np.random.default_rng(0))
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory) == []
    assert out.trajectory.end_time <= 1.0 + 1e-6  # one pitch at 20 px/s, all at once


def test_rotation_is_infeasible_under_the_strict_rule_at_once() -> None:
    sc = _rotation(20.0)
    t0 = time.monotonic()
    out = simulate(sc, get_planner("lacam"), time_limit=10.0, rng=np.random.default_rng(0))
    assert time.monotonic() - t0 < 5.0
    assert out.status == "infeasible", out.messages
    assert verify(sc, out.trajectory) == []
