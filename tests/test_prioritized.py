"""solve_prioritized on random grid graphs: every plan it returns obeys the conflict rules."""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.mapf import attempt as attempt_module
from robomove.mapf import prioritized
from robomove.mapf.attempt import AttemptRules, Problem, attempt
from robomove.mapf.conflict import plan_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.graph import GridGraph, IntArray, MapfResult
from robomove.mapf.orders import default_order, shortest_first
from robomove.mapf.polish import PolishLimits, polish_plan
from robomove.mapf.prioritized import PrioritizedOptions, solve_prioritized
from robomove.mapf.reservations import ReservationTable
from robomove.mapf.sipp import SearchTimeout, SippLimits, SippPolicy, SippQuery, sipp


def _solve(
    graph: GridGraph,
    starts: IntArray | list[int],
    goals: IntArray | list[int],
    seconds: float = 5,
    **options: Any,
) -> MapfResult:
    """`solve_prioritized` with a deadline `seconds` from now and a generator seeded 0."""
    return solve_prioritized(
        graph,
        starts,
        goals,
        deadline=time.monotonic() + seconds,
        rng=np.random.default_rng(0),
        options=PrioritizedOptions(**options),
    )


@st.composite
def instances(draw: st.DrawFn) -> tuple[GridGraph, np.ndarray, np.ndarray]:
    rows, cols = draw(st.integers(2, 9)), draw(st.integers(2, 9))
    cells = draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols))
    free = np.array(cells, dtype=bool).reshape(rows, cols)
    free |= np.random.default_rng(draw(st.integers(0, 2**16))).random((rows, cols)) < 0.6
    graph = GridGraph.from_free(free, right_angle_follow=draw(st.booleans()))
    n = draw(st.integers(1, max(1, min(25, graph.num_nodes - 1))))
    perm = draw(st.permutations(range(graph.num_nodes)))
    goals_perm = draw(st.permutations(range(graph.num_nodes)))
    return graph, np.asarray(perm[:n]), np.asarray(goals_perm[:n])


@pytest.mark.slow
@settings(max_examples=80)
@given(instances())
def test_every_returned_plan_is_valid(inst: tuple[GridGraph, np.ndarray, np.ndarray]) -> None:
    graph, starts, goals = inst
    res = _solve(graph, starts, goals, seconds=10)
    reachable = distance_table(graph, goals)[np.arange(len(starts)), starts] >= 0
    if res.status == "infeasible":
        assert not reachable.all()
        assert set(res.failed) == set(np.nonzero(~reachable)[0].tolist())
        return
    assert reachable.all()
    assert res.paths is not None
    assert plan_violations(graph, res.paths) == []
    assert res.paths[0].tolist() == starts.tolist()
    failed = set(res.failed)
    for i in range(len(starts)):
        if i in failed:  # a robot it could not plan stands still at its start
            assert (res.paths[:, i] == starts[i]).all()
        else:
            assert res.paths[-1, i] == goals[i]
    assert (res.status == "solved") == (not failed)


def test_first_robot_takes_a_shortest_path_and_parks() -> None:
    free = np.ones((5, 8), dtype=bool)
    graph = GridGraph.from_free(free)
    idx = graph.index
    starts = np.array([idx[2, 0], idx[0, 7]])
    goals = np.array([idx[2, 7], idx[4, 0]])
    res = _solve(graph, starts, goals)
    assert res.status == "solved" and res.paths is not None
    arrive0 = int(np.nonzero(res.paths[:, 0] == goals[0])[0][0])
    assert arrive0 == 7
    assert plan_violations(graph, res.paths) == []


def test_a_parked_goal_is_not_crossed() -> None:
    # a corridor with one bay: robot 0 parks in the corridor at once; robot 1 must not pass it
    free = np.zeros((2, 5), dtype=bool)
    free[0, :] = True
    free[1, 4] = True
    graph = GridGraph.from_free(free)
    idx = graph.index
    starts = np.array([idx[0, 2], idx[0, 0]])
    goals = np.array([idx[0, 2], idx[1, 4]])
    res = _solve(graph, starts, goals, order=[0, 1], max_attempts=1, repair=False)
    # robot 0 is first and already home; robot 1 could only get by through it
    assert res.status == "incomplete" and res.failed == (1,)
    assert res.paths is not None and plan_violations(graph, res.paths) == []
    # with a bay beside robot 0's goal and repair, robot 1 takes robot 0's plan back, goes
    # first, and robot 0 steps aside into the bay while it passes
    free[1, 2] = True
    graph = GridGraph.from_free(free)
    idx = graph.index
    starts = np.array([idx[0, 2], idx[0, 0]])
    goals = np.array([idx[0, 2], idx[1, 4]])
    res = _solve(graph, starts, goals, order=[0, 1], max_attempts=1)
    assert res.status == "solved" and res.paths is not None
    assert plan_violations(graph, res.paths) == []
    assert (res.paths[:, 0] != goals[0]).any()
    assert res.paths[-1].tolist() == goals.tolist()


def test_right_angle_following_only_when_allowed() -> None:
    # an L of three cells: robot 0 at the corner leaves east while robot 1 enters from the north
    free = np.array([[1, 0], [1, 1]], dtype=bool)
    for raf in (False, True):
        graph = GridGraph.from_free(free, right_angle_follow=raf)
        idx = graph.index
        starts = np.array([idx[1, 0], idx[0, 0]])
        goals = np.array([idx[1, 1], idx[1, 0]])
        res = _solve(graph, starts, goals)
        assert res.status == "solved" and res.paths is not None
        assert plan_violations(graph, res.paths) == []
        assert len(res.paths) - 1 == (1 if raf else 2)


def test_deadline_in_the_past_times_out() -> None:
    graph = GridGraph.from_free(np.ones((20, 20), dtype=bool))
    rng = np.random.default_rng(1)
    starts = rng.permutation(graph.num_nodes)[:50]
    goals = rng.permutation(graph.num_nodes)[:50]
    res = solve_prioritized(graph, starts, goals, deadline=time.monotonic() - 1, rng=rng)
    assert res.status == "timeout" and res.paths is None


def test_unreachable_goal_is_infeasible_at_once() -> None:
    free = np.array([[1, 1, 0, 1]], dtype=bool)
    graph = GridGraph.from_free(free)
    res = _solve(graph, [0, 1], [2, 0])
    assert res.status == "infeasible" and res.failed == (0,)


def test_a_crossing_robot_waits_the_shortest_safe_time() -> None:
    # a plus of one-wide corridors: robot 0 goes west to east through the centre first; robot 1
    # (north to south) reaches the centre at the same moment, so it must wait, and may only
    # follow robot 0 out of the centre at a right angle when that is allowed
    free = np.zeros((5, 5), dtype=bool)
    free[2, :] = True
    free[:, 2] = True
    for raf, arrival in ((False, 6), (True, 5)):
        graph = GridGraph.from_free(free, right_angle_follow=raf)
        idx = graph.index
        starts = np.array([idx[2, 0], idx[0, 2]])
        goals = np.array([idx[2, 4], idx[4, 2]])
        res = _solve(graph, starts, goals, order=[0, 1])
        assert res.status == "solved" and res.paths is not None
        assert plan_violations(graph, res.paths) == []
        at_goal = np.nonzero(res.paths[:, 1] == goals[1])[0]
        assert int(at_goal[0]) == arrival
        assert int(np.nonzero(res.paths[:, 0] == goals[0])[0][0]) == 4


def test_default_order_lets_the_others_pass_a_goal_first() -> None:
    # robot 0 leaves a bay for a goal in the corridor robot 1 must run through: robot 1 goes
    # first, so robot 0 parks only after it has passed
    free = np.zeros((2, 7), dtype=bool)
    free[0, :] = True
    free[1, 4] = True
    graph = GridGraph.from_free(free)
    idx = graph.index
    starts = np.array([idx[1, 4], idx[0, 0]])
    goals = np.array([idx[0, 3], idx[0, 6]])
    assert default_order(graph, starts, goals, distance_table(graph, goals)) == [1, 0]
    res = _solve(graph, starts, goals)
    assert res.status == "solved" and res.paths is not None
    assert plan_violations(graph, res.paths) == []
    assert res.stats["attempts"] == 1
    # the other way round (and no repair), robot 0 parks before robot 1 can get by
    res = _solve(graph, starts, goals, order=[0, 1], max_attempts=1, repair=False)
    assert res.status == "incomplete" and res.failed == (1,)


def test_the_robots_own_priorities_decide_who_waits() -> None:
    """Two robots reach the middle of a plus-shaped crossing together: the higher one goes."""
    free = np.zeros((5, 5), dtype=bool)
    free[2, :] = True
    free[:, 2] = True
    g = GridGraph.from_free(free)
    west, east = int(g.index[2, 0]), int(g.index[2, 4])
    north, south = int(g.index[0, 2]), int(g.index[4, 2])
    starts = np.array([west, north])
    goals = np.array([east, south])

    def arrivals(priorities: list[int]) -> list[int]:
        res = _solve(g, starts, goals, priorities=priorities)
        assert res.status == "solved" and res.paths is not None
        return [int(np.nonzero(res.paths[:, i] != goals[i])[0].max()) + 1 for i in range(2)]

    assert arrivals([0, 5])[1] == 4 < arrivals([0, 5])[0]
    assert arrivals([5, 0])[0] == 4 < arrivals([5, 0])[1]


def _swap_attempts(free: np.ndarray, starts: list[int], goals: list[int], stop: bool) -> int:
    graph = GridGraph.from_free(free)
    res = _solve(
        graph, starts, goals, seconds=10, partial=False, max_attempts=6, stop_when_stuck=stop
    )
    assert res.status == "incomplete" and res.paths is None and res.failed
    return int(res.stats["attempts"])


def test_stop_when_stuck_ends_retries_that_fail_as_many_robots_again() -> None:
    # two robots swapping ends of a dead-end corridor: every attempt fails one of them. The
    # shortest-first order fails more than one robot in a hundred and gives way at once to
    # the default order, which is retried once and fails as many again
    free = np.ones((1, 5), dtype=bool)
    assert _swap_attempts(free, [0, 4], [4, 0], stop=False) == 6
    assert _swap_attempts(free, [0, 4], [4, 0], stop=True) == 3


def test_stop_when_stuck_ends_retries_after_an_attempt_that_fails_many() -> None:
    # twenty such corridors, forty robots: an attempt fails one in twenty (two) robots
    free = np.zeros((39, 5), dtype=bool)
    free[::2] = True
    graph = GridGraph.from_free(free)
    starts: list[int] = []
    goals: list[int] = []
    for r in range(0, 39, 2):
        a, b = int(graph.index[r, 0]), int(graph.index[r, 4])
        starts += [a, b]
        goals += [b, a]
    assert _swap_attempts(free, starts, goals, stop=False) == 6
    # each of the two orders is tried once
    assert _swap_attempts(free, starts, goals, stop=True) == 2


def _plain_world(
    graph: GridGraph, starts: list[int], reserved: dict[int, list[int]]
) -> tuple[ReservationTable, list[list[int]]]:
    """A reservation table with the given plans (agent -> path) already reserved."""
    world = ReservationTable(graph, starts, set())
    for j, path in reserved.items():
        world.reserve(j, path)
    return world, [reserved.get(k, [s]) for k, s in enumerate(starts)]


def test_a_goal_passed_late_costs_few_expansions_with_patience() -> None:
    # robot 0 runs east along row 7 through robot 1's goal G = (7, 7) after waiting 30 steps,
    # robot 2 one step behind it, turning north just before G. Robot 1 (one step south of G)
    # can only park after robot 0 has passed, and not in the very next step: from the west
    # robot 2 is in the way, from the east it would swap with robot 0, from north or south it
    # would follow robot 0 at a right angle. So the best arrival is one step later, and exact
    # A* must first expand every state that could still arrive at that earlier step: the
    # whole 15 x 15 square over 37 steps
    graph = GridGraph.from_free(np.ones((15, 15), dtype=bool))
    idx = graph.index
    wait = 30
    row = [int(idx[7, c]) for c in range(15)]
    path0 = [row[1]] * wait + row[1:]
    path2 = [row[0]] * wait + row[:7] + [int(idx[r, 6]) for r in range(6, -1, -1)]
    starts = [row[1], int(idx[8, 7]), row[0]]
    goal = int(idx[7, 7])
    h = distance_table(graph, np.array([goal]))[0].tolist()
    assert plan_violations(graph, _padded([path0, path2])) == []
    found: dict[str, tuple[int, int]] = {}
    for label, patience in (("exact", 0), ("patient", None)):
        world, _ = _plain_world(graph, starts, {0: path0, 2: path2})
        query = SippQuery(1, starts[1], goal, h)
        limits = SippLimits(time.monotonic() + 10, 10**6)
        path = sipp(world, query, SippPolicy(patience=patience), limits)
        assert path is not None and path[-1] == goal
        assert plan_violations(graph, _padded([path0, path, path2])) == []
        found[label] = (len(path) - 1, world.expanded)
    best = wait + 6 + 2  # robot 0 is on G at wait + 6
    assert found["exact"][0] == found["patient"][0] == best
    assert found["patient"][1] * 4 < found["exact"][1]


def _padded(paths: list[list[int]]) -> IntArray:
    """Paths as a (T, n) plan, each robot staying at its last node."""
    horizon = max(len(p) for p in paths)
    return np.array([[p[min(t, len(p) - 1)] for p in paths] for t in range(horizon)])


class _Setup(NamedTuple):
    graph: GridGraph
    starts: list[int]
    goals: list[int]
    world: ReservationTable
    plans: list[list[int]]
    last: int
    h: list[int]
    exact: list[int] | None


def _around_the_others(inst: tuple[GridGraph, np.ndarray, np.ndarray]) -> _Setup | None:
    """The robots before the last one planned one by one (exact searches) and reserved, the
    last robot's heuristic and its exact search; None when it cannot reach its goal at all."""
    graph, starts_arr, goals_arr = inst
    starts, goals = starts_arr.tolist(), goals_arr.tolist()
    dist = distance_table(graph, goals_arr)
    last = len(starts) - 1
    if dist[last, starts[-1]] < 0:
        return None
    world = ReservationTable(graph, starts, set())
    plans: list[list[int]] = []
    for i in range(last):
        query = SippQuery(i, starts[i], goals[i], dist[i].tolist())
        path = sipp(world, query, SippPolicy(), SippLimits(time.monotonic() + 10, 10**6))
        if path is not None:
            world.reserve(i, path)
            plans.append(path)
    h = dist[last].tolist()
    query = SippQuery(last, starts[last], goals[last], h)
    exact = sipp(world, query, SippPolicy(patience=0), SippLimits(time.monotonic() + 10, 10**6))
    return _Setup(graph, starts, goals, world, plans, last, h, exact)


@pytest.mark.slow
@settings(max_examples=60)
@given(instances(), st.integers(1, 40))
def test_patience_never_beats_the_exact_search_and_stays_valid(
    inst: tuple[GridGraph, np.ndarray, np.ndarray], patience: int
) -> None:
    # the robots before the last one are planned one by one (exact searches); then the last
    # robot's exact and patient searches are compared around the same reservations
    setup = _around_the_others(inst)
    if setup is None:
        return  # the last robot cannot reach its goal at all
    graph, starts, goals, world, plans, last, h, exact = setup
    deadline = time.monotonic() + 10
    query = SippQuery(last, starts[last], goals[last], h)
    patient = sipp(world, query, SippPolicy(patience=patience), SippLimits(deadline, 10**6))
    # raising the floor only reorders the search: it finds a path exactly when A* does
    assert (exact is None) == (patient is None)
    if exact is None or patient is None:
        return
    assert len(patient) >= len(exact)
    assert patient[0] == starts[last] and patient[-1] == goals[last]
    assert plan_violations(graph, _padded([*plans, patient])) == []


@settings(max_examples=40)
@given(instances(), st.sampled_from([1.1, 1.5, 2.0]))
def test_a_weighted_search_stays_within_its_weight_of_the_exact_one(
    inst: tuple[GridGraph, np.ndarray, np.ndarray], weight: float
) -> None:
    # the same reservations as above; without patience, weighted A* (key g + w * h) arrives
    # at most w times later than the exact search, and finds a path exactly when it does
    setup = _around_the_others(inst)
    if setup is None:
        return  # the last robot cannot reach its goal at all
    graph, starts, goals, world, plans, last, h, exact = setup
    deadline = time.monotonic() + 10
    query = SippQuery(last, starts[last], goals[last], h)
    policy = SippPolicy(patience=0, weight=weight)
    quick = sipp(world, query, policy, SippLimits(deadline, 10**6))
    assert (exact is None) == (quick is None)
    if exact is None or quick is None:
        return
    assert len(exact) - 1 <= len(quick) - 1 <= weight * (len(exact) - 1)
    assert quick[0] == starts[last] and quick[-1] == goals[last]
    assert plan_violations(graph, _padded([*plans, quick])) == []


@given(st.lists(st.integers(0, 30), min_size=1, max_size=12), st.data())
def test_shortest_first_orders_by_priority_then_trip_length(
    lengths: list[int], data: st.DataObject
) -> None:
    n = len(lengths)
    prio = data.draw(st.lists(st.integers(0, 2), min_size=n, max_size=n))
    # a table whose row k holds robot k's trip length at its start node k
    dist = np.zeros((n, n), dtype=np.int32)
    dist[np.arange(n), np.arange(n)] = lengths
    starts = np.arange(n)
    order = shortest_first(starts, dist, prio)
    assert sorted(order) == list(range(n))
    assert order == sorted(range(n), key=lambda k: (-prio[k], lengths[k], k))
    assert shortest_first(starts, dist) == sorted(range(n), key=lambda k: (lengths[k], k))


def _pockets(pairs: int) -> tuple[GridGraph, list[int], list[int]]:
    """`pairs` corridors of five cells with a pocket under the fourth. In each, robot A (in the
    pocket) has the short trip to the middle of the corridor, robot B the long one from its
    east end to its west end, through A's goal: B must pass before A parks."""
    free = np.zeros((3 * pairs, 5), dtype=bool)
    for k in range(pairs):
        free[3 * k, :] = True
        free[3 * k + 1, 3] = True
    graph = GridGraph.from_free(free)
    idx = graph.index
    starts: list[int] = []
    goals: list[int] = []
    for k in range(pairs):
        r = 3 * k
        starts += [int(idx[r + 1, 3]), int(idx[r, 4])]
        goals += [int(idx[r, 2]), int(idx[r, 0])]
    return graph, starts, goals


def test_a_hopeless_shortest_first_attempt_gives_way_to_the_default_order() -> None:
    # shortest trips first, each A parks before its B can pass: both Bs fail (one robot in
    # twenty, and at least two: hopeless); the next attempt plans in _default_order, which
    # puts each A (whose goal a B crosses) after its B, and solves
    graph, starts, goals = _pockets(2)
    dist = distance_table(graph, np.asarray(goals))
    assert shortest_first(np.asarray(starts), dist) == [0, 2, 1, 3]
    assert default_order(graph, np.asarray(starts), np.asarray(goals), dist) == [1, 3, 0, 2]
    first = _solve(graph, starts, goals, order=[0, 2, 1, 3], max_attempts=1, repair=False)
    assert first.status == "incomplete" and first.failed == (1, 3)
    res = _solve(graph, starts, goals, max_attempts=2, repair=False)
    assert res.status == "solved" and res.stats["attempts"] == 2
    assert res.paths is not None and plan_violations(graph, res.paths) == []
    # hybrid's way (no partial plan): an attempt ends at its first failure, so the first one
    # fails one robot, more than one in a hundred: it gives way too
    for stop in (False, True):
        res = _solve(
            graph, starts, goals, partial=False, max_attempts=2, repair=False, stop_when_stuck=stop
        )
        assert res.status == "solved" and res.stats["attempts"] == 2
        assert res.paths is not None and plan_violations(graph, res.paths) == []


def test_the_shortest_first_attempts_are_weighted_and_the_others_end_sooner(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    seen: list[tuple[int, float]] = []
    real = prioritized._attempt

    def spy(*args: Any, **kwargs: Any) -> Any:
        rules: AttemptRules = args[3]
        seen.append((rules.early, rules.weight))
        return real(*args, **kwargs)

    monkeypatch.setattr(prioritized, "_attempt", spy)
    graph, starts, goals = _pockets(2)
    res = _solve(
        graph, starts, goals, partial=False, max_attempts=3, repair=False, stop_when_stuck=True
    )
    assert res.status == "solved"
    w, early = prioritized._WEIGHT, attempt_module.EARLY
    assert w > 1.0
    assert seen == [(early, w), (early - 1, 1.0)]
    seen.clear()
    _solve(graph, starts, goals, order=[1, 3, 0, 2], partial=False, stop_when_stuck=True)
    assert seen == [(early, 1.0)]  # an order given: searched exactly, the usual early rule


def test_a_shortest_first_attempt_that_fails_few_is_retried_in_that_order(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # one dead-end corridor whose two robots must swap ends (one of them fails every time)
    # and 120 robots already at their goals in a field: one failure in 122 robots is few, so
    # the shortest-first order is retried before the default order takes over
    free = np.zeros((13, 12), dtype=bool)
    free[0, :5] = True
    free[2:, :] = True
    graph = GridGraph.from_free(free)
    idx = graph.index
    field = [int(v) for v in idx[2:, :].ravel()[:120]]
    starts = [int(idx[0, 0]), int(idx[0, 4]), *field]
    goals = [int(idx[0, 4]), int(idx[0, 0]), *field]
    seen: list[float] = []
    real = prioritized._attempt

    def spy(*args: Any, **kwargs: Any) -> Any:
        seen.append(args[3].weight)
        return real(*args, **kwargs)

    monkeypatch.setattr(prioritized, "_attempt", spy)
    res = _solve(graph, starts, goals, partial=False, max_attempts=3, stop_when_stuck=True)
    assert res.status == "incomplete" and len(res.failed) == 1
    w = prioritized._WEIGHT
    assert seen == [w, w, 1.0]


def _corridors_and_crowd(extra: int) -> tuple[GridGraph, list[int], list[int], list[int]]:
    """Eight one-wide dead ends whose two robots must swap ends (one of each pair fails),
    then `extra` robots already at their goals in a free field; returns the order too."""
    free = np.zeros((17, 12), dtype=bool)
    free[:16:2, :5] = True  # eight corridors of five cells (rows 0, 2, ..., 14)
    free[16, :] = True  # the field
    free[15, 6:] = True
    graph = GridGraph.from_free(free)
    starts: list[int] = []
    goals: list[int] = []
    for r in range(0, 16, 2):
        a, b = int(graph.index[r, 0]), int(graph.index[r, 4])
        starts += [a, b]
        goals += [b, a]
    field = [int(graph.index[r, c]) for r in (15, 16) for c in range(6, 12)][:extra]
    starts += field
    goals += field
    return graph, starts, goals, list(range(len(starts)))


def test_an_attempt_ends_at_its_third_early_failure() -> None:
    graph, starts, goals, order = _corridors_and_crowd(12)
    s_arr, g_arr = np.array(starts), np.array(goals)
    dist = distance_table(graph, g_arr)
    deadline = time.monotonic() + 10

    problem = Problem(graph, s_arr, g_arr, dist, budget=10**5)

    def attempt_failed(repair: int = 4, early: int = 0) -> list[int]:
        return attempt(problem, order, deadline, AttemptRules(repair=repair, early=early)).failed

    # without repairs the second robot of each corridor fails as soon as its turn comes
    assert attempt_failed(repair=0) == [1, 3, 5, 7, 9, 11, 13, 15]
    failed = attempt_failed(repair=0, early=3)
    # everyone after the third failure counts as failed, the robots in the field included
    assert failed == [1, 3, 5, *range(6, 28)]
    # failures once three quarters are planned do not count: with repairs, each failing
    # robot takes its partner's plan back and the partner fails at the end of the order
    failed = attempt_failed(early=3)
    assert len(failed) == 8 and not set(failed) & set(range(16, 28))


def test_an_attempt_whose_pace_cannot_finish_in_time_ends_at_once(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # a clock that advances one second per reading: each robot costs about a second, so 40
    # robots cannot be planned in 20 seconds, which the pace shows after a handful
    now = [0.0]

    def clock() -> float:
        now[0] += 1.0
        return now[0]

    monkeypatch.setattr(attempt_module, "_clock", clock)
    graph = GridGraph.from_free(np.ones((10, 10), dtype=bool))
    s_arr = np.arange(0, 80, 2)
    g_arr = s_arr + 1
    dist = distance_table(graph, g_arr)
    order = list(range(40))
    problem = Problem(graph, s_arr, g_arr, dist, budget=10**5)
    failed = attempt(problem, order, 20.0, AttemptRules(pace=True)).failed
    assert 25 <= len(failed) < 40 and set(failed) == set(order[40 - len(failed) :])
    now[0] = 0.0
    with pytest.raises(SearchTimeout):  # without the pace it runs into the deadline
        attempt(problem, order, 20.0, AttemptRules())
    now[0] = 0.0  # with time enough, the pace lets it finish
    failed = attempt(problem, order, 200.0, AttemptRules(pace=True)).failed
    assert failed == []


def test_polish_lets_a_robot_park_before_a_robot_that_can_go_round() -> None:
    # robot 1 runs along the middle of a 3 x 7 field over robot 0's goal, one step from robot
    # 0's start; in the default order robot 0 waits for it to pass and to leave (it may not
    # follow it at a right angle), arriving at 5, but parked first (at 1) it costs robot 1 a
    # detour of two steps only: 6 + 5 -> 8 + 1
    graph = GridGraph.from_free(np.ones((3, 7), dtype=bool))
    idx = graph.index
    starts = np.array([idx[0, 3], idx[1, 0]])
    goals = np.array([idx[1, 3], idx[1, 6]])
    dist = distance_table(graph, goals)
    order = default_order(graph, starts, goals, dist)
    assert order == [1, 0]
    deadline = time.monotonic() + 10
    problem = Problem(graph, starts, goals, dist, budget=10**5)
    paths, failed, _ = attempt(problem, order, deadline, AttemptRules())
    assert not failed and [len(p) - 1 for p in paths] == [5, 6]
    rules = AttemptRules(repair=4)
    polished, trials = polish_plan(problem, order, paths, rules, PolishLimits(deadline, 0.0))
    assert trials == 1 and [len(p) - 1 for p in polished] == [1, 8]
    assert plan_violations(graph, _padded(polished)) == []
    # no effort allowed, no trial
    kept, trials = polish_plan(problem, order, paths, rules, PolishLimits(deadline, 0.0, 0))
    assert trials == 0 and kept == paths
    # a robot of lower priority does not go ahead of a higher one
    ranked = Problem(graph, starts, goals, dist, [0, 1], budget=10**5)
    kept, trials = polish_plan(ranked, order, paths, rules, PolishLimits(deadline, 0.0))
    assert trials == 0 and kept == paths


@settings(max_examples=40)
@given(instances())
def test_polish_never_raises_the_cost_and_keeps_the_plan_valid(
    inst: tuple[GridGraph, np.ndarray, np.ndarray],
) -> None:
    graph, starts, goals = inst
    dist = distance_table(graph, goals)
    if (dist[np.arange(len(starts)), starts] < 0).any():
        return
    order = default_order(graph, starts, goals, dist)
    deadline = time.monotonic() + 10
    problem = Problem(graph, starts, goals, dist, budget=10**5)
    paths, failed, _ = attempt(problem, order, deadline, AttemptRules())
    if failed:
        return
    limits = PolishLimits(deadline, 0.0)
    polished, _ = polish_plan(problem, order, paths, AttemptRules(repair=4), limits)
    assert sum(len(p) for p in polished) <= sum(len(p) for p in paths)
    assert [p[0] for p in polished] == starts.tolist()
    assert [p[-1] for p in polished] == goals.tolist()
    assert plan_violations(graph, _padded(polished)) == []
