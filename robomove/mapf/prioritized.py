"""Decoupled planning: robots one after another, each by safe interval search around those before.

Each robot runs safe interval path planning (robomove.mapf.sipp, with the true single-robot
distance to its goal as the heuristic) against the reservations of the robots planned before it
(robomove.mapf.reservations). A robot may only finish at its goal once no robot planned before
it passes there any more, and from then on its goal is closed to everyone after it (parking).

The first attempt plans the shortest trips first (`shortest_first`): the robots before a robot
then mostly pass its goal before it could arrive anyway, so few robots wait for a goal to
clear; its searches are weighted a little (`_WEIGHT`), since the robots planned last detour
round many parked ones. Where parked robots close corridors that order fails fast; the
attempts then start afresh in an order that keeps parked goals out of the way: robots whose
goals others cross go late, robots whose starts others cross go early (`default_order`). The
starts of robots not planned yet stay closed for the first few steps so that their owners can
step aside.

Prioritized planning is fast but incomplete: a robot can find itself walled in by the paths of
the robots before it. Failed robots are retried first in a new order while time allows; what
still fails is reported in `MapfResult.failed`, and (when `partial` is set) the plan is redone
with those robots standing still at their starts so that the returned plan is valid for all.
For a caller with a fallback (`stop_when_stuck`, as `hybrid` does) an attempt also ends as soon
as it looks hopeless from the inside: failures early in the order, or a pace that cannot finish
in time. A solved plan can be polished (`polish`, robomove.mapf.polish).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.mapf.attempt import (
    EARLY,
    REPAIR,
    AttemptRules,
    Problem,
    attempt,
)
from robomove.mapf.distances import DistanceTimeout, distance_table
from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray, MapfResult
from robomove.mapf.orders import default_order, shortest_first
from robomove.mapf.polish import POLISH_EFFORT, PolishLimits, polish_plan
from robomove.mapf.sipp import SearchTimeout

__all__ = ["PrioritizedOptions", "solve_prioritized"]

# a shortest-first attempt that fails at most one robot in this many is retried in that order
# (the failed robots first); otherwise the attempts go on in `default_order`
_FEW = 100
# the weight of the heuristic in the searches of the shortest-first attempts (robomove.mapf.sipp)
_WEIGHT = 1.1

# a module attribute so that tests can spy on the attempts
_attempt = attempt


class _Options:
    """The options as the attempts read them, with the start time of the run."""

    def __init__(self, o: PrioritizedOptions) -> None:
        self.order = o.order
        self.partial = o.partial
        self.max_attempts = o.max_attempts
        self.repair = o.repair
        self.stuck = o.stop_when_stuck
        self.polish = o.polish
        self.max_expanded = o.max_expanded
        self.t0 = time.monotonic()


class _Attempts:
    """The retries of `solve_prioritized`: the order in use, the best failure so far."""

    def __init__(
        self, problem: Problem, order: list[int], fresh: list[int] | None, options: _Options
    ) -> None:
        self.problem = problem
        self.order = order
        self.fresh = fresh  # the default order, while the shortest-first ones are tried
        self.options = options
        self.attempts = 0
        self.rounds = 0  # attempts in the current order (its retries widen the repairs)
        self.prev_failed = problem.n + 1
        self.best: tuple[list[int], list[int]] | None = None  # (order, failed)
        self.effort: list[int] = []  # the search states each attempt expanded

    def rules(self) -> AttemptRules:
        """The rules of the next attempt: the shortest-first attempts search weighted; the
        attempts in the other order exactly, and end at their second early failure."""
        o = self.options
        first_order = o.order is None and self.fresh is not None
        early = (EARLY if first_order or o.order is not None else EARLY - 1) if o.stuck else 0
        left = max(1, o.max_expanded - sum(self.effort)) if o.max_expanded else 0
        return AttemptRules(
            stop_early=not o.partial,
            repair=REPAIR << (self.rounds - 1) if o.repair else 0,
            pace=o.stuck,
            early=early,
            weight=_WEIGHT if first_order else 1.0,
            effort=left,
        )

    def run(self, deadline: float, rng: np.random.Generator) -> MapfResult | None:
        """Attempts until one solves (its result), or None when they are used up or stuck."""
        n = self.problem.n
        while self.attempts < self.options.max_attempts:
            self.attempts += 1
            self.rounds += 1
            started = time.monotonic()
            rules = self.rules()
            out = _attempt(self.problem, self.order, deadline, rules)
            self.effort.append(out.expanded)
            if not out.failed:
                return self._solved(out.paths, rules, deadline, started)
            failed = out.failed
            if self.best is None or len(failed) < len(self.best[1]):
                self.best = (self.order, failed)
            if self.options.stuck and deadline - time.monotonic() < time.monotonic() - started:
                return None
            if self.options.max_expanded and sum(self.effort) >= self.options.max_expanded:
                return None
            hopeless = len(failed) >= max(2, n // 20) or len(failed) >= self.prev_failed
            if self.fresh is not None and (hopeless or _FEW * len(failed) > n):
                # the shortest-first order looks hopeless, or failed more than one robot in
                # `_FEW`: the order that keeps goals out of the way starts afresh
                self.order, self.fresh, self.rounds, self.prev_failed = self.fresh, None, 0, n + 1
                continue
            if self.options.stuck and hopeless:
                return None
            self.prev_failed = len(failed)
            retry = set(failed)
            rest = [a for a in self.order if a not in retry]
            if self.rounds >= 2:
                rest = [rest[k] for k in rng.permutation(len(rest)).tolist()]
            self.order = failed + rest
        return None

    def _solved(
        self, paths: list[list[int]], rules: AttemptRules, deadline: float, started: float
    ) -> MapfResult:
        seconds = self.options.polish
        trials = 0
        unpolished = sum(len(p) - 1 for p in paths)
        if seconds > 0:
            limits = PolishLimits(
                until=min(deadline, time.monotonic() + seconds),
                trial_seconds=time.monotonic() - started,
                effort=POLISH_EFFORT * self.effort[-1],
            )
            paths, trials = polish_plan(self.problem, self.order, paths, rules, limits)
        res = _result("solved", paths, (), self.attempts, self.options.t0)
        res.stats["expanded"] = sum(self.effort)
        if seconds > 0:
            res.stats["polish_trials"] = trials
            res.stats["unpolished_soc"] = unpolished
        return res


@dataclass(frozen=True)
class PrioritizedOptions:
    """`solve_prioritized`'s choices (see its docstring); the defaults are the planner's."""

    order: Sequence[int] | None = None  # the first attempt's order (None: shortest first)
    partial: bool = True  # on failure, a plan with the failed robots standing still
    max_attempts: int = 4  # attempts before giving up
    repair: bool = True  # a failing robot takes back the plans of a few robots in its way
    priorities: Sequence[int] | None = None  # robots' own priorities, higher planned first
    stop_when_stuck: bool = False  # give up early when the attempts look hopeless
    polish: float = 0.0  # seconds to polish a solved plan (0: none)
    max_expanded: int = 0  # the most search states all attempts expand together (0: no cap)


def _partial(problem: Problem, attempts: _Attempts, deadline: float) -> MapfResult:
    """The answer when no attempt solved: the best attempt's failures, and (with `partial`)
    the plan in which they stand still at their starts and everyone else plans around them."""
    if attempts.best is None:  # max_attempts < 1
        raise ValueError("max_attempts must be at least 1")
    order, failed = attempts.best
    failed_set = set(failed)
    if not attempts.options.partial:
        return MapfResult(
            "incomplete",
            None,
            failed=tuple(sorted(failed_set)),
            message=f"could not plan agent(s) {sorted(failed_set)}",
            stats={"attempts": attempts.attempts, "expanded": sum(attempts.effort)},
        )
    rules = AttemptRules(repair=REPAIR if attempts.options.repair else 0)
    while True:
        out = _attempt(problem, order, deadline, rules, static=failed_set)
        if not out.failed:
            break
        failed_set |= set(out.failed)
    return _result(
        "incomplete", out.paths, tuple(sorted(failed_set)), attempts.attempts, attempts.options.t0
    )


def _unsolvable(s_arr: IntArray, g_arr: IntArray, dist: npt.NDArray[np.int32]) -> MapfResult | None:
    """The answer when some goal cannot be reached from its start even alone, or None."""
    d0 = dist[np.arange(len(s_arr)), s_arr]
    unreachable = np.nonzero(d0 < 0)[0].tolist()
    if not unreachable:
        return None
    return MapfResult(
        "infeasible",
        None,
        failed=tuple(int(a) for a in unreachable),
        message=f"goal unreachable from start for agent(s) {unreachable}",
    )


def solve_prioritized(
    graph: GridGraph,
    starts: IntArray | Sequence[int],
    goals: IntArray | Sequence[int],
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32] | None = None,
    options: PrioritizedOptions | None = None,
) -> MapfResult:
    """Plan agents one at a time in `options.order` (default: `shortest_first`, then
    `default_order` once the attempts in that order look hopeless, see the module docstring).
    The other options are `PrioritizedOptions`' fields.

    `priorities` (larger is more important), when given without `order`, decide both default
    orders first: higher priorities first, the orders' own rules only among equals.

    Status: "solved" with every path; "incomplete" with `failed` agents (when `partial`, the
    plan keeps them at their starts and is valid for all agents, else `paths` is None);
    "infeasible" when some goal cannot be reached from its start even alone; "timeout".
    Without `partial` (the caller has a fallback), each attempt stops once one robot in twenty
    has failed.
    An attempt looks hopeless when it fails one robot in twenty (and at least two), or no
    fewer robots than the attempt before it in the same order; without `order`, the first
    shortest-first attempt that looks hopeless or fails more than one robot in `_FEW`
    switches to `default_order` (its first attempt is not compared with the earlier ones).
    With `stop_when_stuck` (for a caller with a faster fallback), the retries end as soon as
    an attempt in the last order looks hopeless, or took longer than the time left (the next
    one, with wider repairs, is no faster). Each attempt then also ends from the inside
    (robomove.mapf.attempt): at its third failure (second, in the goal-crossing order after
    shortest-first attempts) while fewer than three quarters of the robots are planned, or
    once its pace over the robots planned so far says it cannot finish before `deadline`.
    With `repair`, a robot that finds no path takes back the plans of a few robots in its way
    (parked on its shortest path, or about to run over its start), goes first, and replans them.
    `max_expanded` > 0 caps the search states all attempts expand together (a count, the same
    on every machine): an attempt ends once it has used up what the ones before it left, and
    no attempt follows.
    `rng` shuffles the order of later retries. `distances`, if given, is
    ``robomove.mapf.distances.distance_table(graph, goals)`` computed already by the caller.
    `polish` > 0: once solved, up to that many more seconds (within `deadline`, and no more
    search effort than `POLISH_EFFORT` times the solving attempt's) go to polishing
    (robomove.mapf.polish), which moves robots that waited for their goal to clear ahead of
    the robot that passed last and keeps the new order when the sum of costs falls.
    """
    s_arr = np.asarray(starts, dtype=np.int64).reshape(-1)
    g_arr = np.asarray(goals, dtype=np.int64).reshape(-1)
    n = len(s_arr)
    opts = PrioritizedOptions() if options is None else options
    order, priorities = opts.order, opts.priorities
    run_options = _Options(opts)
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64))
    if len(set(s_arr.tolist())) < n or len(set(g_arr.tolist())) < n:
        return MapfResult("infeasible", None, message="two agents share a start or a goal")
    try:
        dist = distance_table(graph, g_arr, deadline=deadline) if distances is None else distances
    except DistanceTimeout as exc:
        return MapfResult("timeout", None, message=str(exc))
    unsolvable = _unsolvable(s_arr, g_arr, dist)
    if unsolvable is not None:
        return unsolvable
    fresh: list[int] | None = None
    if order is None:
        base = shortest_first(s_arr, dist, priorities)
        fresh = default_order(graph, s_arr, g_arr, dist, priorities)
    else:
        base = [int(a) for a in order]
    if sorted(base) != list(range(n)):
        raise ValueError("order must be a permutation of the agents")
    problem = Problem(graph, s_arr, g_arr, dist, priorities)
    attempts = _Attempts(problem, base, fresh, run_options)
    try:
        solved = attempts.run(deadline, rng)
        return solved if solved is not None else _partial(problem, attempts, deadline)
    except SearchTimeout:
        return MapfResult("timeout", None, message="time limit reached during prioritized planning")
    except GraphTimeout as exc:
        return MapfResult("timeout", None, message=str(exc))


def _result(
    status: str, paths: list[list[int]], failed: tuple[int, ...], attempts: int, t0: float
) -> MapfResult:
    horizon = max(len(p) for p in paths)
    arr = np.empty((horizon, len(paths)), dtype=np.int64)
    for k, p in enumerate(paths):
        arr[: len(p), k] = p
        arr[len(p) :, k] = p[-1]
    msg = f"could not plan agent(s) {list(failed)}" if failed else ""
    return MapfResult(
        "solved" if status == "solved" else "incomplete",
        arr,
        failed=failed,
        message=msg,
        stats={"attempts": attempts, "seconds": time.monotonic() - t0},
    )
