"""Any-angle motion: straight and diagonal moves where clear, never later than the grid."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies_mapf import Generated, solvable_scenarios

from robomove.anyangle.clearance import StaticWorld
from robomove.anyangle.planner import improve_plan
from robomove.benchmark.mapimport import grid_to_scenario
from robomove.dsl import load, parse
from robomove.errors import ScenarioError
from robomove.fmt import format_scenario
from robomove.model import Block, Robot, Scenario, Wall
from robomove.planners import get_planner
from robomove.planners.base import Problem, RobotState
from robomove.results import compute_results
from robomove.simulate import RunOutcome, simulate
from robomove.verify import verify


def _run(sc: Scenario, motion: str, planner: str = "hybrid") -> RunOutcome:
    sc = dataclasses.replace(sc, motion_setting=motion)
    return simulate(
        sc, get_planner(planner, refine=0.0), time_limit=20.0, rng=np.random.default_rng(3)
    )


def _sum(sc: Scenario, out: RunOutcome) -> float:
    res = compute_results(sc, out.trajectory, violations=[], status=out.status)
    return res.sum_of_arrival_times or 0.0


# --------------------------------------------------------------------------- the language


def test_motion_setting_parses_formats_and_defaults_to_any_angle() -> None:
    sc = parse("workspace 100 x 100\nmotion grid\nrobot a (0,0) -> (40,40)\n")
    assert sc.motion == "grid"
    assert "motion grid" in format_scenario(sc)
    assert parse(format_scenario(sc)) == sc
    plain = parse("workspace 100 x 100\nrobot a (0,0) -> (40,40)\n")
    assert plain.motion == "any-angle" and "motion" not in format_scenario(plain)


def test_unknown_motion_model_is_located_with_the_nearest_as_hint() -> None:
    with pytest.raises(ScenarioError) as err:
        parse("workspace 100 x 100\nmotion any-angel\n", file="m.rmv")
    text = str(err.value)
    assert "m.rmv:2:8" in text and "unknown motion model 'any-angel'" in text
    assert "did you mean 'any-angle'?" in text


def test_motion_given_twice_is_an_error() -> None:
    with pytest.raises(ScenarioError, match="'motion' is given twice"):
        parse("workspace 100 x 100\nmotion grid\nmotion grid\n")


def test_movingai_imports_keep_the_grid() -> None:
    free = np.ones((3, 3), dtype=bool)
    sc = grid_to_scenario(free, [((0, 0), (2, 2))], robot_size=20)
    assert sc.motion == "grid"
    assert "motion grid" in format_scenario(sc)


# --------------------------------------------------------------------------- the plans


def test_open_room_robot_goes_diagonally_at_full_speed() -> None:
    sc = parse("workspace 200 x 200\nrobot a (0,0) -> (160,80)\n")
    grid, anyangle = _run(sc, "grid"), _run(sc, "any-angle")
    assert verify(sc, anyangle.trajectory) == []
    assert _sum(sc, grid) == pytest.approx(12.0)  # 240 px one axis at a time
    assert _sum(sc, anyangle) == pytest.approx(8.0)  # max(160, 80) / 20


def test_grid_motion_is_the_lattice_plan_unchanged() -> None:
    sc = load("scenarios/doors.rmv")
    wrapped = _run(sc, "grid")
    inner = get_planner("hybrid", refine=0.0)
    assert hasattr(inner, "inner")
    plain = simulate(
        dataclasses.replace(sc, motion_setting="grid"),
        inner.inner,
        time_limit=20.0,
        rng=np.random.default_rng(3),
    )
    assert wrapped.trajectory.dumps() == plain.trajectory.dumps()


def test_oblique_wall_is_passed_along_its_slope_and_clean() -> None:
    sc = parse(
        "workspace 300 x 200\nwall (100,40) -> (200,200)\n"
        "robot a (0,160) -> (260,0)\nrobot b (260,160) -> (0,0)\n"
    )
    grid, anyangle = _run(sc, "grid"), _run(sc, "any-angle")
    assert grid.status == "solved" and anyangle.status == "solved"
    assert verify(sc, anyangle.trajectory) == []
    assert _sum(sc, anyangle) <= _sum(sc, grid) + 1e-9


@pytest.mark.slow
def test_paper_scenario_beats_the_paper_method_and_is_clean() -> None:
    sc = load("scenarios/paper.rmv")
    out = simulate(sc, get_planner(sc.planner), time_limit=60.0, rng=np.random.default_rng(0))
    res = compute_results(sc, out.trajectory, status=out.status)
    assert out.status == "solved" and res.verified
    assert res.sum_of_arrival_times is not None and res.sum_of_arrival_times < 162.0
    assert res.makespan is not None and res.makespan <= 29.0 + 1e-9


def test_a_way_round_never_makes_a_robot_arrive_later() -> None:
    # r1 must wait for r0's last pixel; a way round after a one-step wait would arrive at 1.05
    sc = Scenario(
        workspace=((0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)),
        blocks=(Block("b0", (0.0, 0.0), (20.0, 20.0)), Block("b2", (40.0, 0.0), (20.0, 20.0))),
        robots=(Robot("r0", (1.0, 20.0), (0.0, 20.0)), Robot("r1", (20.0, 0.0), (20.0, 1.0))),
    )
    grid, anyangle = _run(sc, "grid"), _run(sc, "any-angle")
    assert verify(sc, anyangle.trajectory) == []
    assert anyangle.trajectory.tracks["r1"].arrival((20.0, 1.0)) == pytest.approx(0.1)
    assert _sum(sc, anyangle) <= _sum(sc, grid) + 1e-9


def test_improvement_past_its_deadline_keeps_the_plan() -> None:
    sc = parse("workspace 200 x 200\nrobot a (0,0) -> (160,80)\n")
    robot = sc.robots[0]
    problem = Problem(sc, 0.0, (RobotState(robot, robot.start, 0.0, 20.0),), (), (), 1e6)
    times = np.array([0.0, 8.0, 12.0])
    xy = np.array([[0.0, 0.0], [160.0, 0.0], [160.0, 80.0]])
    tracks, stats = improve_plan(problem, {"a": (times, xy)}, deadline=time.monotonic() - 1)
    assert np.array_equal(tracks["a"][0], times) and np.array_equal(tracks["a"][1], xy)
    assert stats["anyangle_gain"] == 0.0


def test_static_world_agrees_with_the_scalar_predicates() -> None:
    from robomove import geometry

    rnd = np.random.default_rng(5)
    poly = [(0.0, 0.0), (200.0, 0.0), (200.0, 120.0), (120.0, 120.0), (120.0, 200.0), (0.0, 200.0)]
    wall = Wall(None, ((60.0, 20.0), (100.0, 90.0)))
    world = StaticWorld(poly, [wall], [], 20.0)
    p0 = rnd.uniform(0, 180, (300, 2)).round()
    p1 = rnd.uniform(0, 180, (300, 2)).round()
    got = world.clear(p0, p1)
    for a, b, g in zip(p0.tolist(), p1.tolist(), got.tolist(), strict=True):
        want = not geometry.swept_square_meets_segment(a, b, 20.0, *wall.points) and all(
            not geometry.swept_square_meets_segment(a, b, 20.0, poly[i], poly[(i + 1) % 6])
            for i in range(6)
        )
        assert g == want


# --------------------------------------------------------------------------- generated


def _check_against_grid(generated: Generated, planner: str, compare_sums: bool) -> None:
    sc = generated.scenario
    grid, anyangle = _run(sc, "grid", planner), _run(sc, "any-angle", planner)
    assert verify(sc, anyangle.trajectory) == [], anyangle.messages
    if grid.status == "solved":
        assert anyangle.status == "solved", anyangle.messages
        if compare_sums:
            assert _sum(sc, anyangle) <= _sum(sc, grid) + 1e-6
            if anyangle.stats.get("path") == "diagonal":
                return  # the diagonal plan's promise is on the sum (tests/test_diagonal.py)
            for r in sc.all_robots():  # and no robot arrives later
                late = anyangle.trajectory.tracks[r.name].arrival(r.goal)
                early = grid.trajectory.tracks[r.name].arrival(r.goal)
                assert late is not None and early is not None and late <= early + 1e-6


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=8), st.sampled_from(["hybrid", "prioritized"]))
def test_generated_plans_are_clean_and_never_later_than_the_grid(
    generated: Generated, planner: str
) -> None:
    _check_against_grid(generated, planner, compare_sums=True)


@pytest.mark.slow
@settings(max_examples=25)
@given(
    solvable_scenarios(max_robots=10, events="remove"),
    st.sampled_from(["hybrid", "lacam"]),
)
def test_generated_plans_with_removals_are_clean_and_complete(
    generated: Generated, planner: str
) -> None:
    _check_against_grid(generated, planner, compare_sums=False)


@pytest.mark.slow
@settings(max_examples=25)
@given(solvable_scenarios(max_robots=10, events="add"))
def test_generated_plans_with_added_robots_are_clean_and_complete(generated: Generated) -> None:
    _check_against_grid(generated, "hybrid", compare_sums=False)


@pytest.mark.slow
@settings(max_examples=10)
@given(
    st.integers(0, 3).flatmap(
        lambda k: st.tuples(st.just(k), st.integers(20, 180), st.integers(20, 180))
    )
)
def test_generated_oblique_walls_stay_clean(case: tuple[int, int, int]) -> None:
    k, x, y = case
    text = (
        "workspace 240 x 240\n"
        f"wall ({x},{y}) -> ({min(x + 40 + 10 * k, 230)},{max(y - 50, 10)})\n"
        "robot a (0,0) -> (220,220)\nrobot b (220,0) -> (0,220)\nrobot c (0,220) -> (220,0)\n"
    )
    try:
        sc = parse(text)
    except ScenarioError:
        return  # the wall covers a start or a goal
    grid, anyangle = _run(sc, "grid"), _run(sc, "any-angle")
    assert verify(sc, anyangle.trajectory) == []
    if grid.status == "solved":
        assert anyangle.status == "solved"
        assert _sum(sc, anyangle) <= _sum(sc, grid) + 1e-6
    assert math.isfinite(_sum(sc, anyangle))


# --------------------------------------------------------------------------- the work


class _FastClock:
    """A stand-in for the time module whose clock runs `step` seconds per reading."""

    def __init__(self, step: float) -> None:
        self.now = time.monotonic()
        self.step = step
        self.readings = 0

    def monotonic(self) -> float:
        self.readings += 1
        self.now += self.step
        return self.now

    def thread_time(self) -> float:
        return time.thread_time()


CROWD = (
    "workspace 240 x 160\nblock (100,40) 40 x 80\n"
    "robot a (0,0) -> (220,140)\nrobot b (220,0) -> (0,140)\nrobot c (0,140) -> (220,0)\n"
    "robot d (220,140) -> (0,0)\nrobot e (0,60) -> (220,80)\nrobot f (220,60) -> (0,80)\n"
)


def test_the_plan_is_the_same_whatever_the_clock_says(monkeypatch: pytest.MonkeyPatch) -> None:
    import robomove.anyangle.planner as planner_module
    import robomove.anyangle.shortcut as shortcut_module
    import robomove.mapf.octile_prioritized as octile_module
    import robomove.mapf.octile_search as search_module
    import robomove.planners.diagonal as diagonal_module

    sc = parse(CROWD)
    plain = _run(sc, "any-angle")
    # a machine where every reading of the clock is a second later: a cap of seconds
    # would cut the diagonal attempt or the improvement after a few tries, a count of work
    # does not
    clock = _FastClock(1.0)
    for module in (
        planner_module,
        shortcut_module,
        diagonal_module,
        octile_module,
        search_module,
    ):
        monkeypatch.setattr(module, "time", clock)
    slow = simulate(
        sc, get_planner("hybrid", refine=0.0), time_limit=1e7, rng=np.random.default_rng(3)
    )
    # the clock ran on further than any cap of seconds a default plan could have had
    assert clock.readings > 10
    assert int(plain.stats["anyangle_work"]) > 0
    assert slow.trajectory.dumps() == plain.trajectory.dumps()
    assert verify(sc, slow.trajectory) == []


def test_the_work_count_ends_the_improvement_the_same_way_each_time() -> None:
    sc = parse(CROWD)
    problem = Problem(
        sc, 0.0, tuple(RobotState(r, r.start, 0.0, 20.0) for r in sc.robots), (), sc.blocks, 1e6
    )
    inner = get_planner("hybrid", refine=0.0)
    assert hasattr(inner, "inner")
    lattice = inner.inner.plan(
        problem, deadline=time.monotonic() + 20, rng=np.random.default_rng(0)
    )
    runs = [
        improve_plan(problem, dict(lattice.tracks), deadline=time.monotonic() + 60, work=w)
        for w in (3, 3, 10**6)
    ]
    (a, stats_a), (b, _), (_full, stats_full) = runs
    assert all(np.array_equal(a[n][0], b[n][0]) and np.array_equal(a[n][1], b[n][1]) for n in a)
    assert int(stats_a["anyangle_work"]) < int(stats_full["anyangle_work"])
    assert float(stats_a["anyangle_gain"]) <= float(stats_full["anyangle_gain"])


# --------------------------------------------------------------------------- events


def test_at_an_event_robots_away_from_the_change_keep_their_improved_tracks() -> None:
    sc = parse(
        "workspace 400 x 200\n"
        "robot a (0,0) -> (160,80)\nrobot b (0,180) -> (160,100)\nrobot c (380,0) -> (240,120)\n"
        "at 1 add robot d (380,180) -> (300,160)\n"
    )
    out = _run(sc, "any-angle")
    assert out.status == "solved" and verify(sc, out.trajectory) == []
    assert out.last_plan_at == 1.0
    assert int(out.stats["anyangle_kept"]) >= 2
    # a kept track goes on as planned at 0: robot a still goes straight at full speed
    assert out.trajectory.tracks["a"].arrival((160.0, 80.0)) == pytest.approx(8.0)


def test_when_a_wall_is_gone_every_robot_is_improved_again() -> None:
    text = (
        "workspace 400 x 200\nwall w (200,0) -> (200,160)\n"
        "robot a (0,0) -> (380,0)\nrobot b (0,180) -> (160,100)\nrobot c (380,180) -> (240,120)\n"
    )
    # the same change of robots at 1, once with the wall staying and once with it removed
    kept = _run(parse(text + "at 1 add robot d (380,60) -> (300,100)\n"), "any-angle")
    opened = parse(text + "at 1 add robot d (380,60) -> (300,100)\nat 1 remove wall w\n")
    out = _run(opened, "any-angle")
    assert int(kept.stats["anyangle_kept"]) >= 1
    assert out.status == "solved" and verify(opened, out.trajectory) == []
    assert out.last_plan_at == 1.0 and int(out.stats["anyangle_kept"]) == 0


def test_keep_tracks_gives_the_lattice_track_to_a_robot_a_kept_track_would_meet() -> None:
    from robomove.anyangle.reuse import keep_tracks

    sc = parse("workspace 200 x 100\nrobot a (0,0) -> (180,0)\nrobot b (180,60) -> (0,60)\n")
    a, b = sc.robots
    problem = Problem(
        sc, 2.0, (RobotState(a, (40.0, 0.0), 2.0, 20.0), RobotState(b, (140.0, 60.0), 2.0, 20.0)),
        (), (), 1e6,
    )  # fmt: skip
    before = {
        "a": (np.array([0.0, 9.0]), np.array([[0.0, 0.0], [180.0, 0.0]])),
        "b": (np.array([0.0, 9.0]), np.array([[180.0, 60.0], [0.0, 60.0]])),
    }
    # b's new lattice track arrives earlier than its old one through a's row
    lattice = {
        "a": (np.array([2.0, 9.0]), np.array([[40.0, 0.0], [180.0, 0.0]])),
        "b": (
            np.array([2.0, 3.0, 4.0, 8.5]),
            np.array([[140.0, 60.0], [140.0, 10.0], [120.0, 10.0], [0.0, 10.0]]),
        ),
    }
    world = StaticWorld(sc.workspace, (), (), 20.0)
    plan, changed = keep_tracks(problem, lattice, before, world)
    assert changed == {"a", "b"}  # b's old track arrives later, and a's old one meets b
    assert all(np.array_equal(plan[n][1], lattice[n][1]) for n in plan)
    lattice["b"] = (np.array([2.0, 9.0]), np.array([[140.0, 60.0], [0.0, 60.0]]))
    plan, changed = keep_tracks(problem, lattice, before, world)
    assert changed == set()
    assert plan["a"][0].tolist() == [2.0, 9.0] and plan["a"][1][0].tolist() == [40.0, 0.0]


def test_a_wrapper_used_for_a_second_run_plans_it_as_a_fresh_one() -> None:
    sc = parse("workspace 200 x 200\nrobot a (0,0) -> (160,160)\nrobot b (160,0) -> (0,160)\n")
    planner = get_planner("hybrid", refine=0.0)
    runs = [simulate(sc, planner, time_limit=20.0, rng=np.random.default_rng(3)) for _ in "ab"]
    # the plan at 0 of the second run keeps nothing of the first run's plan at 0
    assert [int(r.stats["anyangle_kept"]) for r in runs] == [0, 0]
    assert runs[0].trajectory.dumps() == runs[1].trajectory.dumps()
