"""`--time-limit` cuts every phase of a lattice plan: the lattice, its parts, the tables."""

from __future__ import annotations

import time

import numpy as np
import pytest

from robomove import dsl
from robomove.mapf.distances import DistanceTimeout, lower_bound
from robomove.mapf.graph import GridGraph
from robomove.planners.lattice import components
from robomove.planners.roadmap import LatticeTimeout, build_lattice
from robomove.run import execute

HALL = """
title "A hall"
workspace {w} x 1000
robot_size 20
motion grid
block b (400,200) 100 x 400
robot A (20,20) -> (900,900)
robot B (60,20) -> (940,900)
"""


def _hall(width: int, height: int = 1000) -> str:
    """A scenario whose lattice no other test builds (the lattices are cached by geometry)."""
    return HALL.format(w=width).replace("x 1000", f"x {height}")


def test_a_lattice_laid_out_past_its_deadline_raises_and_a_cached_one_is_returned() -> None:
    sc = dsl.parse(_hall(1980))
    with pytest.raises(LatticeTimeout, match="positions was laid out"):
        build_lattice(sc, sc.walls, sc.blocks, deadline=time.monotonic() - 1.0)
    built = build_lattice(sc, sc.walls, sc.blocks, deadline=time.monotonic() + 60.0)
    assert build_lattice(sc, sc.walls, sc.blocks, deadline=time.monotonic() - 1.0) is built


def test_components_past_their_deadline_raise_and_are_not_cached() -> None:
    graph = GridGraph.from_free(np.ones((20, 30), dtype=bool))
    with pytest.raises(LatticeTimeout, match="split into its connected parts"):
        components(graph, deadline=time.monotonic() - 1.0)
    assert components(graph, deadline=time.monotonic() + 60.0).tolist() == [0] * 600


def test_the_lower_bound_past_its_deadline_raises() -> None:
    graph = GridGraph.from_free(np.ones((10, 10), dtype=bool))
    starts, goals = np.array([0, 1]), np.array([99, 98])
    with pytest.raises(DistanceTimeout):
        lower_bound(graph, starts, goals, deadline=time.monotonic() - 1.0)
    assert lower_bound(graph, starts, goals, deadline=time.monotonic() + 60.0) == lower_bound(
        graph, starts, goals
    )


@pytest.mark.parametrize("planner", ["hybrid", "prioritized", "lacam"])
def test_a_limit_that_ends_while_the_lattice_is_laid_out_is_a_timeout_that_says_so(
    planner: str,
) -> None:
    """A million lattice positions take about a second to lay out; the limit is 0.02 s."""
    text = _hall(20_000 + 20 * len(planner), 20_000)
    run = execute(dsl.parse(text), planner=planner, time_limit=0.02)
    assert run.status == "timeout"
    [failure] = run.results.failures
    assert failure.rule == "time-limit" and failure.robots == ("A", "B")
    said = " ".join(run.results.messages)
    assert "the time limit ran out while the lattice of 1,0" in said
    assert "hint: give more time (--time-limit)" in said
