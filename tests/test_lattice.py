"""The lattice planners end to end: the card's own properties, judged by the checker.

Scenarios come from tests/strategies_mapf.py (solvable by construction); whole runs go through
robomove.simulate and are judged by robomove.verify, which shares no code with the planners.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI
from strategies_mapf import Generated, solvable_scenarios

from robomove import validate
from robomove.anyangle.planner import AnyAnglePlanner
from robomove.errors import PlanningError
from robomove.model import Block, Robot, Scenario, Wall
from robomove.planners import lattice
from robomove.planners.base import Planner, Problem, RobotState
from robomove.resources import bundled_scenarios
from robomove.simulate import simulate
from robomove.verify import verify

FAST = settings(max_examples=50)


def lattice_planner(name: str, *, refine: float | None = None) -> Planner:
    """A lattice planner in the any-angle wrapper, without the diagonal first attempt that
    robomove.planners.get_planner puts in between (tests/test_diagonal.py covers that)."""
    cls = {
        "prioritized": lattice.PrioritizedPlanner,
        "lacam": lattice.LacamPlanner,
        "hybrid": lattice.HybridPlanner,
    }[name]
    return AnyAnglePlanner(cls(refine=refine))


def _run(
    scenario: Scenario, planner: str
) -> tuple[str, tuple[str, ...], list[str], dict[str, object]]:
    assert validate.check(scenario) == [], validate.check(scenario)
    # a generous horizon: the property is about arriving, not about the default time bound
    out = simulate(
        scenario,
        lattice_planner(planner),
        horizon=1e5,
        time_limit=20.0,
        rng=np.random.default_rng(0),
    )
    violations = [f"{v.kind} {v.subjects} at {v.time:g}" for v in verify(scenario, out.trajectory)]
    return out.status, out.not_arrived, violations, dict(out.stats)


@pytest.mark.slow
@FAST
@given(solvable_scenarios(), st.sampled_from(["hybrid", "lacam"]))
def test_complete_planners_solve_solvable_scenarios(gen: Generated, planner: str) -> None:
    status, not_arrived, violations, stats = _run(gen.scenario, planner)
    assert violations == []
    assert status == "solved", (status, not_arrived, stats)
    assert not_arrived == ()
    if planner == "hybrid":
        assert stats["path"] in ("prioritized", "lacam")
    else:
        assert stats["path"] == "lacam"


@pytest.mark.slow
@FAST
@given(solvable_scenarios())
def test_prioritized_is_clean_whatever_it_says(gen: Generated) -> None:
    status, not_arrived, violations, _stats = _run(gen.scenario, "prioritized")
    assert violations == []
    if status == "solved":
        assert not_arrived == ()


@settings(max_examples=40)
@given(
    st.one_of(
        solvable_scenarios(max_robots=12, events="remove"),
        solvable_scenarios(max_robots=12, events="add"),
    ),
    st.sampled_from(["hybrid", "lacam"]),
)
@pytest.mark.slow
def test_events_keep_runs_solved_and_clean(gen: Generated, planner: str) -> None:
    status, not_arrived, violations, stats = _run(gen.scenario, planner)
    assert violations == []
    assert status == "solved", (status, not_arrived, stats)


@settings(max_examples=40)
@given(
    solvable_scenarios(max_robots=12, events="any"),
    st.sampled_from(["hybrid", "lacam", "prioritized"]),
)
@pytest.mark.slow
def test_walls_and_blocks_added_while_running_stay_clean(gen: Generated, planner: str) -> None:
    """Added walls and blocks may shut robots in, so arriving is not promised; safety is."""
    _status, _not_arrived, violations, _stats = _run(gen.scenario, planner)
    assert violations == []


def _problem(scenario: Scenario) -> Problem:
    states = tuple(
        RobotState(r, r.start, 0.0, scenario.speed_of(r)) for r in scenario.priority_order()
    )
    return Problem(scenario, 0.0, states, scenario.walls, scenario.blocks, 1e6)


@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_two_robots_cannot_pass_in_a_one_wide_dead_end(planner: str) -> None:
    # a corridor one robot wide, closed at both ends: the robots would have to swap
    sc = Scenario(
        workspace=((0, 0), (100, 0), (100, 20), (0, 20)),
        robots=(Robot("a", (0, 0), (80, 0)), Robot("b", (80, 0), (0, 0))),
    )
    t0 = time.monotonic()
    res = lattice_planner(planner).plan(
        _problem(sc), deadline=time.monotonic() + 30, rng=np.random.default_rng(0)
    )
    assert time.monotonic() - t0 < 10  # reported, not hung (the bound is generous on purpose)
    if planner == "prioritized":
        assert res.status == "incomplete"
        assert res.unplanned
    else:
        assert res.status == "infeasible"
        assert res.stats["path"] == "lacam"


def _sealed_room() -> Scenario:
    """Robot "in" has its goal inside a room sealed by walls; "other" can reach its own."""
    room = Wall("room", ((100, 60), (160, 60), (160, 120), (100, 120), (100, 60)))
    return Scenario(
        workspace=((0, 0), (200, 0), (200, 200), (0, 200)),
        walls=(room,),
        robots=(Robot("in", (0, 0), (120, 80)), Robot("other", (0, 20), (40, 180))),
    )


@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_goal_in_a_sealed_room_is_infeasible_and_named(planner: str) -> None:
    sc = _sealed_room()
    res = lattice_planner(planner).plan(
        _problem(sc), deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert res.status == "infeasible"
    assert "in" in res.unplanned and "other" not in res.unplanned
    assert "robot(s) in" in res.message
    # the other robot still gets where it is going
    _times, xy = res.tracks["other"]
    assert xy[-1].tolist() == [40.0, 180.0]


def test_blocked_leg_names_the_robot_and_hints() -> None:
    sc = Scenario(
        workspace=((0, 0), (200, 0), (200, 200), (0, 200)),
        walls=(Wall("w", ((30, 0), (30, 100))),),
        robots=(Robot("lost", (32, 40), (100, 100)),),  # rounds to (40, 40): fine
    )
    res = lattice_planner("hybrid").plan(
        _problem(sc), deadline=time.monotonic() + 5, rng=np.random.default_rng(0)
    )
    assert res.status == "solved"
    # (49, 9) rounds to (40, 0); both squares are clear, but the diagonal leg sweeps the chip
    bad = Scenario(
        workspace=sc.workspace,
        walls=(Wall("chip", ((62, 5), (66, 7))),),
        robots=(Robot("lost", (49, 9), (100, 100)),),
    )
    assert validate.check(bad) == []
    with pytest.raises(PlanningError, match=r"robot lost: .* from its start \(49, 9\).*`grid`"):
        lattice_planner("hybrid").plan(
            _problem(bad), deadline=time.monotonic() + 5, rng=np.random.default_rng(0)
        )
    out_of_reach = Scenario(
        workspace=sc.workspace,
        walls=(Wall("chip", ((62, 5), (66, 7))),),
        robots=(Robot("lost", (100, 100), (49, 9)),),
    )
    with pytest.raises(PlanningError, match=r"robot lost: .* from its goal \(49, 9\)"):
        lattice_planner("lacam").plan(
            _problem(out_of_reach), deadline=time.monotonic() + 5, rng=np.random.default_rng(0)
        )


def test_tracks_start_at_ready_and_stats_are_reported() -> None:
    sc = Scenario(
        workspace=((0, 0), (200, 0), (200, 100), (0, 100)),
        blocks=(Block("b", (60, 20), (40, 40)),),
        robots=(Robot("a", (0, 0), (180, 80)), Robot("b", (180, 0), (0, 80), speed=35)),
    )
    states = (
        RobotState(sc.robots[0], (0.0, 0.0), 1.5, 20.0),
        RobotState(sc.robots[1], (180.0, 0.0), 2.0, 35.0),
    )
    pb = Problem(sc, 1.0, states, sc.walls, sc.blocks, 1e6)
    res = lattice_planner("hybrid").plan(
        pb, deadline=time.monotonic() + 5, rng=np.random.default_rng(0)
    )
    assert res.status == "solved"
    for st_ in states:
        times, xy = res.tracks[st_.robot.name]
        assert times[0] == st_.ready and tuple(xy[0]) == st_.position
        assert times[1] >= 2.0  # nobody moves before the last robot is ready
    # LaCAM's first plan is optimal here: no candidate to try
    assert res.stats["path"] == "lacam" and res.stats["prioritized"] == "skipped"
    assert int(res.stats["sum_of_costs"]) >= int(res.stats["lower_bound"]) == 26
    assert int(res.stats["makespan"]) >= 13


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["prioritized", "lacam", "hybrid"])
def test_every_bundled_scenario_is_checker_clean(planner: str) -> None:
    from robomove.dsl import load

    for path in bundled_scenarios():
        sc = load(path)
        out = simulate(sc, lattice_planner(planner), time_limit=20.0, rng=np.random.default_rng(0))
        assert verify(sc, out.trajectory) == [], path


@pytest.mark.parametrize("planner", ["hybrid", "lacam"])
def test_an_unreachable_goal_stays_reported_when_the_search_runs_out(
    planner: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A goal known to be unreachable is reported as infeasible even if LaCAM then times out."""
    from robomove.mapf.graph import MapfResult
    from robomove.planners import lattice

    def out_of_time(*args: object, **kwargs: object) -> MapfResult:
        return MapfResult("timeout", None, message="deadline reached")

    monkeypatch.setattr(lattice, "_lacam", out_of_time)
    monkeypatch.setattr(lattice, "solve_prioritized", out_of_time)  # hybrid falls back at once
    sc = _sealed_room()
    res = lattice_planner(planner).plan(
        _problem(sc), deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert res.status == "infeasible"
    assert "robot(s) in" in res.message and "deadline reached" in res.message


@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_a_block_raised_over_a_goal_makes_that_robot_infeasible_not_the_run_an_error(
    planner: str,
) -> None:
    from robomove import dsl
    from robomove.simulate import simulate
    from robomove.verify import verify

    sc = dsl.parse(
        "workspace 200 x 200\n"
        "robot a (0,0) -> (180,180)\n"
        "robot b (0,40) -> (180,40)\n"
        "at 2 add block k (160,160) 40 x 40\n"
    )
    out = simulate(sc, lattice_planner(planner), time_limit=20, rng=np.random.default_rng(0))
    assert out.status == "infeasible"
    assert "a" in out.not_arrived and "b" not in out.not_arrived
    assert verify(sc, out.trajectory) == []


@pytest.mark.slow
def test_hybrid_refines_its_first_plan_and_reports_both() -> None:
    from robomove.benchmark.mapimport import import_movingai
    from robomove.planners.lattice import HybridPlanner

    sc = import_movingai(
        MOVINGAI / "random-32-32-10.map", MOVINGAI / "random-32-32-10-random-1.scen", agents=60
    )
    out = simulate(sc, HybridPlanner(), time_limit=20.0, rng=np.random.default_rng(0))
    assert out.status == "solved" and verify(sc, out.trajectory) == []
    st_ = out.stats
    first, final, lb = (int(st_[k]) for k in ("first_sum_of_costs", "sum_of_costs", "lower_bound"))
    assert lb <= final < first  # 60 robots on this map: the first plan is never optimal
    assert st_["refine_stop"] in ("stalled", "lower_bound", "effort", "deadline")
    assert int(st_["refine_iterations"]) > 0
    assert float(st_["first_plan_seconds"]) > 0.0 and 0.0 < float(st_["refine_seconds"]) <= 20.0
    off = simulate(sc, HybridPlanner(refine=0), time_limit=20.0, rng=np.random.default_rng(0))
    assert off.status == "solved" and verify(sc, off.trajectory) == []
    assert "refine_seconds" not in off.stats
    assert off.stats["sum_of_costs"] == off.stats["first_sum_of_costs"] == first


def test_only_hybrid_refines_by_default() -> None:
    sc = Scenario(
        workspace=((0, 0), (200, 0), (200, 100), (0, 100)),
        robots=(Robot("a", (0, 0), (180, 80)), Robot("b", (180, 0), (0, 80))),
    )
    for name in ("prioritized", "lacam"):
        out = simulate(sc, lattice_planner(name), time_limit=5.0, rng=np.random.default_rng(0))
        assert out.status == "solved" and "refine_seconds" not in out.stats
        assert out.stats["sum_of_costs"] == out.stats["first_sum_of_costs"]


def test_hybrid_tries_no_candidate_when_goals_in_a_corridor_block_the_others() -> None:
    """Robots in a row, each bound past the others' goals in a one-cell corridor: LaCAM plans
    them, and the outlook rule rules the prioritized candidate out without a search."""
    robots = tuple(Robot(f"r{k}", (20.0 * k, 0.0), (20.0 * (k + 7), 0.0)) for k in range(7))
    sc = Scenario(workspace=((0, 0), (280, 0), (280, 20), (0, 20)), robots=robots)
    states = tuple(RobotState(r, r.start, 0.0, 20.0) for r in robots)
    pb = Problem(sc, 0.0, states, sc.walls, sc.blocks, 1e6)
    res = lattice_planner("hybrid").plan(
        pb, deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    assert res.status == "solved"
    assert res.stats["path"] == "lacam" and res.stats["prioritized"] == "skipped"
    assert res.stats["prioritized_expanded"] == 0
