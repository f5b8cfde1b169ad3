"""SIPP around reserved robots (robomove.mapf.sipp): as early as a search over every step, valid
under the conflict rule of robomove.mapf.conflict, and the start guard kept."""

from __future__ import annotations

import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies_mapf import small_grid_graphs

from robomove.mapf.conflict import plan_violations, step_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.graph import GridGraph
from robomove.mapf.reservations import ReservationTable
from robomove.mapf.sipp import SippLimits, SippPolicy, SippQuery, sipp

Crowd = tuple[GridGraph, list[list[int]]]


@st.composite
def crowds(draw: st.DrawFn) -> Crowd:
    """A small grid (either follow rule) and the paths of two to eight robots, one step each,
    made of random single-robot moves into nodes nobody occupies (so valid together under
    either rule), the others waiting; each robot's goal is where its path ends."""
    g = draw(small_grid_graphs(max_side=5))
    n = draw(st.integers(2, max(2, min(8, g.num_nodes - 1))))
    where = [int(v) for v in draw(st.permutations(range(g.num_nodes)))[:n]]
    steps = [list(where)]
    for _ in range(draw(st.integers(0, 30))):
        i = draw(st.integers(0, n - 1))
        options = [int(w) for w in g.neighbors[where[i]] if w >= 0 and w not in where]
        if options:
            where[i] = draw(st.sampled_from(options))
        steps.append(list(where))
    return g, [list(p) for p in zip(*steps, strict=True)]


def _limits() -> SippLimits:
    return SippLimits(time.monotonic() + 60, 1 << 40)


def _reserved(crowd: Crowd, *free: int) -> tuple[ReservationTable, dict[int, list[int]]]:
    """Every robot's path reserved but those of the robots in `free` (not planned yet)."""
    g, paths = crowd
    table = ReservationTable(g, [p[0] for p in paths], set())
    plans = {i: p for i, p in enumerate(paths) if i not in free}
    for i, p in plans.items():
        table.reserve(i, p)
    return table, plans


def _query(crowd: Crowd, me: int) -> SippQuery:
    g, paths = crowd
    h = distance_table(g, np.array([paths[me][-1]]))[0].tolist()
    return SippQuery(me, paths[me][0], paths[me][-1], h)


def _at(path: list[int], t: int) -> int:
    return path[min(t, len(path) - 1)]


def earliest_arrival(g: GridGraph, plans: dict[int, list[int]], start: int, goal: int) -> int:
    """The first step from which a robot at `start` can stay at `goal` for good around the
    `plans` (each robot parks at its last node), by a breadth-first search over (node, step)
    whose every step is judged by `step_violations`; -1 when there is none."""
    others = list(plans.values())
    last_visit = max((t for p in others for t, v in enumerate(p) if v == goal), default=-1)
    if any(p[-1] == goal for p in others):
        return -1
    frontier = {start}
    for t in range(max(map(len, others), default=1) + g.num_nodes + 2):
        if goal in frontier and t > last_visit:
            return t
        before = [_at(p, t) for p in others]
        after = [_at(p, t + 1) for p in others]
        frontier = {
            w
            for v in frontier
            for w in [v, *(int(x) for x in g.neighbors[v] if x >= 0)]
            if not step_violations(g, np.array([*before, v]), np.array([*after, w]))
        }
    return -1


def _valid(g: GridGraph, plans: dict[int, list[int]], path: list[int]) -> bool:
    everyone = [*plans.values(), path]
    horizon = max(map(len, everyone))
    joint = np.array([[_at(p, t) for p in everyone] for t in range(horizon)])
    return plan_violations(g, joint) == []


@settings(max_examples=20)
@given(crowds(), st.data())
def test_the_exact_search_arrives_as_early_as_a_search_over_every_step(
    crowd: Crowd, data: st.DataObject
) -> None:
    """Prioritized planning's policy, unweighted and without patience, is optimal: its arrival
    is the first step from which the robot can stay at its goal, and its path is valid."""
    g, paths = crowd
    me = data.draw(st.integers(0, len(paths) - 1))
    table, plans = _reserved(crowd, me)
    query = _query(crowd, me)
    path = sipp(table, query, SippPolicy(patience=0), _limits())
    best = earliest_arrival(g, plans, query.start, query.goal)
    assert 0 <= best <= len(paths[me]) - 1  # its own path is one way
    assert path is not None and path[0] == query.start and path[-1] == query.goal
    assert len(path) - 1 == best
    assert _valid(g, plans, path)


@settings(max_examples=25)
@given(crowds(), st.sampled_from([1.0, 1.1, 2.0]), st.sampled_from([None, 0, 3]))
def test_weighted_and_patient_searches_are_valid_and_never_early(
    crowd: Crowd, weight: float, patience: int | None
) -> None:
    """Weighted or patient (the floor raised after a few expansions), the path is valid and
    arrives no earlier than the exact search's."""
    g, paths = crowd
    me = len(paths) - 1
    table, plans = _reserved(crowd, me)
    query = _query(crowd, me)
    exact = sipp(table, query, SippPolicy(patience=0), _limits())
    path = sipp(table, query, SippPolicy(weight=weight, patience=patience), _limits())
    assert exact is not None and path is not None
    assert path[0] == query.start and path[-1] == query.goal
    assert len(path) >= len(exact)
    assert _valid(g, plans, path)


@settings(max_examples=25)
@given(crowds(), st.integers(1, 5))
def test_the_start_guard_keeps_the_robot_off_a_waiting_start(crowd: Crowd, guard: int) -> None:
    """With the guard, no step up to `guard` puts the robot on the start of a robot not
    planned yet; the path is valid around the others."""
    g, paths = crowd
    me, waiting = len(paths) - 1, len(paths) - 2
    table, plans = _reserved(crowd, me, waiting)
    table.pending.discard(paths[me][0])  # the robot planned now
    query = _query(crowd, me)
    path = sipp(table, query, SippPolicy(guard=guard), _limits())
    if path is not None:
        assert all(_at(path, t) != paths[waiting][0] for t in range(1, guard + 1))
        assert _valid(g, plans, path)


def test_the_robot_leaves_no_node_another_enters_at_a_right_angle() -> None:
    """Robot 1 could slip into node 5 at step 3 behind robot 4 (going south), step aside east
    as robot 4 comes back north into 5, and return at step 5: robot 4 would follow it into 5
    at a right angle, which the strict rule forbids. So it arrives at step 6, as the search
    over every step finds."""
    free = np.array([[1, 0, 0, 1, 1], [0, 1, 1, 1, 1], [1, 1, 1, 1, 1]], dtype=bool)
    g = GridGraph.from_free(free)
    paths = [
        [2, 2, 2, 2, 2, 2, 2, 1],
        [1, 1, 1, 1, 1, 1, 5, 5],
        [7] * 8,
        [0] * 8,
        [10, 5, 5, 10, 5, 4, 4, 4],
    ]
    table, plans = _reserved((g, paths), 1)
    query = _query((g, paths), 1)
    path = sipp(table, query, SippPolicy(patience=0), _limits())
    assert path is not None and path[-1] == query.goal
    assert len(path) - 1 == earliest_arrival(g, plans, query.start, query.goal)
    assert _valid(g, plans, path)
