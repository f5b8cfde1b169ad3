"""`retime`, `unloop` and `tighten` keep any valid plan valid under both rule sets and never
make a robot arrive later (random valid plans: random walks of joint moves, including trains,
rotations and robots parked on nodes that others cross later)."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies_mapf import random_walk_plan, small_grid_graphs

from robomove.mapf.conflict import plan_violations
from robomove.mapf.graph import GridGraph, IntArray
from robomove.mapf.tighten import retime, tighten, unloop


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


@pytest.mark.slow
@settings(max_examples=300)
@given(
    small_grid_graphs(min_rows=1, max_rows=6, max_cols=6),
    st.randoms(use_true_random=False),
    st.integers(0, 40),
    st.integers(1, 14),
)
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
