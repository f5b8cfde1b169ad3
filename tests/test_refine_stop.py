"""Hybrid's default refinement stops once it stops paying; a forced budget does not stall.

The default rule (robomove.planners.lattice.refine_options) judges a window of one iteration
per agent (at least 50): the refinement stops when that window lowered the sum of costs by
less than 0.5 % of it. The rule counts iterations, so it is tested on plans and on a stub
sequence of sums of costs, never on the clock.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import pytest

from robomove.mapf.graph import GridGraph
from robomove.mapf.refine import RefineOptions, RefineStats, _Refinement, refine_plan
from robomove.planners.lattice import refine_options


def _corridor_plan() -> tuple[GridGraph, np.ndarray, np.ndarray]:
    """Two robots swap the ends of a corridor with one side pocket: 14 steps, lower bound 8,
    and no plan cheaper than this one (one of them must wait in the pocket)."""
    free = np.zeros((2, 5), dtype=bool)
    free[0, :] = True
    free[1, 2] = True
    g = GridGraph.from_free(free)
    a, b = int(g.index[0, 0]), int(g.index[0, 4])
    pocket, mid = int(g.index[1, 2]), int(g.index[0, 2])
    c1, c3 = int(g.index[0, 1]), int(g.index[0, 3])
    rows = [[a, b], [c1, c3], [c1, mid], [c1, pocket], [mid, pocket], [c3, pocket]]
    rows += [[b, mid], [b, c1], [b, a]]
    paths = np.array(rows, dtype=np.int64)
    return g, paths, paths[-1].copy()


def _run(options: RefineOptions, paths: np.ndarray | None = None) -> RefineStats:
    g, plan, goals = _corridor_plan()
    res = refine_plan(
        g,
        plan if paths is None else paths,
        goals,
        deadline=time.monotonic() + 60.0,
        rng=np.random.default_rng(0),
        options=options,
    )
    return res.stats


def test_the_default_rule_gives_up_a_plan_that_stops_improving_after_its_windows() -> None:
    """A plan that cannot improve: one window least delayed first, one in a random order
    (robomove.mapf.refine), then "stalled", long before the minute the deadline allows."""
    options = refine_options(2, forced=False)
    assert options.stall_iterations == 50 and options.min_gain == 0.005
    stats = _run(options)
    assert stats.stop_reason == "stalled"
    assert stats.iterations == 2 * 50 and stats.improved == 0


def test_a_forced_budget_does_not_stall() -> None:
    """With `refine` given the search goes on past every window (here until an iteration cap
    stands in for the deadline)."""
    forced = refine_options(2, forced=True)
    assert forced.min_gain == 0.0
    capped = RefineOptions(min_gain=forced.min_gain, max_iterations=300)
    stats = _run(capped)
    assert stats.stop_reason == "iterations" and stats.iterations == 300


def test_a_forced_budget_still_stops_at_the_lower_bound() -> None:
    """A plan already at its lower bound (each robot alone on its shortest way) is returned
    at once whatever the budget."""
    g = GridGraph.from_free(np.ones((1, 4), dtype=bool))
    a, b, d = (int(g.index[0, k]) for k in (0, 1, 3))
    paths = np.array([[a, d], [b, d]], dtype=np.int64)
    res = refine_plan(
        g,
        paths,
        paths[-1].copy(),
        deadline=time.monotonic() + 60.0,
        rng=np.random.default_rng(0),
        options=refine_options(2, forced=True),
    )
    assert res.stats.stop_reason == "lower_bound" and res.stats.iterations == 0


@dataclass
class _StubLns:
    """The part of the LNS state the stop rule reads: the sum of costs and the order phase."""

    soc: int
    random_phase: bool = True

    def least_first(self) -> bool:
        return not self.random_phase


def _iterations_until_stop(gain_per_iteration: float, window: int, cap: int) -> int | None:
    """The iteration at which `_Refinement._stop` ends a run whose sum of costs falls by
    `gain_per_iteration` (a fraction) at every iteration, or None when it goes on to `cap`."""
    run = object.__new__(_Refinement)
    run.lns = _StubLns(soc=100_000)  # type: ignore[assignment]
    run.opts = RefineOptions(min_gain=0.005, stall_iterations=window)
    run.stats = RefineStats(100_000, 100_000, 0)
    run.window = window
    run.marks = deque(maxlen=window)
    for k in range(cap):
        if run._stop() is not None:
            return k
        run.marks.append(run.lns.soc)
        run.lns.soc -= max(1, round(gain_per_iteration * run.lns.soc))
        run.stats.iterations += 1
    return None


@pytest.mark.parametrize(
    ("gain", "stops"),
    [(0.004 / 100, True), (0.0045 / 100, True), (0.006 / 100, False), (0.01 / 100, False)],
)
def test_a_window_that_gains_less_than_half_a_percent_stops(gain: float, stops: bool) -> None:
    """Over a window of 100 iterations a steady gain of 0.4 % or 0.45 % stops the search once
    the window is full; 0.6 % or 1 % per window goes on."""
    at = _iterations_until_stop(gain, window=100, cap=1000)
    assert (at == 100) if stops else (at is None)


def test_where_the_count_ends_the_default_refinement_a_seed_gives_one_plan() -> None:
    """Ten robots swapping sides: the default refinement ends by its stall count, not the
    clock, so two runs with one seed hand out the same plan."""
    from test_progress import SWAP

    from robomove.dsl import parse
    from robomove.run import execute

    runs = [execute(parse(SWAP), planner="hybrid", seed=4) for _ in range(2)]
    for run in runs:
        assert run.results.stats["refine_stop"] in ("stalled", "lower_bound")
    assert runs[0].results.to_json()["robots"] == runs[1].results.to_json()["robots"]
