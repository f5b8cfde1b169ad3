"""Hybrid's default refinement stops once it stops paying; a forced budget does not stall.

The default rule (robomove.planners.lattice.refine_options) judges a window of one iteration
per agent (at least 50): the refinement stops when that window lowered the sum of costs by
less than 0.5 % of it. The rule counts iterations, so it is tested on plans and on a stub
sequence of sums of costs, never on the clock.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import pytest

from robomove.mapf.graph import GridGraph
from robomove.mapf.refine import (
    RefineOptions,
    RefineResult,
    RefineStats,
    _Refinement,
    refine_plan,
)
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


def test_the_default_refinement_stops_once_its_effort_reaches_the_cap() -> None:
    """`RefineOptions.max_effort` ends the search before the first iteration that would start
    past it (the last one may overrun it), with the stop reason ``effort``."""
    options = RefineOptions(min_gain=0.0, max_effort=500)
    stats = _run(options)
    assert stats.stop_reason == "effort"
    assert stats.iterations > 0 and stats.effort >= 500


def test_the_default_effort_cap_grows_with_the_first_plan() -> None:
    """The default cap is a multiple of the first plan's sum of costs, with a floor; a forced
    budget has none."""
    small = refine_options(30, forced=False, first_soc=10).max_effort
    large = refine_options(300, forced=False, first_soc=100_000).max_effort
    assert small is not None and large is not None and small < large
    assert large == 10 * 100_000
    assert refine_options(30, forced=True, first_soc=100_000).max_effort is None


class _SlowClock:
    """time.monotonic for a machine `factor` times slower: every real second reads as
    `factor` seconds from the moment the clock was made."""

    def __init__(self, real: Callable[[], float], factor: float) -> None:
        self.real, self.factor = real, factor
        self.base = real()

    def __call__(self) -> float:
        return self.base + self.factor * (self.real() - self.base)


class _TickingClock:
    """time.monotonic that advances one second at every call (a machine that stalls between
    any two looks at the clock)."""

    def __init__(self, start: float) -> None:
        self.now = start

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def _swap_run(seed: int) -> tuple[object, Mapping[str, float | int | str]]:
    from test_progress import SWAP

    from robomove.dsl import parse
    from robomove.run import execute

    run = execute(parse(SWAP), planner="hybrid", seed=seed, time_limit=1e6)
    assert run.results.status == "solved"
    return run.results.to_json()["robots"], run.results.stats


def _tick_inside_refinement(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """From now on every refinement runs on a `_TickingClock` (the first plans do not); the
    list gets the seconds each refinement's clock advanced."""
    from robomove.mapf import refine as refine_module

    real_refine = refine_module.refine_plan
    ticked: list[float] = []

    def ticking_refine(*args: object, **kwargs: object) -> RefineResult:
        start = time.monotonic()
        clock = _TickingClock(start)
        with monkeypatch.context() as m:
            m.setattr(time, "monotonic", clock)
            out = real_refine(*args, **kwargs)  # type: ignore[arg-type]
        ticked.append(clock.now - start)
        return out

    monkeypatch.setattr(refine_module, "refine_plan", ticking_refine)
    return ticked


@pytest.mark.parametrize("clock", ["ticking", "slow"])
@pytest.mark.parametrize("effort_floor", [3000, None])
def test_a_default_refinement_gives_one_plan_on_any_clock(
    monkeypatch: pytest.MonkeyPatch, effort_floor: int | None, clock: str
) -> None:
    """Ten robots swapping sides with the default refinement (its effort floor lowered so
    that the count ends it after a few iterations, or as it is, where the stall window does),
    the time limit large. The same plan, stop, iterations and effort come out on the real
    clock and on a clock that ticks one second at every look inside the refinement (with the
    clock cap of `_refine_budget` out of reach: only the count may decide), or on a clock ten
    times slower for the whole run (a loaded machine: the cap as it is, which a refinement of
    6-9 times its first plan's time here stays under)."""
    from robomove.planners import lattice

    if effort_floor is not None:
        monkeypatch.setattr(lattice, "_EFFORT_FLOOR", effort_floor)
    plan, stats = _swap_run(4)
    assert stats["refine_stop"] == ("effort" if effort_floor is not None else "stalled")
    assert int(stats["refine_iterations"]) >= 5
    with monkeypatch.context() as m:
        if clock == "ticking":
            m.setattr(lattice, "_REFINE_FLOOR", 1e5)
            ticked = _tick_inside_refinement(m)
            other_plan, other = _swap_run(4)
            assert ticked and min(ticked) > int(stats["refine_iterations"])
        else:
            m.setattr(time, "monotonic", _SlowClock(time.monotonic, 10.0))
            other_plan, other = _swap_run(4)
            assert float(other["refine_seconds"]) > 3 * float(stats["refine_seconds"])
    assert other["refine_stop"] == stats["refine_stop"]
    assert other["refine_iterations"] == stats["refine_iterations"]
    assert other["refine_effort"] == stats["refine_effort"]
    assert other_plan == plan


def test_the_stats_say_when_the_clock_cap_not_the_count_ended_the_refinement(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A refinement whose clock runs far ahead of its first plan's (one second per look)
    meets the safety cap of robomove.planners.lattice._refine_budget (2.5 s here): refine_stop
    ``deadline``, refine_clock ``budget``, and the run is still solved."""
    _tick_inside_refinement(monkeypatch)
    _, stats = _swap_run(4)
    assert stats["refine_stop"] == "deadline" and stats["refine_clock"] == "budget"
