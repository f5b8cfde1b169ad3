"""LaCAM: solved plans pass the checker; infeasible and unreachable cases end quickly."""

from __future__ import annotations

import dataclasses
import itertools
import random
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI
from strategies_mapf import small_grid_graphs

from robomove.benchmark import movingai
from robomove.mapf.conflict import fast_plan_violations, plan_violations, step_violations
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GridGraph
from robomove.mapf.instance import Instance
from robomove.mapf.lacam import LacamSettings, _Search, solve_lacam, sum_of_costs
from robomove.mapf.prioritized import solve_prioritized
from robomove.mapf.scatter import Scatter, ScatterSettings, _DetourScatter, build_scatter


def solve(
    g: GridGraph,
    starts: list[int],
    goals: list[int],
    seconds: float = 10.0,
    seed: int = 0,
    settings: LacamSettings | None = None,
) -> tuple[str, np.ndarray | None, str]:
    r = solve_lacam(
        g,
        np.array(starts, dtype=np.int64),
        np.array(goals, dtype=np.int64),
        deadline=time.monotonic() + seconds,
        rng=np.random.default_rng(seed),
        settings=settings,
    )
    return r.status, r.paths, r.message


def assert_valid(g: GridGraph, paths: np.ndarray, starts: list[int], goals: list[int]) -> None:
    assert paths[0].tolist() == starts
    assert paths[-1].tolist() == goals
    assert plan_violations(g, paths) == []


@st.composite
def solvable(draw: st.DrawFn) -> tuple[GridGraph, list[int], list[int]]:
    """A grid with random blocked cells, robots, and goals reached from the starts by random
    single-robot moves into free neighbours (always valid steps), so a plan exists."""
    g = draw(small_grid_graphs(max_side=6))
    n = draw(st.integers(1, max(1, min(8, g.num_nodes - 1))))
    starts = draw(st.permutations(range(g.num_nodes)))[:n]
    q = list(starts)
    for _ in range(draw(st.integers(0, 25))):
        i = draw(st.integers(0, n - 1))
        taken = set(q)
        options = [v for v in g.neighbors[q[i]].tolist() if v >= 0 and v not in taken]
        if options:
            q[i] = options[draw(st.integers(0, len(options) - 1))]
    return g, list(starts), q


@settings(max_examples=60)
@given(solvable(), st.integers(0, 3))
def test_solvable_instances_are_solved(
    case: tuple[GridGraph, list[int], list[int]], seed: int
) -> None:
    g, starts, goals = case
    status, paths, _ = solve(g, starts, goals, seed=seed)
    assert status == "solved"
    assert paths is not None
    assert_valid(g, paths, starts, goals)


def brute_force_feasible(g: GridGraph, starts: list[int], goals: list[int]) -> bool:
    """Breadth-first search over all joint configurations, steps judged by step_violations."""
    from itertools import product

    start, goal = tuple(starts), tuple(goals)
    seen = {start}
    frontier = [start]
    while frontier:
        nxt = []
        for q in frontier:
            options = [[u] + [v for v in g.neighbors[u].tolist() if v >= 0] for u in q]
            for q2 in product(*options):
                if q2 in seen or step_violations(g, np.array(q), np.array(q2)):
                    continue
                if q2 == goal:
                    return True
                seen.add(q2)
                nxt.append(q2)
        frontier = nxt
    return start == goal


@st.composite
def tiny(draw: st.DrawFn) -> tuple[GridGraph, list[int], list[int]]:
    rows = draw(st.integers(1, 3))
    cols = draw(st.integers(2, 3))
    cells = rows * cols
    free = np.array(draw(st.lists(st.booleans(), min_size=cells, max_size=cells)))
    free = free.reshape(rows, cols)
    free[0, :2] = True
    g = GridGraph.from_free(free, right_angle_follow=draw(st.booleans()))
    n = draw(st.integers(1, min(3, g.num_nodes)))
    starts = draw(st.permutations(range(g.num_nodes)))[:n]
    goals = draw(st.permutations(range(g.num_nodes)))[:n]
    return g, list(starts), list(goals)


@settings(max_examples=60)
@given(tiny())
def test_complete_on_tiny_graphs(case: tuple[GridGraph, list[int], list[int]]) -> None:
    """Solved exactly when a brute-force search finds a plan; infeasible otherwise."""
    g, starts, goals = case
    status, paths, _ = solve(g, starts, goals)
    feasible = brute_force_feasible(g, starts, goals)
    assert status == ("solved" if feasible else "infeasible")
    if paths is not None:
        assert_valid(g, paths, starts, goals)


def test_three_agents_rotate_in_a_square() -> None:
    # a sliding puzzle: the right-angle rule forbids rotating all at once
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    starts = [0, 1, 3]
    goals = [1, 3, 0]
    status, paths, _ = solve(g, starts, goals)
    assert status == "solved"
    assert paths is not None
    assert_valid(g, paths, starts, goals)


def test_full_square_cannot_rotate() -> None:
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    status, paths, message = solve(g, [0, 1, 3, 2], [1, 3, 2, 0])
    assert (status, paths) == ("infeasible", None)
    assert "no plan exists" in message
    # with right-angle following allowed the rotation is one step
    g2 = GridGraph.from_free(np.ones((2, 2), dtype=bool), right_angle_follow=True)
    status, paths, _ = solve(g2, [0, 1, 3, 2], [1, 3, 2, 0])
    assert status == "solved"
    assert paths is not None and len(paths) == 2
    assert_valid(g2, paths, [0, 1, 3, 2], [1, 3, 2, 0])


def test_dead_end_swap_is_infeasible() -> None:
    # a one-wide dead end: two robots inside must trade places, which nothing allows
    g = GridGraph.from_free(np.ones((1, 4), dtype=bool))
    t0 = time.monotonic()
    status, _, message = solve(g, [1, 2], [2, 1])
    assert status == "infeasible"
    assert "no plan exists" in message
    # the dead end off a T-junction, blocked by a third robot that must stay at the junction
    free = np.array([[True, True, True], [False, True, False], [False, True, False]])
    g2 = GridGraph.from_free(free)
    a, b, j = int(g2.index[1, 1]), int(g2.index[2, 1]), int(g2.index[0, 1])
    left, right = int(g2.index[0, 0]), int(g2.index[0, 2])
    status, _, _ = solve(g2, [a, b, left, right], [b, a, left, right])
    assert status == "infeasible"
    del j, right
    # with longer arms there is room to pass
    free3 = np.array(
        [[True] * 5, [False, False, True, False, False], [False, False, True, False, False]]
    )
    g3 = GridGraph.from_free(free3)
    a, b, left = int(g3.index[1, 2]), int(g3.index[2, 2]), int(g3.index[0, 0])
    status, paths, _ = solve(g3, [a, b, left], [b, a, left])
    assert status == "solved"
    assert paths is not None
    assert_valid(g3, paths, [a, b, left], [b, a, left])
    assert time.monotonic() - t0 < 5


def test_corridor_passing_with_a_side_pocket() -> None:
    free = np.array([[True, True, True, True, True], [False, False, True, False, False]])
    g = GridGraph.from_free(free)
    starts = [int(g.index[0, 0]), int(g.index[0, 4])]
    goals = starts[::-1]
    status, paths, _ = solve(g, starts, goals)
    assert status == "solved"
    assert paths is not None
    assert_valid(g, paths, starts, goals)


def test_goal_in_sealed_room_named_at_once() -> None:
    free = np.ones((5, 5), dtype=bool)
    free[2, :] = False  # a wall across the map
    g = GridGraph.from_free(free)
    starts = [int(g.index[0, 0]), int(g.index[0, 4])]
    goals = [int(g.index[0, 1]), int(g.index[4, 4])]
    status, paths, message = solve(g, starts, goals)
    assert (status, paths) == ("infeasible", None)
    assert "agent 1 cannot reach its goal" in message
    assert "(4, 0)" in message and "(4, 4)" in message


def test_same_goal_is_infeasible() -> None:
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    status, _, message = solve(g, [0, 1], [3, 3])
    assert status == "infeasible"
    assert "same goal" in message


def test_bad_input_raises() -> None:
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    with pytest.raises(InvalidInstance, match="same node"):
        solve(g, [0, 0], [1, 2])
    with pytest.raises(InvalidInstance, match="not a node"):
        solve(g, [0, 9], [1, 2])
    with pytest.raises(InvalidInstance, match="2 starts but 1 goals"):
        solve(g, [0, 1], [2])


def test_no_agents_and_already_there() -> None:
    g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    status, paths, _ = solve(g, [], [])
    assert status == "solved" and paths is not None and paths.shape == (1, 0)
    status, paths, _ = solve(g, [0, 3], [0, 3])
    assert status == "solved" and paths is not None and paths.tolist() == [[0, 3]]


def test_timeout_when_deadline_passed() -> None:
    g = GridGraph.from_free(np.ones((6, 6), dtype=bool))
    rng = np.random.default_rng(1)
    starts = rng.permutation(36)[:30]
    goals = rng.permutation(36)[:30]
    r = solve_lacam(g, starts, goals, deadline=time.monotonic() - 1, rng=rng)
    assert r.status == "timeout"
    assert r.paths is None


def test_sum_of_costs_counts_final_arrival() -> None:
    paths = np.array([[0, 5], [1, 5], [2, 4], [1, 5]])
    # agent 0 reaches 1 at step 1, leaves, returns at 3; agent 1 is back at 5 at step 3
    assert sum_of_costs(paths, np.array([1, 5])) == 6
    assert sum_of_costs(paths[:1], np.array([0, 5])) == 0


@pytest.mark.parametrize("agents", [8, 24, 32])
def test_empty_8_8(agents: int) -> None:
    grid = movingai.read_map(MOVINGAI / "empty-8-8.map")
    scen = movingai.read_scen(MOVINGAI / "empty-8-8-random-1.scen")
    g, starts, goals = movingai.instance(grid, scen, agents)
    r = solve_lacam(g, starts, goals, deadline=time.monotonic() + 20, rng=np.random.default_rng(0))
    assert r.status == "solved"
    assert r.paths is not None
    assert_valid(g, r.paths, starts.tolist(), goals.tolist())
    assert r.stats["sum_of_costs"] == sum_of_costs(r.paths, goals)
    assert int(r.stats["sum_of_costs"]) >= int(r.stats["lower_bound"])


@pytest.mark.slow
@pytest.mark.parametrize("right_angle_follow", [False, True])
def test_warehouse_aisles(right_angle_follow: bool) -> None:
    """One-wide aisles full of robots resting at their goals, trains meeting head-on: the
    case that needs LaCAM3's swap emulation for pushed agents too, and pending pulls."""
    grid = movingai.read_map(MOVINGAI / "warehouse-10-20-10-2-1.map")
    scen = movingai.read_scen(MOVINGAI / "warehouse-10-20-10-2-1-random-1.scen")
    g, starts, goals = movingai.instance(grid, scen, 300)
    g = dataclasses.replace(g, right_angle_follow=right_angle_follow)
    r = solve_lacam(g, starts, goals, deadline=time.monotonic() + 30, rng=np.random.default_rng(0))
    assert r.status == "solved"
    assert r.paths is not None
    assert np.array_equal(r.paths[0], starts) and np.array_equal(r.paths[-1], goals)
    assert fast_plan_violations(g, r.paths) == []


def test_push_chain_longer_than_the_recursion_limit() -> None:
    """A corridor full of robots that all have to move up: PIBT's push chain runs through
    more agents than Python's default recursion limit, which is restored afterwards."""
    limit = sys.getrecursionlimit()
    n = limit + 100
    g = GridGraph.from_free(np.ones((1, n + 2), dtype=bool))
    starts = np.arange(n, dtype=np.int64)
    goals = starts + 2
    r = solve_lacam(g, starts, goals, deadline=time.monotonic() + 30, rng=np.random.default_rng(0))
    assert r.status == "solved"
    assert r.paths is not None and len(r.paths) == 3  # everyone moves at once, twice
    assert fast_plan_violations(g, r.paths) == []
    assert sys.getrecursionlimit() == limit


@st.composite
def fixed_moves(draw: st.DrawFn) -> tuple[GridGraph, list[int], list[tuple[int, int]]]:
    """A grid, a configuration, and moves (agent, next node) for some of its agents."""
    rows = draw(st.integers(1, 4))
    cols = draw(st.integers(2, 4))
    g = GridGraph.from_free(
        np.ones((rows, cols), dtype=bool), right_angle_follow=draw(st.booleans())
    )
    n = draw(st.integers(1, g.num_nodes))
    q = list(draw(st.permutations(range(g.num_nodes)))[:n])
    who = draw(st.permutations(range(n)))[: draw(st.integers(1, n))]
    moves = []
    for a in who:
        options = [v for v in g.neighbors[q[a]].tolist() if v >= 0] + [q[a]]
        moves.append((a, draw(st.sampled_from(options))))
    return g, q, moves


@settings(max_examples=200)
@given(fixed_moves())
def test_constraint_pruning_matches_the_rules(
    case: tuple[GridGraph, list[int], list[tuple[int, int]]],
) -> None:
    """The search drops a constraint exactly when the agents it fixes already break a rule
    among themselves (so no step completing it can be valid)."""
    g, q, moves = case
    qa = np.array(q, dtype=np.int64)
    inst = Instance(g, qa, qa, np.zeros((len(q), g.num_nodes), dtype=np.int32))
    search = _Search(inst, np.random.default_rng(0), LacamSettings())
    key = qa.astype(np.int32).tobytes()
    who: tuple[int, ...] = ()
    where: tuple[int, ...] = ()
    for a, v in moves:
        ok = search.compatible(key, who, where, q[a], v)
        who, where = (*who, a), (*where, v)
        sub = list(who)
        expected = step_violations(g, qa[sub], np.array(where, dtype=np.int64)) == []
        assert ok == expected
        if not ok:
            break


@pytest.mark.slow
def test_anytime_is_no_worse() -> None:
    g = GridGraph.from_free(np.ones((4, 4), dtype=bool))
    starts = [0, 1, 2, 3, 4]
    goals = [15, 14, 13, 12, 11]
    first = solve_lacam(
        g,
        np.array(starts),
        np.array(goals),
        deadline=time.monotonic() + 5,
        rng=np.random.default_rng(0),
    )
    refined = solve_lacam(
        g,
        np.array(starts),
        np.array(goals),
        deadline=time.monotonic() + 1,
        rng=np.random.default_rng(0),
        settings=LacamSettings(anytime=True),
    )
    assert first.paths is not None and refined.paths is not None
    assert_valid(g, refined.paths, starts, goals)
    assert refined.stats["first_sum_of_costs"] == first.stats["sum_of_costs"]
    assert int(refined.stats["sum_of_costs"]) <= int(first.stats["sum_of_costs"])


def test_precomputed_distances_are_used() -> None:
    from robomove.mapf.distances import distance_table

    g = GridGraph.from_free(np.ones((3, 4), dtype=bool))
    starts, goals = np.array([0, 1, 2]), np.array([11, 10, 9])
    table = distance_table(g, goals)
    a = solve_lacam(
        g,
        starts,
        goals,
        deadline=time.monotonic() + 5,
        rng=np.random.default_rng(3),
        distances=table,
    )
    b = solve_lacam(g, starts, goals, deadline=time.monotonic() + 5, rng=np.random.default_rng(3))
    assert a.paths is not None and b.paths is not None
    assert a.paths.tolist() == b.paths.tolist()
    assert_valid(g, a.paths, starts.tolist(), goals.tolist())


settings_drawn = st.builds(
    LacamSettings,
    scatter=st.builds(
        ScatterSettings,
        margin=st.integers(0, 4),
        rounds=st.integers(1, 3),
        rounds_strict=st.integers(1, 3),
        enough=st.sampled_from([0.0, 0.5, 100.0]),
        crowded_strict=st.sampled_from([0.0, 0.5, 100.0]),
        crowded_first=st.sampled_from([0.0, 0.5, 100.0]),
        goal_weight=st.integers(0, 10),
    ),
    restart_rate=st.sampled_from([0.0, 0.001, 0.5, 1.0]),
)


@settings(max_examples=60)
@given(tiny(), settings_drawn)
def test_every_setting_is_complete(
    case: tuple[GridGraph, list[int], list[int]], opts: LacamSettings
) -> None:
    """The scatter's and the restarts' settings change the plans, never the verdict."""
    g, starts, goals = case
    status, paths, _ = solve(g, starts, goals, seed=0, settings=opts)
    assert status == ("solved" if brute_force_feasible(g, starts, goals) else "infeasible")
    if paths is not None:
        assert_valid(g, paths, starts, goals)


@settings(max_examples=30)
@given(solvable(), settings_drawn)
def test_every_setting_solves(
    case: tuple[GridGraph, list[int], list[int]], opts: LacamSettings
) -> None:
    g, starts, goals = case
    status, paths, _ = solve(g, starts, goals, seed=1, settings=opts)
    assert status == "solved"
    assert paths is not None
    assert_valid(g, paths, starts, goals)


def _instance(g: GridGraph, starts: list[int], goals: list[int]) -> Instance:
    from robomove.mapf.distances import distance_table

    goal_arr = np.array(goals, dtype=np.int64)
    return Instance(g, np.array(starts, dtype=np.int64), goal_arr, distance_table(g, goal_arr))


def _scatter(
    g: GridGraph, starts: list[int], goals: list[int], margin: int, rounds: int = 2, seed: int = 0
) -> Scatter:
    """LaCAM3's scatter paths with detours (margin > 0), never replaced by shortest ones."""
    settings = ScatterSettings(
        margin=margin,
        rounds=rounds,
        rounds_strict=rounds,
        crowded_strict=float("inf"),
        crowded_first=float("inf"),
    )
    inst = _instance(g, starts, goals)
    return build_scatter(inst, np.random.default_rng(seed), time.monotonic() + 30, settings)


@settings(max_examples=60)
@given(solvable(), st.integers(1, 6), st.integers(1, 3), st.integers(0, 3))
def test_scatter_paths_are_simple_walks_within_the_margin(
    case: tuple[GridGraph, list[int], list[int]], margin: int, rounds: int, seed: int
) -> None:
    g, starts, goals = case
    search = _scatter(g, starts, goals, margin, rounds, seed)
    dist = _instance(g, starts, goals).dist
    assert 1 <= search.rounds <= rounds
    # the paths kept are those of the round with the fewest meetings
    assert search.meetings == min(search.history)
    assert 0 <= search.retried <= len(starts) * (search.rounds - 1)
    for i, path in enumerate(search.paths):
        assert path[0] == starts[i] and path[-1] == goals[i]
        assert len(set(path)) == len(path)  # no node twice
        for u, v in itertools.pairwise(path):
            assert v in g.neighbors[u].tolist()
        assert len(path) - 1 <= int(dist[i, starts[i]]) + margin
    # PIBT's table: agent i at node u goes to the path's next node
    n_nodes = g.num_nodes
    table = dict(zip(search.keys.tolist(), search.dirs.tolist(), strict=True))
    for i, path in enumerate(search.paths):
        for u, v in itertools.pairwise(path):
            assert g.neighbors[u][table[i * n_nodes + u]] == v


@pytest.mark.parametrize("right_angle_follow", [False, True])
def test_scatter_detours_around_a_head_on_meeting(right_angle_follow: bool) -> None:
    """Two robots swap ends of the middle row of a 3 x 5 grid: the straight row is the only
    shortest path, so without a detour they meet head-on; with a margin of 2 one goes round."""
    g = GridGraph.from_free(np.ones((3, 5), dtype=bool), right_angle_follow=right_angle_follow)
    left, right = int(g.index[1, 0]), int(g.index[1, 4])
    search = _scatter(g, [left, right], [right, left], margin=2)
    assert search.meetings == 0
    lengths = sorted(len(p) - 1 for p in search.paths)
    assert lengths[0] >= 4 and lengths[1] == 6
    straight = _scatter(g, [left, right], [right, left], margin=1)
    assert straight.meetings > 0  # no detour fits in one step more


def test_scatter_cut_short_by_its_deadline_still_solves() -> None:
    """A scatter whose deadline has passed leaves agents without paths (PIBT then goes by
    distance alone); the search still solves the instance."""
    g = GridGraph.from_free(np.ones((4, 6), dtype=bool))
    starts, goals = [0, 1, 2, 3], [23, 22, 21, 20]
    inst = _instance(g, starts, goals)
    rng = np.random.default_rng(0)
    scatter = build_scatter(inst, rng, time.monotonic() - 1, ScatterSettings())
    assert scatter.paths == [[], [], [], []]
    assert len(scatter.keys) == 0
    search = _Search(inst, rng, LacamSettings())
    search.pibt.scatter = scatter
    out = search.run(time.monotonic() + 10, False, time.monotonic())
    assert out.status == "solved" and out.goal is not None
    assert out.first_paths is not None
    assert_valid(g, out.first_paths, starts, goals)


@pytest.mark.parametrize("right_angle_follow", [False, True])
def test_crowded_scatter_falls_back_to_shortest_paths(right_angle_follow: bool) -> None:
    """Without right-angle following, a scatter that leaves more meetings per agent than
    crowded_strict is replaced by the simplified one (shortest paths as tie-breaks);
    under the standard rules it is kept. Both plans pass the checker."""
    g = GridGraph.from_free(np.ones((3, 5), dtype=bool), right_angle_follow=right_angle_follow)
    left, right = int(g.index[1, 0]), int(g.index[1, 4])
    starts, goals = [left, right], [right, left]
    for crowded, expect in ((0.0, not right_angle_follow), (100.0, False)):
        opts = LacamSettings(scatter=ScatterSettings(margin=1, crowded_strict=crowded))
        r = solve_lacam(
            g,
            np.array(starts, dtype=np.int64),
            np.array(goals, dtype=np.int64),
            deadline=time.monotonic() + 10,
            rng=np.random.default_rng(0),
            settings=opts,
        )
        assert int(r.stats["scatter_meetings"]) > 0  # a margin of 1 cannot avoid the meeting
        assert ("scatter_crowded" in r.stats) == expect
        assert r.status == "solved" and r.paths is not None
        assert_valid(g, r.paths, starts, goals)


def test_scatter_without_time_share_leaves_the_search_to_distances() -> None:
    """A time share of 0 ends the scatter before its first path: no agent gets one, and the
    search still solves by distances alone."""
    g = GridGraph.from_free(np.ones((4, 6), dtype=bool))
    starts, goals = [0, 1, 2, 3], [23, 22, 21, 20]
    r = solve_lacam(
        g,
        np.array(starts, dtype=np.int64),
        np.array(goals, dtype=np.int64),
        deadline=time.monotonic() + 10,
        rng=np.random.default_rng(0),
        settings=LacamSettings(scatter=ScatterSettings(time_share=0.0)),
    )
    assert r.stats["scatter_rounds"] == 1 and r.stats["scatter_meetings"] == 0
    assert r.status == "solved" and r.paths is not None
    assert_valid(g, r.paths, starts, goals)


@pytest.mark.parametrize("right_angle_follow", [False, True])
def test_first_round_gives_up_once_crowded(right_angle_follow: bool) -> None:
    """Without right-angle following, the first round stops as soon as its meetings exceed
    crowded_first per agent (they only grow while agents are added): the later agents get no
    detour path and the simplified table takes over. Under the standard rules it goes on."""
    g = GridGraph.from_free(np.ones((1, 8), dtype=bool), right_angle_follow=right_angle_follow)
    starts, goals = [0, 1, 6, 7], [7, 6, 1, 0]  # two against two in one row: all meet
    inst = _instance(g, starts, goals)
    settings = ScatterSettings(margin=2, crowded_first=0.1)
    scatter = build_scatter(inst, np.random.default_rng(0), time.monotonic() + 10, settings)
    planned = [p for p in scatter.paths if p]
    if right_angle_follow:
        assert not scatter.crowded and len(planned) == 4
        return
    assert scatter.crowded and not scatter.detours
    assert scatter.rounds == 1 and len(scatter.history) == 1
    assert scatter.meetings > 0.1 * 4 and len(planned) < 4
    assert len(scatter.keys) > 0  # the simplified scatter's table
    wide = GridGraph.from_free(np.ones((3, 8), dtype=bool))  # the same in a 3 x 8 hall
    row = [int(v) for v in wide.index[1]]
    wide_starts, wide_goals = [row[0], row[1], row[6], row[7]], [row[7], row[6], row[1], row[0]]
    r = solve_lacam(
        wide,
        np.array(wide_starts, dtype=np.int64),
        np.array(wide_goals, dtype=np.int64),
        deadline=time.monotonic() + 10,
        rng=np.random.default_rng(0),
        settings=LacamSettings(scatter=settings),
    )
    assert r.stats.get("scatter_crowded") == 1
    assert r.status == "solved" and r.paths is not None
    assert_valid(wide, r.paths, wide_starts, wide_goals)


def _feasible_by_search(graph: GridGraph, starts: list[int], goals: list[int]) -> bool:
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


@pytest.mark.slow
@settings(max_examples=150)
@given(
    small_grid_graphs(min_rows=1, max_rows=3, max_cols=4),
    st.randoms(use_true_random=False),
    st.integers(1, 3),
)
def test_lacam_is_complete_and_prioritized_honest_on_tiny_graphs(
    graph: GridGraph, rnd: random.Random, agents: int
) -> None:
    n = min(agents, graph.num_nodes)
    starts = rnd.sample(range(graph.num_nodes), n)
    goals = rnd.sample(range(graph.num_nodes), n)
    truth = _feasible_by_search(graph, starts, goals)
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


@settings(max_examples=60)
@given(solvable(), st.integers(1, 6), st.integers(0, 3))
def test_scatter_counts_under_following_match_the_general_meeting_count(
    case: tuple[GridGraph, list[int], list[int]], margin: int, seed: int
) -> None:
    """Under the standard rules the inlined counts equal `_Meetings.move`'s: a registered
    path's own count, a path's move count, and the path search's path and meetings."""
    g, starts, goals = case
    inst = _instance(dataclasses.replace(g, right_angle_follow=True), starts, goals)
    detour = _DetourScatter(inst, np.random.default_rng(seed), ScatterSettings(margin=margin))
    detour.run(time.monotonic() + 30)
    table, search = detour.table, detour.search
    for i, path in enumerate(list(table.paths)):
        own = table.of_own_path(path)
        table.clear(i, path)
        assert own == table.of_path(path)
        assert table._moves_met_following(path) == table._moves_met(path)
        row = np.ascontiguousarray(inst.dist[i]).data
        bound = row[starts[i]] + margin
        found = []
        for run in (search._search_following, search._search_general):
            met = run(row, starts[i], goals[i], bound, 1 << 30)
            walk = [goals[i]]
            while walk[-1] != starts[i]:
                walk.append(search.parent[walk[-1]])
            found.append((walk[::-1], met))
        assert found[0] == found[1]
        assert found[0][1] == table._moves_met(found[0][0])
        table.enroll(i, path)
