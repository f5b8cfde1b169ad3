"""Independent review of session 3's planner changes (issue 5): regressions and properties.

Each test could fail. The first one is a bug found by the review (it fails today); the others
pin behaviour the review checked and found right, so that the changes still being made to
prioritized.py, lattice.py and lacam.py keep it:

- a plan a solver returns for a crowded but solvable scenario is cut by simulate's horizon
  (robomove.simulate.default_horizon), so the run ends "incomplete" with robots that never
  arrive and no message saying why (`test_crowded_plan_is_not_cut_by_the_horizon`);
- refine's `retime`, `unloop` and `tighten` keep any valid plan valid under both rule sets
  and never make a robot arrive later (random valid plans: random walks of joint moves,
  including trains, rotations and robots parked on nodes that others cross later);
- `solve_lacam` is complete on tiny graphs (breadth-first search over joint configurations
  decides the truth), `solve_prioritized` never claims a plan that does not exist;
- rotations: four robots turning round a 2 x 2 block are one step under the standard rules
  (pitch >= 2 x size) and impossible under the strict rule, through the whole pipeline;
- the continuous pipeline with robots half a pitch wide (right-angle following), mixed speeds
  and off-lattice starts and goals: hybrid and lacam solve, the checker finds nothing;
- with refinement off a fixed seed gives the same trajectory twice;
- `--robot-fill 0.5` scenarios of the MovingAI maps (mapimport with ``cell = 2 x size``) are
  planned checker-clean with a sum of costs no lower than the lower bound.
"""

from __future__ import annotations

import itertools
import random
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI
from strategies_mapf import Generated, random_walk_plan, solvable_scenarios

from robomove.dsl import load
from robomove.mapf.conflict import plan_violations, step_violations
from robomove.mapf.graph import GridGraph, IntArray
from robomove.mapf.lacam import solve_lacam
from robomove.mapf.prioritized import solve_prioritized
from robomove.mapf.refine import retime, tighten, unloop
from robomove.mapimport import movingai_to_scenario
from robomove.model import Robot, Scenario
from robomove.movingai import read_map, read_scen
from robomove.planners import get_planner
from robomove.planners.base import PlanResult, Problem
from robomove.planners.roadmap import build_lattice
from robomove.simulate import simulate
from robomove.verify import verify

# --------------------------------------------------------------------------- helpers


def _walk_plan(graph: GridGraph, starts: list[int], steps: int, rnd: random.Random) -> IntArray:
    """A valid plan (steps+1, n): random joint moves, movers that break a rule made to wait."""
    return np.asarray(random_walk_plan(graph, starts, steps, rnd), dtype=np.int64)


def _arrivals(paths: IntArray, goals: IntArray) -> list[int]:
    """Each agent's final-arrival step (the first step after which it stays at its goal)."""
    out = []
    for i in range(paths.shape[1]):
        t = len(paths) - 1
        while t > 0 and paths[t - 1, i] == goals[i]:
            t -= 1
        out.append(t)
    return out


def _feasible(graph: GridGraph, starts: list[int], goals: list[int]) -> bool:
    """Whether a plan exists: breadth-first search over joint configurations (tiny only)."""
    nbr = graph.neighbors.tolist()
    start, goal = tuple(starts), tuple(goals)
    seen = {start}
    frontier = [start]
    while frontier:
        nxt_frontier = []
        for q in frontier:
            if q == goal:
                return True
            options = [[v, *[w for w in nbr[v] if w >= 0]] for v in q]
            for nxt in itertools.product(*options):
                if nxt in seen or len(set(nxt)) < len(nxt):
                    continue
                if step_violations(graph, np.asarray(q), np.asarray(nxt)):
                    continue
                seen.add(nxt)
                nxt_frontier.append(nxt)
        frontier = nxt_frontier
    return False


@st.composite
def _graphs(draw: st.DrawFn, max_rows: int = 6, max_cols: int = 6) -> GridGraph:
    """A small grid with random blocked cells (every third kept) and either follow rule."""
    rows = draw(st.integers(1, max_rows))
    cols = draw(st.integers(2, max_cols))
    cells = rows * cols
    free = np.array(draw(st.lists(st.booleans(), min_size=cells, max_size=cells)))
    free = free.reshape(rows, cols) | (np.arange(cells).reshape(rows, cols) % 3 == 0)
    return GridGraph.from_free(free, right_angle_follow=draw(st.booleans()))


# --------------------------------------------------------------------------- the bug found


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


def test_crowded_plan_is_not_cut_by_the_horizon() -> None:
    # Was a bug (robomove/simulate.py default_horizon, with lacam.py's long first plans): the
    # horizon is (7 + 2) * (60 + 60) / 20 = 54 s, LaCAM's plan with seed 0 ends after it
    # (56 s at 10:45 UTC), so the run stops at 54 s with r1, r2 (and r4) short of their goals:
    # status "incomplete", messages only "not arrived: r1, r2". With horizon=1000 the same
    # plan is solved. Fixed by the lead: the default horizon no longer cuts a finished plan (an
    # explicit one does, and says so).
    sc = _crowded_square()
    out = simulate(
        sc, get_planner("lacam", refine=0.0), time_limit=10.0, rng=np.random.default_rng(0)
    )
    assert verify(sc, out.trajectory) == []
    assert out.status == "solved", (out.trajectory.end_time, out.messages)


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


def test_an_explicit_horizon_cuts_the_plan_and_says_so() -> None:
    # the lead's fix: a horizon the user gives still cuts the run, and the messages say why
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


# --------------------------------------------------------------------------- refine passes


@pytest.mark.slow
@settings(max_examples=300)
@given(_graphs(), st.randoms(use_true_random=False), st.integers(0, 40), st.integers(1, 14))
def test_tightening_keeps_random_plans_valid_and_no_later(
    graph: GridGraph, rnd: random.Random, steps: int, agents: int
) -> None:
    n = min(agents, graph.num_nodes)  # a crowd up to every node: trains and rotations
    starts = rnd.sample(range(graph.num_nodes), n)
    plan = _walk_plan(graph, starts, steps, rnd)
    goals = plan[-1].copy()
    before = _arrivals(plan, goals)
    for name, out in (
        ("retime", retime(graph, plan)),
        ("unloop", unloop(plan)),
        ("retime(unloop)", retime(graph, unloop(plan))),
        ("tighten", tighten(graph, plan, goals, time.monotonic() + 10.0)),
    ):
        assert plan_violations(graph, out) == [], name
        assert np.array_equal(out[0], plan[0]) and np.array_equal(out[-1], goals), name
        after = _arrivals(out, goals)
        assert all(a <= b for a, b in zip(after, before, strict=True)), (name, before, after)


# --------------------------------------------------------------------------- completeness


@pytest.mark.slow
@settings(max_examples=150)
@given(_graphs(max_rows=3, max_cols=4), st.randoms(use_true_random=False), st.integers(1, 3))
def test_lacam_is_complete_and_prioritized_honest_on_tiny_graphs(
    graph: GridGraph, rnd: random.Random, agents: int
) -> None:
    n = min(agents, graph.num_nodes)
    starts = rnd.sample(range(graph.num_nodes), n)
    goals = rnd.sample(range(graph.num_nodes), n)
    truth = _feasible(graph, starts, goals)
    res = solve_lacam(
        graph,
        np.asarray(starts),
        np.asarray(goals),
        deadline=time.monotonic() + 10.0,
        rng=np.random.default_rng(0),
    )
    assert res.status == ("solved" if truth else "infeasible"), res.message
    if res.paths is not None:
        assert plan_violations(graph, res.paths) == []
        assert res.paths[-1].tolist() == goals
    pri = solve_prioritized(
        graph, starts, goals, deadline=time.monotonic() + 10.0, rng=np.random.default_rng(0)
    )
    if pri.status == "solved":
        assert truth
    if pri.status == "infeasible":
        assert not truth, pri.message
    if pri.paths is not None:
        assert plan_violations(graph, pri.paths) == []


# --------------------------------------------------------------------------- rotations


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


# --------------------------------------------------------------------------- the pipeline


@pytest.mark.slow
@settings(max_examples=60, suppress_health_check=list(HealthCheck))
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
@settings(max_examples=60, suppress_health_check=list(HealthCheck))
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


@settings(max_examples=20, suppress_health_check=list(HealthCheck))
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
    # Was a bug, fixed by the lead (robomove/verify.py, obstacle presence): after 6acfff7 the
    # checker no longer judges
    # robot removals after the run's end, but a block raised before a timeout and removed by
    # an event after the end still gives "k still stands after its removal at 4 s": the run
    # ends at 2 s with k listed as (2, None), "until the end". Seen with the bundled
    # scenarios/doors.rmv: `simulate(load("scenarios/doors.rmv"), get_planner("hybrid"),
    # time_limit=0.03..0.05)` times out at 10-15 s and the crate (removed at 20 s) is reported.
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
