"""Polishing a solved prioritized plan by changing the order.

Much of a prioritized plan's excess cost is robots waiting near their goal until the robots
before them have passed over it (their searches start at the floor E of robomove.mapf.sipp).
Each trial takes the robot i with the largest delay (arrival minus distance) whose goal was
passed late by an earlier robot, moves it just ahead of the robot j that passed last (which
then detours round the parked robot, usually for a step or two), and replans i and everyone
from j on in the new order around the unchanged paths of the robots before j; the order is
kept when every robot is planned and the sum of costs fell. Robots of a lower priority never
move ahead of higher ones. The trials stop once they have expanded `PolishLimits.effort`
search states in all (a measure that, unlike time, does not depend on the machine), or when
one as long as the last would not end before `until`; each (robot, passer) pair is tried once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from robomove.mapf.attempt import AttemptRules, Problem, attempt
from robomove.mapf.reservations import INF
from robomove.mapf.sipp import SearchTimeout

# polishing a solved plan expands at most this many times the states of the attempt that
# solved it
POLISH_EFFORT = 10


@dataclass(frozen=True)
class PolishLimits:
    """When the trials stop."""

    until: float  # a time.monotonic() value no trial may run past
    trial_seconds: float  # the expected length of a trial (the solving attempt's)
    effort: int = INF  # the most search states all trials together expand


def polish_plan(
    problem: Problem,
    order: list[int],
    paths: list[list[int]],
    rules: AttemptRules,
    limits: PolishLimits,
) -> tuple[list[list[int]], int]:
    """The best paths found and the trials run (see the module docstring); the trials' passes
    repair and weigh their searches as `rules` says."""
    d0 = problem.dist[np.arange(problem.n), problem.starts].tolist()
    prio = [0] * problem.n if problem.priorities is None else [int(p) for p in problem.priorities]
    trial_rules = AttemptRules(stop_early=True, repair=rules.repair, weight=rules.weight)
    soc = sum(len(p) - 1 for p in paths)
    tried: set[tuple[int, int]] = set()
    trials = 0
    spent = 0
    trial_seconds = limits.trial_seconds
    while True:
        now = time.monotonic()
        if spent >= limits.effort or now + trial_seconds > limits.until:
            break
        best = _next_trial(problem, order, paths, d0, prio, tried)
        if best is None:
            break
        i, j = best
        tried.add((i, j))
        new = [a for a in order if a != i]
        cut = new.index(j)
        new.insert(cut, i)
        trials += 1
        try:
            # the robots before j keep their paths (conflict-free among themselves); i and
            # everyone from j on are planned again around them, so the plan stays valid
            fixed = [(a, paths[a]) for a in new[:cut]]
            out = attempt(problem, new[cut:], limits.until, trial_rules, fixed=fixed)
        except SearchTimeout:
            break
        spent += out.expanded
        trial_seconds = time.monotonic() - now
        cost = sum(len(p) - 1 for p in out.paths)
        if not out.failed and cost < soc:
            paths, order, soc = out.paths, new, cost
    return paths, trials


def _next_trial(
    problem: Problem,
    order: list[int],
    paths: list[list[int]],
    d0: list[int],
    prio: list[int],
    tried: set[tuple[int, int]],
) -> tuple[int, int] | None:
    """The (robot, passer) pair of the next trial: the most delayed robot whose goal an
    earlier robot passed late enough to hold it up, not tried yet, or None."""
    owner = {g: i for i, g in enumerate(problem.goal_list)}
    pos = {a: k for k, a in enumerate(order)}
    last: dict[int, tuple[int, int]] = {}  # goal owner -> (last time, robot) of the others
    for j, p in enumerate(paths):
        for t, v in enumerate(p):
            i = owner.get(v, j)
            if i != j and t >= last.get(i, (-1, -1))[0]:
                last[i] = (t, j)
    best: tuple[int, int, int] | None = None  # (delay, robot, passer)
    for i, (t, j) in last.items():
        delay = len(paths[i]) - 1 - d0[i]
        if (
            delay > 0
            and t + 1 >= d0[i]  # the pass can have held i up
            and pos[j] < pos[i]
            and prio[i] >= prio[j]
            and (i, j) not in tried
            and (best is None or delay > best[0])
        ):
            best = (delay, i, j)
    return None if best is None else (best[1], best[2])
