"""Hybrid's first plan is LaCAM's; its prioritized candidate replaces it only when better.

`hybrid_first_plan` runs the same LaCAM search as `lacam`, so the first plan is the same and
comes as early. The improvement phase then tries prioritized planning (`hybrid_candidate`)
with a counted cap (`candidate_cap`) and keeps its plan when the sum of costs is lower; the
verdict and the plan depend on counts, not on the clock.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from shipped_data import MOVINGAI

from robomove.benchmark import movingai
from robomove.benchmark.mapimport import import_movingai
from robomove.mapf import attempt as attempt_module
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.graph import GridGraph, IntArray, MapfResult
from robomove.mapf.lacam import solve_lacam, sum_of_costs
from robomove.planners import lattice
from robomove.planners.lattice import (
    HybridPlanner,
    LacamPlanner,
    Outlook,
    candidate_cap,
    hybrid_candidate,
    hybrid_first_plan,
    prioritized_outlook,
)
from robomove.simulate import simulate
from robomove.verify import verify


def _random(agents: int) -> tuple[GridGraph, IntArray, IntArray]:
    return movingai.benchmark_instance(MOVINGAI, "random-32-32-10", agents)


def _lacam_plan(graph: GridGraph, starts: IntArray, goals: IntArray) -> IntArray:
    res = solve_lacam(
        graph, starts, goals, deadline=time.monotonic() + 60, rng=np.random.default_rng(0)
    )
    assert res.status == "solved" and res.paths is not None
    return res.paths


def test_hybrids_first_plan_is_lacams_plan() -> None:
    """random-32-32-10, 100 robots (where prioritized would also solve): the first plan is the
    one `lacam` makes with the same seed, step for step."""
    graph, starts, goals = _random(100)
    dist = distance_table(graph, goals)
    res, path = hybrid_first_plan(
        graph,
        starts,
        goals,
        deadline=time.monotonic() + 60,
        rng=np.random.default_rng(0),
        distances=dist,
        priorities=[0] * 100,
    )
    assert path == "lacam" and res.status == "solved" and res.paths is not None
    assert np.array_equal(res.paths, _lacam_plan(graph, starts, goals))


def test_hybrid_without_refinement_moves_the_robots_as_lacam_does() -> None:
    """With refinement off (`refine=0`, no improvement phase at all) hybrid's tracks are
    lacam's."""
    sc = import_movingai(
        MOVINGAI / "random-32-32-10.map", MOVINGAI / "random-32-32-10-random-1.scen", agents=30
    )
    runs = [
        simulate(sc, planner, time_limit=20.0, rng=np.random.default_rng(0))
        for planner in (HybridPlanner(refine=0), LacamPlanner())
    ]
    assert all(out.status == "solved" for out in runs)
    assert runs[0].stats["path"] == "lacam" and "prioritized" not in runs[0].stats
    assert runs[0].stats["sum_of_costs"] == runs[1].stats["sum_of_costs"]
    tracks = [out.trajectory.tracks for out in runs]
    assert tracks[0].keys() == tracks[1].keys()
    for name, a in tracks[0].items():
        b = tracks[1][name]
        assert np.array_equal(a.times, b.times) and np.array_equal(a.xy, b.xy)


def test_the_candidate_replaces_lacams_plan_when_its_sum_of_costs_is_lower() -> None:
    """random-32-32-10, 100 robots: prioritized plans everyone within its cap, with a sum of
    costs below LaCAM's (2483 against 2758), so its plan is kept."""
    graph, starts, goals = _random(100)
    dist = distance_table(graph, goals)
    first = _lacam_plan(graph, starts, goals)
    out = hybrid_candidate(
        graph,
        starts,
        goals,
        first,
        deadline=time.monotonic() + 60,
        rng=np.random.default_rng(0),
        distances=dist,
    )
    assert out.verdict == "better"
    assert sum_of_costs(out.paths, goals) < sum_of_costs(first, goals)
    assert fast_plan_violations(graph, out.paths) == []
    assert np.array_equal(out.paths[0], starts) and np.array_equal(out.paths[-1], goals)
    outlook = prioritized_outlook(graph, starts, goals, dist)
    assert out.cap == candidate_cap(outlook, sum_of_costs(first, goals)) > 0
    assert 0 < out.expanded <= out.cap


def _stub_prioritized(result: MapfResult, seen: list[int]) -> object:
    def stub(*args: object, **kwargs: object) -> MapfResult:
        options = kwargs["options"]
        seen.append(int(options.max_expanded))  # type: ignore[attr-defined]
        return result

    return stub


def _slow_swap() -> tuple[GridGraph, IntArray, IntArray, IntArray]:
    """Two robots side by side on a 3 x 3 field, a plan in which both wait a step first (sum of
    costs 6, lower bound 4)."""
    graph = GridGraph.from_free(np.ones((3, 3), dtype=bool))
    starts, goals = np.array([0, 6]), np.array([2, 8])
    slow = np.array([[0, 6], [0, 6], [1, 7], [2, 8]])
    return graph, starts, goals, slow


@pytest.mark.parametrize("verdict", ["worse", "failed"])
def test_a_candidate_no_better_or_failed_keeps_the_first_plan(
    monkeypatch: pytest.MonkeyPatch, verdict: str
) -> None:
    """A candidate that solves with a higher sum of costs (a plan waiting one step more), or
    does not solve, leaves the first plan as it was; the cap it was given is the count of
    `candidate_cap`: 10 per step of the lower bound here (4 steps), under the 25 per step
    above it (2 steps)."""
    graph, starts, goals, slow = _slow_swap()
    slower = np.vstack([slow[:1], slow])
    result = (
        MapfResult("solved", slower)
        if verdict == "worse"
        else MapfResult("incomplete", None, failed=(1,))
    )
    seen: list[int] = []
    monkeypatch.setattr(lattice, "solve_prioritized", _stub_prioritized(result, seen))
    out = hybrid_candidate(
        graph,
        starts,
        goals,
        slow,
        deadline=time.monotonic() + 10,
        rng=np.random.default_rng(0),
        distances=distance_table(graph, goals),
    )
    assert out.verdict == verdict and out.paths is slow
    assert seen == [out.cap] == [10 * 4]


def test_the_cap_is_the_smaller_of_the_lower_bound_and_the_gap_counts() -> None:
    assert candidate_cap(Outlook(1.0, 100, True), 101) == lattice.GAIN_EFFORT
    assert candidate_cap(Outlook(1.0, 100, True), 10**6) == lattice.EFFORT * 100
    assert candidate_cap(Outlook(1.0, 100, True), 99) == 0  # no worse than optimal: no gap
    assert candidate_cap(Outlook(9.0, 100, False), 10**6) == 0


class _TickingClock:
    """time.monotonic that advances one second at every call."""

    def __init__(self, start: float) -> None:
        self.now = start

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


@pytest.mark.parametrize("standard", [False, True])
def test_the_candidate_gives_one_plan_on_any_clock(
    monkeypatch: pytest.MonkeyPatch, standard: bool
) -> None:
    """random-32-32-10 with 100 robots, strict rule (the candidate solves) and standard rules
    (LaCAM's plan is 5 % above the lower bound, and the candidate runs into its count cap):
    the same verdict, counted search states and plan on the real clock and on a clock that
    ticks one second at every look (the attempts' pace included), the deadline far enough
    for the count to decide."""
    graph, starts, goals = movingai.benchmark_instance(
        MOVINGAI, "random-32-32-10", 100, standard_rules=standard
    )
    dist = distance_table(graph, goals)
    first = _lacam_plan(graph, starts, goals)

    def run() -> lattice.Candidate:
        return hybrid_candidate(
            graph,
            starts,
            goals,
            first,
            deadline=time.monotonic() + 1e9,
            rng=np.random.default_rng(0),
            distances=dist,
        )

    real = run()
    with monkeypatch.context() as m:
        clock_start = time.monotonic()
        clock = _TickingClock(clock_start)
        m.setattr(time, "monotonic", clock)
        m.setattr(attempt_module, "_clock", clock)
        ticked = run()
        ticks = clock.now - clock_start
    share = lattice._CANDIDATE_FLOOR + lattice._CANDIDATE_PER_ROBOT * 100
    assert ticks > 10 * share  # it did tick, far past the seconds the planner would give
    assert (ticked.verdict, ticked.cap, ticked.expanded) == (real.verdict, real.cap, real.expanded)
    assert np.array_equal(ticked.paths, real.paths)
    assert real.verdict == ("failed" if standard else "better")
    assert real.expanded >= real.cap if standard else real.expanded <= real.cap


@pytest.mark.slow
def test_hybrid_reports_the_candidate_and_refines_the_better_plan() -> None:
    """random-32-32-10, 100 robots through the planner: the first plan is LaCAM's (its sum
    of costs reported as the first), the candidate's lower one is kept (``path`` prioritized),
    and the refinement starts from it."""
    sc = import_movingai(
        MOVINGAI / "random-32-32-10.map", MOVINGAI / "random-32-32-10-random-1.scen", agents=100
    )
    out = simulate(sc, HybridPlanner(), time_limit=20.0, rng=np.random.default_rng(0))
    lacam = simulate(sc, HybridPlanner(refine=0), time_limit=20.0, rng=np.random.default_rng(0))
    assert out.status == "solved" and verify(sc, out.trajectory) == []
    st_ = out.stats
    assert st_["first_sum_of_costs"] == lacam.stats["sum_of_costs"]
    assert st_["prioritized"] == "better" and st_["path"] == "prioritized"
    first, candidate, final = (
        int(st_[k]) for k in ("first_sum_of_costs", "candidate_sum_of_costs", "sum_of_costs")
    )
    assert int(st_["lower_bound"]) <= final <= candidate < first
    assert int(st_["prioritized_expanded"]) > 0 and float(st_["prioritized_seconds"]) > 0.0
