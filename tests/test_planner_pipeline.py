"""The lattice planners through the whole pipeline: plans are not cut by the simulator's
horizon, random solvable scenarios (off-lattice starts and goals, half-pitch robots, mixed
speeds) are solved checker-clean, a fixed seed without refinement gives the same trajectory
twice, MovingAI maps imported with half-cell robots are planned checker-clean, and a block
removed after a timeout is no violation."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI
from strategies_mapf import Generated, solvable_scenarios

from robomove.benchmark.mapimport import movingai_to_scenario
from robomove.benchmark.movingai import read_map, read_scen
from robomove.dsl import load
from robomove.model import Robot, Scenario
from robomove.planners import get_planner
from robomove.planners.base import PlanResult, Problem
from robomove.planners.roadmap import build_lattice
from robomove.simulate import simulate
from robomove.verify import verify

# --------------------------------------------------------------------------- helpers


# --------------------------------------------------------------------------- the horizon


def _crowded_square() -> Scenario:
    """A 3 x 3 lattice (pitch 20, robots 15: the strict rule) with seven robots: solvable
    (a 2-connected grid that is not a cycle, two free nodes), but LaCAM's first plans are
    long (makespan 21..56 steps over seeds 0..5, lower bound 11 robot-steps in all)."""
    trips = [  # (name, start, goal, priority)
        ("r0", (0, 0), (0, 0)),
        ("r1", (20, 0), (20, 20)),
        ("r2", (40, 0), (40, 20)),
        ("r3", (0, 20), (20, 0)),
        ("r4", (20, 40), (40, 0)),
        ("r5", (20, 20), (0, 20)),
        ("r6", (40, 20), (0, 40)),
    ]
    robots = tuple(
        Robot(name, (float(s[0]), float(s[1])), (float(g[0]), float(g[1])), priority=p)
        for (name, s, g), p in zip(trips, [0, 0, 0, 0, 0, 2, 1], strict=True)
    )
    return Scenario(
        workspace=((0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)),
        robots=robots,
        robot_size_setting=15.0,
        grid_setting=20.0,
    )


@pytest.mark.slow
def test_crowded_plan_is_not_cut_by_the_horizon() -> None:
    # the default horizon is (7 + 2) * (60 + 60) / 20 = 54 s and LaCAM's plan with seed 0 ends
    # after it: the default horizon does not cut a finished plan (an explicit one does, and
    # says so)
    sc = _crowded_square()
    out = simulate(
        sc, get_planner("lacam", refine=0.0), time_limit=10.0, rng=np.random.default_rng(0)
    )
    assert verify(sc, out.trajectory) == []
    assert out.status == "solved", (out.trajectory.end_time, out.messages)


@pytest.mark.slow
def test_crowded_plan_is_solved_when_the_horizon_allows() -> None:
    # the same plan, given time: the planner's answer is right, only the cut is wrong
    sc = _crowded_square()
    out = simulate(
        sc,
        get_planner("lacam", refine=0.0),
        time_limit=10.0,
        horizon=1000.0,
        rng=np.random.default_rng(0),
    )
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory) == []


@pytest.mark.slow
def test_an_explicit_horizon_cuts_the_plan_and_says_so() -> None:
    # a horizon the user gives still cuts the run, and the messages say why
    sc = _crowded_square()
    out = simulate(
        sc,
        get_planner("lacam", refine=0.0),
        time_limit=10.0,
        horizon=20.0,
        rng=np.random.default_rng(0),
    )
    assert out.status == "incomplete" and out.trajectory.end_time == 20.0
    assert any("horizon (20 s) ended the run" in m for m in out.messages), out.messages


# --------------------------------------------------------------------------- the pipeline


@pytest.mark.slow
@settings(max_examples=60)
@given(solvable_scenarios(max_robots=14), st.sampled_from(["hybrid", "lacam"]), st.booleans())
def test_pipeline_solves_checker_clean(generated: Generated, planner: str, refine: bool) -> None:
    sc = generated.scenario
    assert isinstance(sc, Scenario)
    kw = {} if refine else {"refine": 0.0}
    out = simulate(
        sc,
        get_planner(planner, **kw),
        time_limit=10.0,
        horizon=10_000.0,
        rng=np.random.default_rng(1),
    )
    assert verify(sc, out.trajectory) == []
    assert out.status == "solved", out.messages
    assert not out.not_arrived


@pytest.mark.slow
@settings(max_examples=60)
@given(solvable_scenarios(max_robots=20, off_lattice=False), st.sampled_from(["hybrid", "lacam"]))
def test_pipeline_with_half_pitch_robots(generated: Generated, planner: str) -> None:
    # robots shrunk to half the pitch after the draw: every move that was clear stays clear
    # and the rules only relax (right-angle following), so the known plan still exists
    sc = replace(generated.scenario, robot_size_setting=10.0)
    assert build_lattice(sc, sc.walls, sc.blocks).graph.right_angle_follow
    out = simulate(
        sc, get_planner(planner), time_limit=10.0, horizon=10_000.0, rng=np.random.default_rng(2)
    )
    assert verify(sc, out.trajectory) == []
    assert out.status == "solved", out.messages


@pytest.mark.slow
@settings(max_examples=20)
@given(
    solvable_scenarios(max_robots=10, events="remove"),
    st.sampled_from(["hybrid", "lacam", "prioritized"]),
)
def test_fixed_seed_without_refinement_is_deterministic(generated: Generated, planner: str) -> None:
    sc = generated.scenario
    assert isinstance(sc, Scenario)
    runs = [
        simulate(
            sc, get_planner(planner, refine=0.0), time_limit=10.0, rng=np.random.default_rng(7)
        ).trajectory.dumps()
        for _ in range(2)
    ]
    assert runs[0] == runs[1]


@pytest.mark.parametrize(
    "name,agents", [("maze-32-32-2", 20), ("room-32-32-4", 40), ("empty-8-8", 32)]
)
@pytest.mark.slow
def test_half_cell_robots_on_movingai_maps(name: str, agents: int) -> None:
    grid = read_map(MOVINGAI / f"{name}.map")
    scen = read_scen(MOVINGAI / f"{name}-random-1.scen")
    sc = movingai_to_scenario(grid, scen, agents=agents, robot_size=10.0, cell=20.0)
    graph = build_lattice(sc, sc.walls, sc.blocks).graph
    assert graph.right_angle_follow
    out = simulate(sc, get_planner("hybrid"), time_limit=10.0, rng=np.random.default_rng(0))
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory) == []
    stats = out.stats
    if "sum_of_costs" in stats and "lower_bound" in stats:
        assert float(stats["sum_of_costs"]) >= float(stats["lower_bound"])


class _TimesOutFrom:
    """The hybrid planner until simulated time `t_out`, then out of time at every replan."""

    name = "times-out-later"

    def __init__(self, t_out: float) -> None:
        self.t_out = t_out
        self.inner = get_planner("hybrid", refine=0.0)

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        if problem.time >= self.t_out:
            return PlanResult("timeout", {}, message="no time")
        return self.inner.plan(problem, deadline=deadline, rng=rng)


def test_block_removed_after_a_timeout_is_not_a_violation(tmp_path: Path) -> None:
    # a block raised before a timeout and removed by an event after the run's end is listed
    # as standing until the end, not as standing after its removal
    path = tmp_path / "late.rmv"
    path.write_text(
        "workspace 200 x 200\ngrid 20\nrobot a (0,0) -> (180,180)\n"
        "at 2 add block k (100,0) 20 x 20\nat 4 remove block k\n"
    )
    sc = load(path)
    out = simulate(sc, _TimesOutFrom(2.0), time_limit=5.0)
    assert out.status == "timeout"
    assert out.trajectory.end_time < 4.0
    assert verify(sc, out.trajectory) == []
