"""`--time-limit` cuts every phase of a lattice plan: the lattice, its moves and parts, the
distance tables, the searches' per-node set-up (reservations, instance lists, swap test,
scatter), the stand-aside search and the refinement's set-up."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from numpy.random import Generator
from schema_check import validate_results

from robomove import dsl
from robomove.mapf import footprints
from robomove.mapf import graph as graph_module
from robomove.mapf.distances import (
    DistanceTimeout,
    distance_table,
    lower_bound,
    reverse_neighbors,
)
from robomove.mapf.graph import GraphTimeout, GridGraph
from robomove.mapf.instance import Instance
from robomove.mapf.lacam import solve_lacam
from robomove.mapf.prioritized import solve_prioritized
from robomove.mapf.refine import refine_plan
from robomove.mapf.reservations import ReservationTable
from robomove.mapf.scatter import ScatterSettings, build_scatter
from robomove.mapf.swap import SwapTest
from robomove.planners.base import Problem
from robomove.planners.lattice import HybridPlanner, _stand_aside, components
from robomove.planners.roadmap import LatticeTimeout, build_lattice
from robomove.run import execute

PAST = -1.0  # a deadline long gone (time.monotonic() values are positive)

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


@pytest.fixture
def small_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Per-node set-up looks at the clock every 8 nodes, so that a small graph has pieces."""
    monkeypatch.setattr(graph_module, "NODE_CHUNK", 8)
    monkeypatch.setattr(footprints, "NODE_CHUNK", 8)


def _open(rows: int = 6, cols: int = 8) -> GridGraph:
    return GridGraph.from_free(np.ones((rows, cols), dtype=bool))


def _corners(graph: GridGraph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    starts = np.array([0, 1], dtype=np.int64)
    goals = np.array([graph.num_nodes - 1, graph.num_nodes - 2], dtype=np.int64)
    return starts, goals, distance_table(graph, goals)


@pytest.mark.usefixtures("small_chunks")
def test_the_moves_of_a_graph_listed_past_the_deadline_raise_and_one_piece_never_does() -> None:
    free = np.ones((6, 8), dtype=bool)
    with pytest.raises(GraphTimeout, match="moves between them were listed for 48 lattice"):
        GridGraph.from_free(free, deadline=PAST)
    one_piece = GridGraph.from_free(np.ones((2, 4), dtype=bool), deadline=PAST)
    assert (
        one_piece.neighbors.tolist()
        == GridGraph.from_free(np.ones((2, 4), dtype=bool)).neighbors.tolist()
    )
    late = GridGraph.from_free(free, deadline=time.monotonic() + 60.0)
    assert late.neighbors.tolist() == GridGraph.from_free(free).neighbors.tolist()


@pytest.mark.usefixtures("small_chunks")
def test_a_reservation_table_set_up_past_the_deadline_raises() -> None:
    graph = _open()
    with pytest.raises(GraphTimeout, match="reservation table was set up"):
        ReservationTable(graph, [0, 1], set(), deadline=PAST)
    table = ReservationTable(graph, [0, 1], set(), deadline=time.monotonic() + 60.0)
    assert table.nbr == ReservationTable(graph, [0, 1], set()).nbr
    assert len(table.busy) == len(table.key) == graph.num_nodes


@pytest.mark.usefixtures("small_chunks")
def test_an_instance_and_its_swap_test_set_up_past_the_deadline_raise() -> None:
    graph = _open()
    starts, goals, dist = _corners(graph)
    with pytest.raises(GraphTimeout, match="neighbour lists were built"):
        Instance(graph, starts, goals, dist, deadline=PAST)
    inst = Instance(graph, starts, goals, dist, deadline=time.monotonic() + 60.0)
    assert inst.nbr == Instance(graph, starts, goals, dist).nbr
    inst.deadline = PAST
    with pytest.raises(GraphTimeout, match="swap test's corridor tables"):
        SwapTest(inst, [-1] * graph.num_nodes)


@pytest.mark.usefixtures("small_chunks")
def test_a_scatter_whose_tables_outlast_the_deadline_is_empty() -> None:
    graph = _open()
    starts, goals, dist = _corners(graph)
    inst = Instance(graph, starts, goals, dist)
    inst.deadline = PAST
    rng = np.random.default_rng(0)
    scatter = build_scatter(inst, rng, time.monotonic() + 60.0, ScatterSettings())
    assert (len(scatter.keys), scatter.paths, scatter.detours) == (0, [[], []], False)
    inst.deadline = None
    full = build_scatter(inst, rng, time.monotonic() + 60.0, ScatterSettings())
    assert [(p[0], p[-1]) for p in full.paths] == list(zip(starts, goals, strict=True))


@pytest.mark.usefixtures("small_chunks")
@pytest.mark.parametrize("solver", [solve_lacam, solve_prioritized])
def test_a_solver_whose_set_up_outlasts_the_deadline_answers_timeout(solver: object) -> None:
    graph = _open()
    starts, goals, dist = _corners(graph)
    rng = np.random.default_rng(0)
    out = solver(graph, starts, goals, deadline=PAST, rng=rng, distances=dist)  # type: ignore[operator]
    assert out.status == "timeout" and out.paths is None
    assert "the time limit ran out while the" in out.message
    assert "hint: give more time (--time-limit)" in out.message


@pytest.mark.usefixtures("small_chunks")
def test_a_refinement_whose_set_up_outlasts_the_deadline_keeps_the_plan() -> None:
    graph = _open(1, 12)
    starts, goals = np.array([0]), np.array([11])
    plan = np.concatenate([np.zeros((3, 1), dtype=np.int64), np.arange(12)[:, None]])
    out = refine_plan(graph, plan, goals, deadline=PAST, rng=np.random.default_rng(0))
    assert out.paths[-1].tolist() == [11] and out.stats.stop_reason == "deadline"
    assert out.stats.final_soc <= 14 and out.stats.iterations == 0
    assert starts.tolist() == out.paths[0].tolist()


@pytest.mark.usefixtures("small_chunks")
def test_the_moves_into_nodes_past_the_deadline_raise_and_are_not_cached() -> None:
    graph = _open()
    with pytest.raises(DistanceTimeout):
        reverse_neighbors(graph, deadline=PAST)
    assert "reverse_neighbors" not in graph._cache
    with pytest.raises(DistanceTimeout):
        distance_table(graph, np.array([0]), deadline=PAST)
    assert distance_table(graph, np.array([0]))[0, graph.num_nodes - 1] == 12


@pytest.mark.usefixtures("small_chunks")
def test_standing_aside_past_the_deadline_raises() -> None:
    """Robot 1 holds robot 0's goal and cannot reach its own: it must find a place."""
    graph = _open(1, 40)
    starts, goals = np.array([0, 5]), np.array([5, 39])
    with pytest.raises(DistanceTimeout):
        _stand_aside(graph, starts, goals, [1], deadline=PAST)
    moved = _stand_aside(graph, starts, goals, [1], deadline=time.monotonic() + 60.0)
    assert moved[0] == 5 and moved[1] not in (0, 5)


def test_a_plan_cut_in_the_planning_phase_is_an_honest_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The lattice and its parts are ready (cached); the planner is handed a deadline that has
    passed, so the distance tables and the searches' set-up are cut. The results stay valid."""
    sc = dsl.parse(_hall(1500))
    lattice = build_lattice(sc, sc.walls, sc.blocks)
    components(lattice.graph)
    monkeypatch.setattr(graph_module, "NODE_CHUNK", 8)
    plan = HybridPlanner.plan

    def late(self: HybridPlanner, problem: Problem, *, deadline: float, rng: Generator) -> object:
        return plan(self, problem, deadline=PAST, rng=rng)

    monkeypatch.setattr(HybridPlanner, "plan", late)
    run = execute(sc, planner="hybrid", time_limit=60.0)
    assert run.status == "timeout"
    said = " ".join(run.results.messages)
    assert "the deadline passed while the distance tables were computed" in said
    assert "hint: give more time (--time-limit)" in said
    data = validate_results(json.loads(json.dumps(run.results.to_json())))
    assert data["status"] == "timeout"


@pytest.mark.usefixtures("small_chunks")
def test_an_octile_reservation_table_set_up_past_the_deadline_raises() -> None:
    from fractions import Fraction

    from robomove.mapf.octile import octile_graph

    graph = octile_graph(_open())
    with pytest.raises(GraphTimeout, match="octile reservation table was set up"):
        footprints.FootprintTable(graph, Fraction(1), [0, 1], 2, deadline=PAST)
    table = footprints.FootprintTable(
        graph, Fraction(1), [0, 1], 2, deadline=time.monotonic() + 60.0
    )
    assert len(table.moves) == graph.num_nodes
