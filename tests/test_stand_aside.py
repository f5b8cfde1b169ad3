"""A robot that cannot reach its goal stays out of the others' way.

It holds its place and the others are planned around it. When the place it holds is another
robot's goal, it steps aside (else the discrete solvers would be handed two agents with one goal
and answer "infeasible" for everyone). Stepping aside to the nearest node that is nobody's goal
must not freeze the run either: in a corridor that node may be the start of the robot coming
for the held place (the two would have to swap) or lie on its way.
"""

from __future__ import annotations

import numpy as np
import pytest

from robomove.model import Robot, Scenario, Wall
from robomove.planners import get_planner
from robomove.simulate import simulate
from robomove.verify import verify


def _sealed_pocket_scenario() -> Scenario:
    # a's goal is in a pocket closed by walls: a can never arrive and holds its place at
    # (0, 0), which is b's goal; c's trip is free of both
    return Scenario(
        workspace=((0.0, 0.0), (200.0, 0.0), (200.0, 200.0), (0.0, 200.0)),
        grid_setting=20.0,
        walls=(
            Wall("pocket", ((160.0, 160.0), (200.0, 160.0))),
            Wall("pocket2", ((160.0, 160.0), (160.0, 200.0))),
        ),
        robots=(
            Robot("a", (0.0, 0.0), (180.0, 180.0)),
            Robot("b", (100.0, 100.0), (0.0, 0.0)),
            Robot("c", (20.0, 100.0), (180.0, 0.0)),
        ),
    )


@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_robot_holding_another_goal_does_not_freeze_the_rest(planner: str) -> None:
    sc = _sealed_pocket_scenario()
    out = simulate(sc, get_planner(planner), time_limit=20.0, rng=np.random.default_rng(0))
    assert verify(sc, out.trajectory) == []
    assert out.status == "infeasible"  # a can never arrive: honest
    assert "c" not in out.not_arrived, out.messages  # but c could, and must


def _corridor_scenario() -> Scenario:
    # a 1-wide corridor of five cells and a sixth sealed off by a wall: a (on cell 2) can never
    # reach its goal on cell 5; b (on cell 3) wants cell 2. a must step west for b to arrive;
    # the nearest free node east of it is b's own start
    return Scenario(
        workspace=((0.0, 0.0), (120.0, 0.0), (120.0, 20.0), (0.0, 20.0)),
        grid_setting=20.0,
        walls=(Wall("seal", ((100.0, 0.0), (100.0, 20.0))),),
        robots=(
            Robot("a", (40.0, 0.0), (100.0, 0.0)),
            Robot("b", (60.0, 0.0), (40.0, 0.0)),
        ),
    )


@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_robot_stepping_aside_does_not_block_the_one_it_makes_room_for(planner: str) -> None:
    sc = _corridor_scenario()
    out = simulate(sc, get_planner(planner), time_limit=20.0, rng=np.random.default_rng(0))
    assert verify(sc, out.trajectory) == []
    assert out.status == "infeasible"  # a can never arrive
    assert "b" not in out.not_arrived, out.messages  # a can step west and let b in
