"""The diagonal first attempt (robomove.planners.diagonal): taken where it is better, never
worse than the 4-connected plan, its plans clean by the independent checker, through events."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest
from hypothesis import event, given, settings
from strategies_mapf import Generated, solvable_scenarios

from robomove.dsl import parse
from robomove.model import Scenario
from robomove.planners import get_planner, lattice
from robomove.planners.base import Planner, PlanResult, Problem, RobotState
from robomove.planners.diagonal import (
    DiagonalFirst,
    arrival_sum,
    grid_floor,
    leg_tiles,
    plan_diagonal,
)
from robomove.planners.roadmap import build_lattice
from robomove.results import compute_results
from robomove.simulate import RunOutcome, simulate
from robomove.verify import verify

OPEN = "workspace 400 x 400\nrobot a (0,0) -> (200,200)\n"


def _problem(sc: Scenario) -> Problem:
    states = tuple(
        RobotState(r, r.start, 0.0, sc.speed_of(r))
        for r in sorted(sc.robots, key=lambda r: -r.priority)
    )
    return Problem(sc, 0.0, states, sc.walls, sc.blocks, horizon=1e9)


def _run(sc: Scenario, planner: Planner) -> RunOutcome:
    return simulate(sc, planner, time_limit=20.0, rng=np.random.default_rng(3))


def _sum(sc: Scenario, out: RunOutcome) -> float:
    res = compute_results(sc, out.trajectory, violations=[], status=out.status)
    return res.sum_of_arrival_times or 0.0


class _DiagonalOnly:
    """The diagonal plan whenever it is made (the inner planner's otherwise), counted."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = inner.name
        self.diagonal = 0

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        result, why = plan_diagonal(problem, deadline=deadline)
        if result is None:
            event(f"not diagonal: {why}")
            return self.inner.plan(problem, deadline=deadline, rng=rng)
        self.diagonal += 1
        return result


def test_an_obvious_diagonal_trip_gets_the_diagonal_plan() -> None:
    sc = parse(OPEN)
    problem = _problem(sc)
    inner = lattice.HybridPlanner(refine=0.0)
    out = DiagonalFirst(inner).plan(
        problem, deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    grid = inner.plan(problem, deadline=time.monotonic() + 10, rng=np.random.default_rng(0))
    assert out.status == "solved" and out.stats["path"] == "diagonal"
    assert out.stats["diagonal"] == "taken, grid skipped"
    # ten diagonal steps of one second against twenty straight ones
    assert arrival_sum(problem, out.tracks) == pytest.approx(10.0)
    assert arrival_sum(problem, grid.tracks) == pytest.approx(20.0)
    assert grid_floor(problem) == pytest.approx(20.0)


def test_the_default_planner_runs_an_open_room_diagonally_and_clean() -> None:
    sc = parse(OPEN + "robot b (200,0) -> (0,200)\nrobot c (380,380) -> (100,120)\n")
    any_angle = _run(sc, get_planner("hybrid"))
    grid = _run(dataclasses.replace(sc, motion_setting="grid"), get_planner("hybrid"))
    assert any_angle.status == grid.status == "solved"
    assert verify(sc, any_angle.trajectory) == []
    assert _sum(sc, any_angle) < _sum(sc, grid)
    assert str(any_angle.stats["diagonal"]).startswith("taken")


def test_grid_motion_gets_the_inner_plan_unchanged() -> None:
    sc = parse("motion grid\n" + OPEN)
    problem = _problem(sc)
    wrapped = DiagonalFirst(lattice.PrioritizedPlanner())
    out = wrapped.plan(problem, deadline=time.monotonic() + 10, rng=np.random.default_rng(0))
    ref = lattice.PrioritizedPlanner().plan(
        problem, deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert "diagonal" not in out.stats
    for name, (t, xy) in ref.tracks.items():
        assert np.array_equal(out.tracks[name][0], t) and np.array_equal(out.tracks[name][1], xy)


def test_robots_of_different_speeds_each_step_at_their_own_pace() -> None:
    sc = parse(
        OPEN + "robot b (380,0) -> (300,80) speed 40\nrobot c (0,380) -> (60,320) speed 25\n"
    )
    problem = _problem(sc)
    out, why = plan_diagonal(problem, deadline=time.monotonic() + 10)
    assert out is not None, why
    # one tick is 20 px at 40 px/s: a takes 2 ticks per step, b one, c (25 px/s) 2
    expected = {"a": 20.0, "b": 40.0, "c": 20.0}
    for name, speed in expected.items():
        t, xy = out.tracks[name]
        per_axis = np.max(np.abs(np.diff(xy, axis=0)), axis=1) / np.maximum(np.diff(t), 1e-12)
        assert float(per_axis.max()) == pytest.approx(speed)
    assert arrival_sum(problem, out.tracks) == pytest.approx(10.0 + 2.0 + 3.0)
    run = _run(sc, get_planner("hybrid"))
    assert run.status == "solved" and verify(sc, run.trajectory, goals=True) == []


def test_a_goal_off_the_lattice_is_reached_by_a_last_leg_and_clean() -> None:
    sc = parse("workspace 400 x 400\nrobot a (0,0) -> (205,197)\nrobot b (240,200) -> (0,40)\n")
    out = DiagonalFirst(lattice.PrioritizedPlanner()).plan(
        _problem(sc), deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert out.status == "solved" and out.stats["path"] == "diagonal"
    xy = out.tracks["a"][1]
    assert xy[-1].tolist() == [205.0, 197.0]
    run = _run(sc, get_planner("hybrid"))
    assert run.status == "solved" and verify(sc, run.trajectory, goals=True) == []


def test_a_goal_leg_holds_the_tiles_it_reaches() -> None:
    sc = parse("workspace 400 x 400\nrobot a (0,0) -> (205,197)\n")
    lat = build_lattice(sc, sc.walls, sc.blocks)
    node = lat.anchor("a", (205.0, 197.0), "goal")
    held = {lat.position(v) for v in leg_tiles(lat, node, (205.0, 197.0))}
    # the leg from (200, 200) and the square at the goal reach x in [200, 225], y in [197, 220]
    assert held == {(200.0, 200.0), (220.0, 200.0), (200.0, 180.0), (220.0, 180.0)}


def test_a_worse_diagonal_plan_loses_to_the_grid_plan() -> None:
    # a corridor one robot wide: no diagonal move exists, so the two plans tie and the
    # 4-connected one is kept
    sc = parse("workspace 200 x 20\nrobot a (0,0) -> (180,0)\n")
    out = DiagonalFirst(lattice.PrioritizedPlanner()).plan(
        _problem(sc), deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert out.stats["path"] == "prioritized" and out.stats["diagonal"] == "worse"


def test_a_robot_added_while_the_others_run_is_planned_diagonally_and_clean() -> None:
    sc = parse(
        OPEN
        + "robot b (380,0) -> (0,380)\n"
        + "at 3.5 add robot c (0,380) -> (380,0)\n"
        + "at 5 add robot d (200,0) -> (200,380)\n"
    )
    planner = _DiagonalOnly(lattice.HybridPlanner(refine=0.0))
    out = _run(sc, planner)
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory, goals=True) == []
    assert planner.diagonal == 3  # the first plan and the two replans


def _check(generated: Generated) -> None:
    """Diagonal plans (wherever made) are clean; the default any-angle planner arrives
    wherever the 4-connected one does and its sum is never above it."""
    sc = dataclasses.replace(generated.scenario, motion_setting="any-angle")
    grid = _run(dataclasses.replace(sc, motion_setting="grid"), get_planner("hybrid", refine=0.0))
    only = _DiagonalOnly(lattice.HybridPlanner(refine=0.0))
    diagonal = _run(sc, only)
    event(f"diagonal plans: {min(only.diagonal, 2)}")
    assert verify(sc, diagonal.trajectory) == [], diagonal.messages
    full = _run(sc, get_planner("hybrid", refine=0.0))
    assert verify(sc, full.trajectory) == [], full.messages
    if grid.status == "solved":
        assert full.status == "solved", full.messages
        if not sc.events:
            assert _sum(sc, full) <= _sum(sc, grid) + 1e-6


@pytest.mark.slow
@settings(max_examples=30)
@given(solvable_scenarios(max_robots=10, speeds=False, off_lattice=False))
def test_generated_diagonal_plans_are_clean_and_arrive_wherever_the_grid_plan_does(
    generated: Generated,
) -> None:
    _check(generated)


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=10))
def test_generated_plans_off_the_lattice_or_of_two_speeds_are_clean(
    generated: Generated,
) -> None:
    _check(generated)


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=8, speeds=False, off_lattice=False, events="add"))
def test_generated_diagonal_plans_with_added_robots_are_clean(generated: Generated) -> None:
    _check(generated)


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=8, speeds=False, off_lattice=False, events="remove"))
def test_generated_diagonal_plans_with_removals_are_clean(generated: Generated) -> None:
    _check(generated)


# a robot (r10) reaches its goal node early, waits there, and would take its leg off the
# lattice before it holds the tiles the leg reaches, into a slow robot passing below (r1)
EARLY_LEG = """\
workspace (0,0) (160,0) (160,120) (0,120)
robot_size 20
block b0 (40,100) 20 x 20
robot r0 (85,97) -> (80,100) priority 2 speed 45
robot r1 (40,60) -> (40,80) priority 2 speed 10
robot r2 (120,60) -> (114,64) speed 20
robot r3 (60,80) -> (60,80) speed 20
robot r4 (127,1) -> (100,0) speed 45
robot r5 (120,100) -> (120,100) priority 1 speed 20
robot r6 (67,56) -> (60,40) priority 1 speed 10
robot r7 (140,100) -> (100,100) priority 2 speed 10
robot r8 (80,20) -> (60,20) speed 45
robot r9 (60,100) -> (60,100) priority 1 speed 20
robot r10 (13,74) -> (21,54) priority 1 speed 20
robot r11 (100,0) -> (80,0) priority 2 speed 10
"""

# a robot standing at an off-lattice goal (r6 at (46,105)) is not where its tile's position is:
# a diagonal past that tile that would only touch a robot on the position meets it (r2)
OFF_GOAL = """\
workspace (40,0) (120,0) (120,160) (0,160) (0,80) (40,80)
robot_size 10
grid 20
wall w0 (20,0) -> (20,20)
wall w1 (80,80) -> (80,100)
wall w2 (40,140) -> (40,160)
block b0 (40,0) 20 x 20
block b1 (100,60) 20 x 20
block b2 (80,140) 20 x 20
robot r0 (100,120) -> (80,80) priority 2 speed 10
robot r1 (40,140) -> (60,80) speed 45
robot r2 (80,100) -> (80,40) priority 1 speed 30
robot r3 (60,100) -> (80,20) speed 10
robot r4 (108,86) -> (80,100) speed 30
robot r5 (0,120) -> (0,80) speed 10
robot r6 (22,82) -> (46,105) priority 2 speed 20
robot r7 (40,80) -> (40,140) priority 2 speed 30
robot r8 (40,20) -> (42,47) speed 20
robot r9 (80,80) -> (49,85) speed 20
robot r10 (100,20) -> (60,20) speed 45
"""


@pytest.mark.parametrize("text", [EARLY_LEG, OFF_GOAL], ids=["early-leg", "off-goal"])
def test_last_legs_off_the_lattice_stay_clear_of_passing_robots(text: str) -> None:
    sc = parse(text)
    only = _DiagonalOnly(lattice.HybridPlanner(refine=0.0))
    out = _run(sc, only)
    assert only.diagonal == 1 and out.status == "solved"
    assert verify(sc, out.trajectory, goals=True) == []


def test_no_time_for_the_attempt_leaves_the_plan_to_the_grid_planner() -> None:
    out = DiagonalFirst(lattice.PrioritizedPlanner(), budget=0.0).plan(
        _problem(parse(OPEN)), deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert out.status == "solved" and out.stats["path"] == "prioritized"
    assert out.stats["diagonal"] == "skipped: no time"


def test_the_attempt_ends_when_its_count_of_work_is_spent() -> None:
    from fractions import Fraction

    from robomove.mapf.distances import distance_table
    from robomove.mapf.octile import octile_graph
    from robomove.mapf.octile_prioritized import OctileOptions, solve_octile_prioritized

    lat = build_lattice(parse(OPEN), (), ())
    graph = octile_graph(lat.graph)
    start, goal = lat.node_at((0.0, 0.0)), lat.node_at((200.0, 200.0))
    dist = distance_table(graph, np.asarray([goal], dtype=np.int64))

    def solve(work: int) -> str:
        return solve_octile_prioritized(
            graph,
            [start],
            [goal],
            ratio=Fraction(1),
            deadline=time.monotonic() + 10,
            distances=dist,
            options=OctileOptions(work=work),
        ).status

    # the trip is 10 diagonal steps: one unit of work is 10 + 10 expansions, enough for it
    assert solve(1) == "solved"
    assert solve(0) == "incomplete"
