"""LNS refinement: valid plans stay valid, never get costlier, and wasteful ones get cheaper."""

from __future__ import annotations

import itertools
import time
from typing import Any
from unittest import mock

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI
from strategies_mapf import small_grid_graphs

from robomove.benchmark import movingai
from robomove.mapf.conflict import fast_plan_violations, plan_violations, step_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GridGraph
from robomove.mapf.lacam import sum_of_costs
from robomove.mapf.prioritized import PrioritizedOptions, solve_prioritized
from robomove.mapf.refine import (
    HEURISTICS,
    RefineOptions,
    RefineStats,
    _fits,
    _Lns,
    refine_plan,
    retime,
    stall_window,
    taboo_size,
    tighten,
    unloop,
)
from robomove.mapf.reservations import ReservationTable
from robomove.mapf.sipp import SippLimits, SippPolicy, SippQuery, sipp

Case = tuple[GridGraph, np.ndarray, np.ndarray]


@st.composite
def walked_plans(draw: st.DrawFn) -> Case:
    """A grid with random blocked cells and a plan made of random single-robot moves into
    nodes nobody occupies (valid under every conflict rule), with waits in between; the goals
    are where the walk ends. Such plans waste many steps, so there is much to refine."""
    g = draw(small_grid_graphs(max_side=7))
    n = draw(st.integers(1, max(1, min(8, g.num_nodes - 1))))
    q = draw(st.permutations(range(g.num_nodes)))[:n]
    rows_out = [list(q)]
    for _ in range(draw(st.integers(0, 30))):
        if draw(st.booleans()):
            i = draw(st.integers(0, n - 1))
            options = [int(w) for w in g.neighbors[q[i]] if w >= 0 and w not in q]
            if options:
                q[i] = draw(st.sampled_from(options))
        rows_out.append(list(q))
    paths = np.array(rows_out, dtype=np.int64)
    return g, paths, paths[-1].copy()


def refine(case: Case, seed: int = 0, **kw: Any) -> tuple[np.ndarray, RefineStats]:
    g, paths, goals = case
    res = refine_plan(
        g,
        paths,
        goals,
        deadline=time.monotonic() + 5.0,
        rng=np.random.default_rng(seed),
        options=RefineOptions(**kw),
    )
    return res.paths, res.stats


@pytest.mark.slow
@settings(max_examples=80)
@given(walked_plans(), st.integers(0, 2**16))
def test_refined_plans_are_valid_and_no_costlier(case: Case, seed: int) -> None:
    g, paths, goals = case
    assert plan_violations(g, paths) == []  # the generator's own promise
    out, stats = refine(case, seed, max_iterations=60, stall_iterations=30)
    assert plan_violations(g, out) == []
    assert out[0].tolist() == paths[0].tolist()
    assert out[-1].tolist() == goals.tolist()
    soc = sum_of_costs(out, goals)
    assert soc <= sum_of_costs(paths, goals)
    assert soc == stats.final_soc
    assert soc >= stats.lower_bound
    # the history starts at the input's cost and only ever falls, to the final cost
    costs = [c for _, c in stats.history]
    assert costs[0] == sum_of_costs(paths, goals)
    assert costs[-1] == soc
    assert all(a > b for a, b in itertools.pairwise(costs))
    assert stats.improved + stats.retimes == len(costs) - 1
    assert stats.iterations <= 60
    assert stats.stop_reason in ("lower_bound", "stalled", "iterations")


def test_needless_wait_is_removed() -> None:
    """One robot waits ten steps before its shortest path: the refined plan is optimal."""
    g = GridGraph.from_free(np.ones((4, 6), dtype=bool))
    start, goal = int(g.index[0, 0]), int(g.index[3, 5])
    straight = [int(g.index[0, c]) for c in range(6)] + [int(g.index[r, 5]) for r in (1, 2, 3)]
    paths = np.array([[start]] * 10 + [[v] for v in straight], dtype=np.int64)
    other = int(g.index[3, 0])  # a second robot parked out of the way
    paths = np.hstack([paths, np.full((len(paths), 1), other)])
    goals = paths[-1].copy()
    assert goals[0] == goal
    out, stats = refine((g, paths, goals))
    assert sum_of_costs(paths, goals) == 18
    assert sum_of_costs(out, goals) == 8
    assert stats.stop_reason == "lower_bound"
    assert plan_violations(g, out) == []


def _random_walk_plan(
    *, seed: int, rows: int, cols: int, robots: int, steps: int
) -> tuple[GridGraph, npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """An open grid and a plan in which, step after step, one random robot moves into a free
    neighbour (always valid); the goals are where the walk ends."""
    rng = np.random.default_rng(seed)
    g = GridGraph.from_free(np.ones((rows, cols), dtype=bool))
    q = rng.permutation(g.num_nodes)[:robots].tolist()
    out = [list(q)]
    for _ in range(steps):
        i = int(rng.integers(robots))
        options = [int(w) for w in g.neighbors[q[i]] if w >= 0 and w not in q]
        if options:
            q[i] = options[int(rng.integers(len(options)))]
        out.append(list(q))
    paths = np.array(out, dtype=np.int64)
    return g, paths, paths[-1].copy()


def test_crowded_detours_get_shorter() -> None:
    """Robots that wander before going home (a walked plan on a larger open grid) are brought
    much closer to their shortest paths, and the plan stays valid."""
    g, paths, goals = _random_walk_plan(seed=3, rows=8, cols=8, robots=12, steps=200)
    out, stats = refine((g, paths, goals), stall_iterations=200)
    before, after = sum_of_costs(paths, goals), sum_of_costs(out, goals)
    lb = stats.lower_bound
    assert after - lb < (before - lb) / 4
    assert fast_plan_violations(g, out) == []


def _corridor_plan() -> Case:
    """Two robots pass in a corridor with one side pocket (b ducks in while a passes): 14
    steps in all where the lower bound is 8, and no cheaper plan exists."""
    free = np.zeros((2, 5), dtype=bool)
    free[0, :] = True
    free[1, 2] = True
    g = GridGraph.from_free(free)
    a, b = int(g.index[0, 0]), int(g.index[0, 4])
    pocket = int(g.index[1, 2])
    mid = int(g.index[0, 2])
    c1, c3 = int(g.index[0, 1]), int(g.index[0, 3])
    rows = [
        [a, b],
        [c1, c3],
        [c1, mid],
        [c1, pocket],
        [mid, pocket],
        [c3, pocket],
        [b, mid],
        [b, c1],
        [b, a],
    ]
    paths = np.array(rows, dtype=np.int64)
    return g, paths, paths[-1].copy()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_stall_least_delayed_first_gets_one_more_window_in_random_order(seed: int) -> None:
    """Far from the lower bound (14 vs 8) neighbourhoods are replanned least delayed first;
    when that stalls, the search goes on for one more window in a random order, and only then
    stops: exactly two windows of iterations on a plan that cannot improve."""
    case = _corridor_plan()
    out, stats = refine(case, seed=seed, stall_iterations=40)
    assert (stats.initial_soc, stats.final_soc, stats.lower_bound) == (14, 14, 8)
    assert stats.stop_reason == "stalled"
    assert stats.iterations == 2 * 40
    assert stats.improved == 0
    assert plan_violations(case[0], out) == []


def test_the_order_is_least_delayed_first_only_far_from_the_lower_bound() -> None:
    """`_Lns.least_first`: above 1.5 times the lower bound until the search stalls in that
    order (`random_phase`), never at or below it."""
    g, paths, goals = _corridor_plan()
    dist = distance_table(g, goals)
    lns = _Lns(
        g,
        paths,
        goals,
        dist,
        np.random.default_rng(0),
        RefineOptions(expansions=100, search_weights=(1.5,)),
    )
    assert (lns.soc, lns.lb_sum) == (14, 8)
    assert lns.least_first()
    lns.soc = 13  # the rule reads the current sum of costs: above 1.5 x 8
    assert lns.least_first()
    lns.soc = 12  # at 1.5 x LB: a random order
    assert not lns.least_first()
    lns.soc = 14
    lns.random_phase = True  # stalled least delayed first: a random order from then on
    assert not lns.least_first()


def test_blocked_corridor_is_not_made_worse_and_stalls() -> None:
    """Two robots pass in a corridor with one side pocket: the plan cannot reach the lower
    bound, so the refinement ends by the stall rule (not the deadline) and keeps a valid plan."""
    g, paths, goals = _corridor_plan()
    assert plan_violations(g, paths) == []
    out, stats = refine((g, paths, goals), stall_iterations=40)
    assert stats.stop_reason == "stalled"
    assert sum_of_costs(out, goals) <= sum_of_costs(paths, goals)
    assert sum_of_costs(out, goals) > stats.lower_bound
    assert plan_violations(g, out) == []


class _LoadedClock:
    """A stand-in for the `time` module whose monotonic clock advances by a random amount at
    every reading, as on a machine under a varying load."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.now = 0.0

    def monotonic(self) -> float:
        self.now += float(self.rng.exponential(0.01))
        return self.now


def outcome(res: Any) -> tuple[list[list[int]], int, int, int, str, list[int]]:
    """Everything of a refinement that must not depend on the clock."""
    st_ = res.stats
    costs = [c for _, c in st_.history]
    return res.paths.tolist(), st_.final_soc, st_.iterations, st_.effort, st_.stop_reason, costs


@pytest.mark.slow
@settings(max_examples=40)
@given(walked_plans(), st.integers(0, 2**16), st.integers(0, 2**16))
def test_same_seed_same_plan_whatever_the_clock(case: Case, seed: int, clock: int) -> None:
    """Two refinements with one seed, one of them under a clock that jumps at random (a loaded
    machine), give the same plan, stop for the same reason after the same iterations and
    effort: only the deadline reads the clock."""
    g, paths, goals = case
    kw: dict[str, Any] = {
        "rng": np.random.default_rng(seed),
        "options": RefineOptions(max_iterations=400),
    }
    calm = refine_plan(g, paths, goals, deadline=time.monotonic() + 60, **kw)
    with mock.patch("robomove.mapf.refine.time", _LoadedClock(clock)):
        kw["rng"] = np.random.default_rng(seed)
        loaded = refine_plan(g, paths, goals, deadline=1e9, **kw)
    assert calm.stats.stop_reason != "deadline"
    assert outcome(calm) == outcome(loaded)


def movingai_case(map_name: str, agents: int) -> tuple[Case, np.ndarray]:
    """A MovingAI instance (scenario 1, first `agents`), its prioritized plan and distances."""
    grid = movingai.read_map(MOVINGAI / f"{map_name}.map")
    scen = movingai.read_scen(MOVINGAI / f"{map_name}-random-1.scen")
    g, starts, goals = movingai.instance(grid, scen, agents)
    dist = distance_table(g, goals)
    first = solve_prioritized(
        g,
        starts,
        goals,
        deadline=time.monotonic() + 30,
        rng=np.random.default_rng(0),
        distances=dist,
        options=PrioritizedOptions(partial=False),
    )
    assert first.paths is not None
    return (g, first.paths, goals), dist


@pytest.mark.slow
@pytest.mark.parametrize("agents", [10, 60])
def test_same_seed_same_plan_on_random_32_32_10(agents: int) -> None:
    """On random-32-32-10 from the prioritized plan, two calls with one seed and a generous
    deadline give identical plans, stopped by the rule (not the deadline), valid and no
    costlier; another seed may differ but is just as valid."""
    (g, paths, goals), dist = movingai_case("random-32-32-10", agents)
    runs = [
        refine_plan(
            g,
            paths,
            goals,
            deadline=time.monotonic() + 60,
            rng=np.random.default_rng(seed),
            distances=dist,
        )
        for seed in (7, 7, 8)
    ]
    assert outcome(runs[0]) == outcome(runs[1])
    for res in runs:
        assert res.stats.stop_reason in ("stalled", "lower_bound")
        assert fast_plan_violations(g, res.paths) == []
        assert sum_of_costs(res.paths, goals) == res.stats.final_soc
        assert res.stats.final_soc <= res.stats.initial_soc


def test_stall_window() -> None:
    """Four iterations per agent, at least 50, or `stall_iterations` when given."""
    assert stall_window(1) == 50
    assert stall_window(10) == 50
    assert stall_window(30) == 120
    assert stall_window(500) == 2000
    assert stall_window(1000, 400) == 400
    assert stall_window(10, 40) == 40
    assert stall_window(3, 0) == 1


def test_a_plan_that_cannot_improve_stops_after_the_window() -> None:
    """Ten robots whose plan is as good as refinement gets (the result of a refinement run to
    its stall) are given up after exactly the stall window of iterations without a gain: for
    few robots 50 iterations (the default planner refines every plan, so this must be quick)."""
    g, paths, goals = _random_walk_plan(seed=5, rows=4, cols=6, robots=10, steps=60)
    done, stats = refine((g, paths, goals), seed=1)
    if stats.stop_reason == "lower_bound":  # pragma: no cover - depends on the walk
        pytest.skip("the walk was refined to its lower bound")
    assert stats.stop_reason == "stalled"
    again, stats = refine((g, done, goals), seed=2)
    assert stats.stop_reason == "stalled"
    assert stats.improved == 0
    assert stats.iterations == stall_window(10) == 50
    # equally cheap neighbourhoods are accepted, so the paths may move but not cost more
    assert sum_of_costs(again, goals) == sum_of_costs(done, goals)
    assert fast_plan_violations(g, again) == []


def test_invalid_plans_raise() -> None:
    """Two robots swap places in one step: not a plan to refine."""
    g = GridGraph.from_free(np.ones((1, 3), dtype=bool))
    paths = np.array([[0, 1], [1, 0]], dtype=np.int64)
    with pytest.raises(InvalidInstance, match="not valid: step 0: swap"):
        refine_plan(
            g, paths, paths[-1], deadline=time.monotonic() + 1, rng=np.random.default_rng(0)
        )


def test_deadline_passed_returns_the_input() -> None:
    g = GridGraph.from_free(np.ones((3, 3), dtype=bool))
    paths = np.array([[0, 8], [0, 8], [1, 8]], dtype=np.int64)
    res = refine_plan(
        g, paths, paths[-1], deadline=time.monotonic() - 1, rng=np.random.default_rng(0)
    )
    assert res.stats.stop_reason == "deadline"
    assert res.stats.iterations == 0
    assert np.array_equal(res.paths, paths)


def test_no_agents() -> None:
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    empty = np.zeros((1, 0), dtype=np.int64)
    res = refine_plan(
        g, empty, np.zeros(0, np.int64), deadline=time.monotonic() + 1, rng=np.random.default_rng(0)
    )
    assert res.stats.stop_reason == "no_agents"
    assert res.paths.shape == (1, 0)


def test_malformed_plans_raise() -> None:
    g = GridGraph.from_free(np.ones((3, 3), dtype=bool))
    paths = np.array([[0, 8], [1, 8]], dtype=np.int64)
    with pytest.raises(InvalidInstance, match="last row"):
        refine_plan(
            g, paths, np.array([2, 8]), deadline=time.monotonic() + 1, rng=np.random.default_rng(0)
        )
    with pytest.raises(InvalidInstance, match="must be"):
        refine_plan(
            g,
            paths,
            np.array([1, 8, 3]),
            deadline=time.monotonic() + 1,
            rng=np.random.default_rng(0),
        )


def reference_arrival(g: GridGraph, others: np.ndarray, me: int, start: int, goal: int) -> int:
    """The earliest final arrival of agent `me` around the fixed paths of the others (a
    breadth-first search over (node, step), each step checked by robomove.mapf.graph), or -1."""
    last_visit = max([t for t in range(len(others)) if goal in others[t].tolist()], default=-1)
    horizon = len(others) + g.num_nodes + 2

    def at(t: int) -> np.ndarray:
        row: np.ndarray = others[min(t, len(others) - 1)]
        return row

    frontier = {start}
    for t in range(horizon):
        if goal in frontier and t > last_visit:
            return t
        nxt: set[int] = set()
        for v in frontier:
            for w in [v] + [int(x) for x in g.neighbors[v] if x >= 0]:
                prev = np.insert(at(t), me, v)
                new = np.insert(at(t + 1), me, w)
                if not step_violations(g, prev, new):
                    nxt.add(w)
        frontier = nxt
    return -1


@pytest.mark.slow
@settings(max_examples=60)
@given(walked_plans(), st.integers(0, 2**16), st.sampled_from([1.0, 1.2, 2.0]))
def test_refine_sipp_is_optimal_and_valid(case: Case, seed: int, weight: float) -> None:
    """With weight 1 the refinement's SIPP arrives exactly as early as a brute-force search
    around the other agents' paths; weighted, it is no earlier and its path is valid; the bound
    is exact (one step less finds nothing)."""
    g, paths, goals = case
    n = paths.shape[1]
    dist = distance_table(g, goals)
    world = ReservationTable(g, paths[0].tolist(), set())
    cols = paths.T.tolist()
    for i in range(n):
        world.reserve(i, cols[i])
    i = seed % n
    world.unreserve(i)
    others = np.delete(paths, i, axis=1)
    start, goal = cols[i][0], int(goals[i])
    best = reference_arrival(g, others, i, start, goal)
    h = dist[i].tolist()
    far = time.monotonic() + 60
    # the refinement's policy of robomove.mapf.sipp (no expansion budget)
    query = SippQuery(i, start, goal, h)
    policy = SippPolicy(ties="to_go", weight=weight)
    path = sipp(world, query, policy, SippLimits(far, 1 << 62, 10**9))
    if best < 0:
        assert path is None
        return
    assert path is not None
    assert path[0] == start and path[-1] == goal
    if weight == 1.0:
        assert len(path) - 1 == best
    assert len(path) - 1 >= best
    horizon = max(len(path), len(paths))
    full = np.vstack([paths, np.repeat(paths[-1:], horizon - len(paths), axis=0)])
    full[:, i] = path + [goal] * (horizon - len(path))
    assert plan_violations(g, full) == []
    assert sipp(world, query, policy, SippLimits(far, 1 << 62, best - 1)) is None


@st.composite
def joint_walk_plans(draw: st.DrawFn) -> Case:
    """A plan of random valid joint steps (all robots at once, following included when the
    rules allow it: `right_angle_follow` is drawn) with random waits in between; the goals are
    where it ends. Unlike `walked_plans`, robots enter nodes as others leave them."""
    g = draw(small_grid_graphs(max_side=6))
    g = GridGraph(g.index, g.cells, g.neighbors, draw(st.booleans()))
    n = draw(st.integers(1, max(1, min(8, g.num_nodes - 1))))
    cur = draw(st.permutations(range(g.num_nodes)))[:n]
    rnd = draw(st.randoms(use_true_random=False))
    nbr = g.neighbors.tolist()
    rows_out = [list(cur)]
    for _ in range(draw(st.integers(0, 25))):
        nxt = [rnd.choice([v, *[w for w in nbr[v] if w >= 0]]) for v in cur]
        while step_violations(g, np.asarray(cur), np.asarray(nxt)):
            movers = [i for i in range(n) if nxt[i] != cur[i]]
            i = rnd.choice(movers)
            nxt[i] = cur[i]
        rows_out.extend([list(nxt)] * draw(st.integers(1, 3)))
        cur = nxt
    paths = np.array(rows_out, dtype=np.int64)
    return g, paths, paths[-1].copy()


def _visits_of(paths: np.ndarray, i: int) -> tuple[list[int], list[int]]:
    """Agent i's nodes with waits collapsed, and the step of arrival at each."""
    col = paths[:, i].tolist()
    nodes, steps = [col[0]], [0]
    for t in range(1, len(col)):
        if col[t] != col[t - 1]:
            nodes.append(col[t])
            steps.append(t)
    return nodes, steps


def _arrivals_of(paths: np.ndarray, goals: np.ndarray) -> list[int]:
    return [
        max([t + 1 for t in range(len(paths)) if paths[t, i] != goals[i]], default=0)
        for i in range(paths.shape[1])
    ]


@pytest.mark.slow
@settings(max_examples=150)
@given(st.one_of(joint_walk_plans(), walked_plans()))
def test_retime_keeps_paths_and_order_and_is_never_later(case: Case) -> None:
    """`retime` keeps each robot's nodes, only ever moves an arrival earlier, and the plan stays
    valid under the graph's rules (with following allowed or not)."""
    g, paths, goals = case
    assert plan_violations(g, paths) == []
    out = retime(g, paths)
    assert plan_violations(g, out) == []
    assert out[0].tolist() == paths[0].tolist()
    assert out[-1].tolist() == goals.tolist()
    for i in range(paths.shape[1]):
        nodes, steps = _visits_of(paths, i)
        new_nodes, new_steps = _visits_of(out, i)
        assert new_nodes == nodes
        assert all(a <= b for a, b in zip(new_steps, steps, strict=True))
    assert len(out) <= len(paths)
    # a second pass finds nothing more: every wait left is forced by the order of visits
    assert retime(g, out).tolist() == out.tolist()


@pytest.mark.slow
@settings(max_examples=150)
@given(st.one_of(joint_walk_plans(), walked_plans()))
def test_unloop_and_tighten_stay_valid_and_never_later(case: Case) -> None:
    """`unloop` keeps the plan's length and validity and only removes round trips (each robot's
    nodes become a subsequence, no arrival at the goal later); `tighten` likewise."""
    g, paths, goals = case
    before = _arrivals_of(paths, goals)
    flat = unloop(paths)
    assert flat.shape == paths.shape
    assert plan_violations(g, flat) == []
    assert flat[-1].tolist() == goals.tolist()
    for i in range(paths.shape[1]):
        nodes = iter(_visits_of(paths, i)[0])
        assert all(v in nodes for v in _visits_of(flat, i)[0])  # a subsequence
    assert all(a <= b for a, b in zip(_arrivals_of(flat, goals), before, strict=True))
    tight = tighten(g, paths, goals, time.monotonic() + 60)
    assert plan_violations(g, tight) == []
    assert tight[0].tolist() == paths[0].tolist()
    assert tight[-1].tolist() == goals.tolist()
    assert all(a <= b for a, b in zip(_arrivals_of(tight, goals), before, strict=True))


@pytest.mark.parametrize("follow", [False, True])
def test_retime_follows_at_a_right_angle_only_when_allowed(follow: bool) -> None:
    """Robot 0 goes east out of the corner, robot 1 comes up into the corner from below four
    steps later than it could: retimed, robot 1 enters as robot 0 leaves (the standard rules)
    or one step after (strict rules: following at a right angle overlaps)."""
    g = GridGraph.from_free(np.ones((2, 3), dtype=bool), right_angle_follow=follow)
    corner, east, below = int(g.index[0, 0]), int(g.index[0, 1]), int(g.index[1, 0])
    rows = [[corner, below], [east, below]] + [[east, below]] * 4 + [[east, corner]]
    paths = np.array(rows, dtype=np.int64)
    out = retime(g, paths)
    assert out.tolist() == ([[corner, below], [east, corner]] if follow else [*rows[:2], rows[-1]])
    assert plan_violations(g, out) == []


@pytest.mark.parametrize("follow", [False, True])
def test_retime_keeps_a_side_step_and_its_rules(follow: bool) -> None:
    """Two robots trade places through a side cell. Retimed, robot 0 enters the middle as robot
    1 steps aside, and robot 1 comes back as robot 0 leaves, each in the same step with the
    standard rules; with the strict ones (both are right-angle follows) a step later."""
    free = np.zeros((2, 3), dtype=bool)
    free[0, :] = True
    free[1, 1] = True
    g = GridGraph.from_free(free, right_angle_follow=follow)
    a, m, b, side = (int(g.index[0, 0]), int(g.index[0, 1]), int(g.index[0, 2]), int(g.index[1, 1]))
    rows = [[a, m], [a, side], [a, side], [m, side], [b, side], [b, side], [b, m], [b, a]]
    paths = np.array(rows, dtype=np.int64)
    assert plan_violations(g, paths) == []
    out = retime(g, paths)
    assert plan_violations(g, out) == []
    if follow:
        assert out.tolist() == [[a, m], [m, side], [b, m], [b, a]]
    else:
        assert out.tolist() == [[a, m], [a, side], [m, side], [b, side], [b, m], [b, a]]


def test_unloop_lets_a_robot_stay_home() -> None:
    """A robot that leaves its goal and comes back with nobody passing meanwhile now stays;
    one whose node another robot visits meanwhile keeps its trip."""
    g = GridGraph.from_free(np.ones((1, 4), dtype=bool))
    v0, v1, v2, v3 = (int(g.index[0, c]) for c in range(4))
    paths = np.array([[v0, v3], [v1, v3], [v0, v3], [v0, v2], [v0, v3]], dtype=np.int64)
    out = unloop(paths)
    assert out[:, 0].tolist() == [v0] * 5
    assert out[:, 1].tolist() == [v3] * 5  # its trip to v2 and back: nobody else came by
    free = np.zeros((2, 3), dtype=bool)
    free[0, :] = True
    free[1, 1] = True
    g = GridGraph.from_free(free)
    a, m, b, side = (int(g.index[0, 0]), int(g.index[0, 1]), int(g.index[0, 2]), int(g.index[1, 1]))
    # robot 1 steps aside from m and back, robot 0 passes m meanwhile on its way from a to b
    rows = [[a, m], [a, side], [m, side], [b, side], [b, m]]
    busy = np.array(rows, dtype=np.int64)
    assert plan_violations(g, busy) == []
    assert unloop(busy).tolist() == busy.tolist()


@pytest.mark.slow
@settings(max_examples=120)
@given(st.one_of(joint_walk_plans(), walked_plans()), st.integers(0, 2**16))
def test_fits_agrees_with_the_rules(case: Case, seed: int) -> None:
    """`_fits` says yes to every agent's own path around the others of a valid plan, and for a
    path changed at random (a step replaced by a neighbour or a wait) it says yes exactly when
    the plan with that path passes robomove.mapf.graph's rules (reaching the goal for good)."""
    g, paths, goals = case
    n = paths.shape[1]
    world = ReservationTable(g, paths[0].tolist(), set())
    arrive = [max(a, 0) for a in _arrivals_of(paths, goals)]
    cols = paths.T.tolist()
    for k in range(n):
        world.reserve(k, cols[k][: arrive[k] + 1])
    i = seed % n
    own = world.unreserve(i)
    assert _fits(world, i, own)
    rng = np.random.default_rng(seed)
    path = list(own) + [own[-1]] * int(rng.integers(0, 3))
    t = int(rng.integers(1, len(path))) if len(path) > 1 else 0
    if t:
        options = [path[t - 1], *[int(w) for w in g.neighbors[path[t - 1]] if w >= 0]]
        path[t] = options[int(rng.integers(len(options)))]
        if (
            t + 1 < len(path)
            and path[t + 1] != path[t]
            and path[t + 1] not in options_of(g, path[t])
        ):
            path = path[: t + 1]
    while path[-1] != goals[i]:  # back to the goal the shortest way (the rest must still fit)
        dist = distance_table(g, goals[i : i + 1])[0]
        path.append(
            next(int(w) for w in g.neighbors[path[-1]] if w >= 0 and dist[w] < dist[path[-1]])
        )
    while len(path) > 1 and path[-2] == path[-1]:
        path.pop()
    horizon = max(len(path), len(paths))
    full = np.vstack([paths, np.repeat(paths[-1:], horizon - len(paths), axis=0)])
    full[:, i] = path + [path[-1]] * (horizon - len(path))
    fits = _fits(world, i, path)
    event(f"fits {fits}")
    assert fits == (plan_violations(g, full) == [])


def options_of(g: GridGraph, v: int) -> list[int]:
    """v and its neighbours."""
    return [v, *[int(w) for w in g.neighbors[v] if w >= 0]]


@pytest.mark.slow
@settings(max_examples=60)
@given(st.one_of(joint_walk_plans(), walked_plans()))
def test_bulk_load_builds_the_world_reserve_would(case: Case) -> None:
    """`_Lns.load` (the reservations rebuilt with numpy after a tightening) gives the same
    occupancy, busy times, parking and paths as reserving each agent's path one by one."""
    g, paths, goals = case
    n = paths.shape[1]
    dist = distance_table(g, goals)
    lns = _Lns(
        g,
        paths,
        goals,
        dist,
        np.random.default_rng(0),
        RefineOptions(expansions=100, search_weights=(1.5,)),
    )
    world = ReservationTable(g, paths[0].tolist(), set())
    arrive = _arrivals_of(paths, goals)
    cols = paths.T.tolist()
    for i in range(n):
        world.reserve(i, cols[i][: arrive[i] + 1])
    assert lns.world.occ == world.occ
    assert lns.world.busy == world.busy
    assert lns.world.parked_from == world.parked_from
    assert lns.world.paths == world.paths
    assert lns.world.pending == world.pending
    assert lns.cost == arrive
    assert lns.soc == sum(arrive)


def test_the_agent_based_heuristic_comes_back_to_the_most_delayed_after_its_short_taboo() -> None:
    """It starts from the most delayed agent not among its latest `taboo_size` choices: with
    the delays held still, the choices cycle through the taboo_size + 1 most delayed."""
    g, paths, goals = _random_walk_plan(seed=2, rows=12, cols=12, robots=60, steps=200)
    lns = _Lns(g, paths, goals, distance_table(g, goals), np.random.default_rng(0), RefineOptions())
    assert taboo_size(60) == 5
    lns.cost = [b + (100 - i if i < 20 else 0) for i, b in enumerate(lns.lb)]
    chosen = []
    for _ in range(12):
        lns.agent_based(4)
        chosen.append(lns.taboo_order[-1] if lns.taboo_order else -1)
    assert chosen == [0, 1, 2, 3, 4, 5, 0, 1, 2, 3, 4, 5]


def _held_at_goal_plan() -> Case:
    """Robot 0 goes from (0,0) to (1,2) (3 steps) but waits until robot 1, on its way along
    row 1 from (1,5) to (1,0) (5 steps, after 3 steps of waiting), has passed (1,2) at step 6:
    robot 0 arrives at step 8, held at its goal from step 3 to step 7."""
    g = GridGraph.from_free(np.ones((3, 6), dtype=bool))

    def at(r: int, c: int) -> int:
        return int(g.index[r, c])

    first = [at(0, 0)] * 6 + [at(0, 1), at(0, 2), at(1, 2)]
    second = [at(1, 5)] * 4 + [at(1, c) for c in (4, 3, 2, 1, 0)]
    paths = np.array([first, second], dtype=np.int64).T
    return g, paths, paths[-1].copy()


def test_the_goal_based_neighbourhood_is_the_robot_held_at_its_goal_and_those_there_after() -> None:
    """`_Lns.held_at_goal` counts the steps from a robot's earliest arrival to one after the
    last visit of its goal by another; `goal_based` takes the robot held longest, first, and
    then the robots at its goal from its earliest arrival on; it takes that robot again only
    once its cost or the steps it is held have changed (until then, the agent-based
    neighbourhood)."""
    g, paths, goals = _held_at_goal_plan()
    assert fast_plan_violations(g, paths) == []
    lns = _Lns(g, paths, goals, distance_table(g, goals), np.random.default_rng(0), RefineOptions())
    assert (lns.cost, lns.lb) == ([8, 8], [3, 5])
    assert (lns.held_at_goal(0), lns.held_at_goal(1)) == (4, 0)
    assert lns.goal_candidate() == 0
    assert lns.goal_based(2) == [0, 1]
    assert lns.goal_tried == {0: (8, 4)}
    assert lns.goal_candidate() == -1  # robot 0 taken in this situation, robot 1 not held
    with mock.patch.object(lns, "agent_based", return_value=[1, 0]) as agent_based:
        assert lns.goal_based(2) == [1, 0]  # the agent-based neighbourhood
    agent_based.assert_called_once_with(2)
    assert lns.goal_tried == {0: (8, 4)}
    lns.cost[0] = 7  # a new situation: a candidate again
    assert lns.goal_candidate() == 0
    assert lns.goal_based(1) == [0]  # a neighbourhood of one: the held robot alone


def test_a_goal_based_neighbourhood_is_replanned_with_its_held_robot_first() -> None:
    """Far from the lower bound (16 vs 8) a neighbourhood is replanned least delayed first,
    which would put robot 1 (delay 3) before robot 0 (delay 5); with `lead` the held robot is
    searched first, parks at its goal at once, and the other goes round it."""
    case = _held_at_goal_plan()
    g, paths, goals = case
    lns = _Lns(g, paths, goals, distance_table(g, goals), np.random.default_rng(0), RefineOptions())
    assert lns.least_first()
    searched: list[tuple[int, float]] = []
    real = sipp

    def spy(
        table: ReservationTable, query: SippQuery, policy: SippPolicy, limits: SippLimits
    ) -> list[int] | None:
        searched.append((query.agent, policy.weight))
        return real(table, query, policy, limits)

    with mock.patch("robomove.mapf.refine.sipp", spy):
        gain = lns.replan([0, 1], time.monotonic() + 5.0, 2.0, lead=True)
    # the held robot first and exactly, the other with the weight drawn
    assert searched == [(0, 1.0), (1, 2.0)]
    assert gain is not None and gain > 0
    assert lns.cost[0] == 3  # at its goal in its distance
    plan = lns.plan()
    assert fast_plan_violations(g, plan) == []
    assert sum_of_costs(plan, goals) == 16 - gain


def test_the_goal_based_neighbourhood_is_drawn_only_near_the_bound_and_with_a_candidate() -> None:
    """`_Lns.heuristic_weights`: while neighbourhoods are replanned least delayed first (above
    1.5 x LB, before a stall in that order) and while no held robot is left to take
    (`goal_candidate`) the goal-based heuristic has no weight; else its adaptive one."""
    g, paths, goals = _held_at_goal_plan()
    lns = _Lns(g, paths, goals, distance_table(g, goals), np.random.default_rng(0), RefineOptions())
    goal = HEURISTICS.index("goal")
    assert lns.least_first()
    weights = lns.heuristic_weights()
    assert weights[goal] == 0.0
    assert all(w > 0 for k, w in enumerate(weights) if k != goal)
    assert all(lns.choose(weights) != goal for _ in range(50))
    lns.random_phase = True
    assert lns.heuristic_weights() == lns.h_weights
    assert lns.h_weights[goal] > 0
    assert lns.goal_based(2) == [0, 1]  # the candidate that `heuristic_weights` found
    assert lns.heuristic_weights()[goal] == 0.0  # robot 0 taken, nobody else held
