"""The geometric lower bound: exact in small cases, below every clean plan, honest fallback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from strategies_mapf import Generated, solvable_scenarios

from robomove.dsl import load, parse
from robomove.lowerbound import VisibilityGraph, bound_stats, lower_bound
from robomove.model import Wall
from robomove.planners import get_planner
from robomove.results import compute_results
from robomove.simulate import simulate


def test_open_room_bound_is_the_per_axis_distance() -> None:
    sc = parse("workspace 300 x 300\nrobot a (0,0) -> (200,60)\nrobot b (0,100) -> (20,100)\n")
    lb = lower_bound(sc)
    assert lb.method == "visibility"
    assert lb.per_robot == {"a": 10.0, "b": 1.0}


def test_bound_goes_round_a_wall_end() -> None:
    box = [(0.0, 0.0), (200.0, 0.0), (200.0, 200.0), (0.0, 200.0)]
    g = VisibilityGraph(box, [Wall(None, ((100.0, 0.0), (100.0, 150.0)))], [], 20.0)
    assert g.length((0.0, 0.0), (180.0, 0.0)) == 320.0
    sealed = VisibilityGraph(box, [Wall(None, ((100.0, 0.0), (100.0, 200.0)))], [], 20.0)
    assert sealed.length((0.0, 0.0), (180.0, 0.0)) == float("inf")


def test_bound_in_an_l_shaped_workspace_bends_at_the_inner_corner() -> None:
    sc = parse(
        "workspace (0,0) (200,0) (200,60) (60,60) (60,200) (0,200)\n"
        "robot a (0,180) -> (180,0) speed 10\n"
    )
    # the square rounds the inner corner (60, 60) at (40, 40): 140 up (and 40 across),
    # then 140 across (and 40 up)
    assert lower_bound(sc).per_robot["a"] == pytest.approx((140 + 140) / 10)


def test_removed_robots_are_not_counted_and_added_ones_count_from_their_entry() -> None:
    sc = parse(
        "workspace 200 x 200\nrobot a (0,0) -> (100,0)\nrobot b (0,100) -> (100,100)\n"
        "at 3 add robot c (0,160) -> (40,160)\nat 2 remove robot b\n"
    )
    assert lower_bound(sc).per_robot == {"a": 5.0, "c": 5.0}


def test_walls_an_event_removes_do_not_count() -> None:
    sc = parse(
        "workspace 200 x 200\nwall w (100,0) -> (100,150)\nrobot a (0,0) -> (180,0)\n"
        "at 50 remove wall w\n"
    )
    assert lower_bound(sc).per_robot == {"a": 9.0}


def test_too_many_vertices_fall_back_to_the_straight_bound() -> None:
    sc = load("scenarios/paper.rmv")
    exact = lower_bound(sc)
    weak = lower_bound(sc, max_vertices=5)
    assert (exact.method, weak.method) == ("visibility", "straight-line")
    assert weak.value <= exact.value
    assert weak.value == pytest.approx(153.0)  # the obstacle-free figure of the paper scenario


def test_results_carry_the_bound_and_the_quality() -> None:
    sc = parse("workspace 100 x 100\nrobot a (0,0) -> (60,20)\n")
    assert bound_stats(sc, {"a": 6.0})["quality"] == pytest.approx(2.0)
    assert "quality" not in bound_stats(sc, {"a": None})


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=8, events="remove"))
def test_no_clean_plan_beats_the_bound(generated: Generated) -> None:
    sc = dataclasses.replace(generated.scenario, motion_setting="any-angle")
    out = simulate(
        sc, get_planner("hybrid", refine=0.0), time_limit=20.0, rng=np.random.default_rng(1)
    )
    res = compute_results(sc, out.trajectory, status=out.status)
    assert res.verified
    lb = lower_bound(sc)
    for r in res.robots:
        if r.name in lb.per_robot and r.arrived is not None:
            assert r.arrived >= lb.per_robot[r.name] - 1e-6


def test_a_run_reports_the_bound_in_its_json_table_and_report() -> None:
    from robomove.cli.tables import results_table
    from robomove.report import markdown
    from robomove.run import execute

    scenario = parse("workspace 200 x 100\nrobot a (0,0) -> (60,20)\nrobot b (100,60) -> (0,60)")
    run = execute(scenario, planner="prioritized", refine=0, time_limit=10)
    assert run.status == "solved"
    bound = lower_bound(scenario).value
    assert run.results.geometric_lower_bound == pytest.approx(bound)
    total = run.results.sum_of_arrival_times
    assert total is not None and run.results.quality == pytest.approx(total / bound)
    stats = run.results.to_json()["stats"]
    assert stats["geometric_lower_bound"] == pytest.approx(bound)
    assert "lower bound" in str(results_table(run.results).caption)
    md = markdown(run)
    assert f"- geometric lower bound: {bound:.1f} s" in md
    assert "- sum of arrival times / lower bound:" in md
