"""Figures of a benchmark run read off its Trajectory, in MovingAI units, and the reference
instances: arrival times, lower bounds, Kei18's solution text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from robomove.benchmark.mapimport import scenario_free
from robomove.benchmark.movingai import format_solution
from robomove.mapf.graph import GridGraph
from robomove.model import Scenario
from robomove.trajectory import Trajectory

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

SPEED_CARD: tuple[tuple[str, int, float], ...] = (
    ("random-32-32-10", 100, 1.03),
    ("random-32-32-10", 200, 1.14),
    ("random-32-32-10", 400, 1.93),
    ("room-32-32-4", 200, 2.41),
    ("maze-32-32-2", 100, 1.52),
    ("warehouse-10-20-10-2-1", 500, 1.30),
    ("warehouse-10-20-10-2-1", 1000, 2.02),
    ("den520d", 500, 1.01),
    ("den520d", 1000, 1.05),
)
"""The nine MovingAI reference instances (scenario ``{map}-random-1.scen``, its first
`agents` agents) as (map name, agents, ratio of the C++ LaCAM3 first solution's sum
of costs to the lower bound): the table of bench/mapf_bench.py and bench/refine_bench.py. The
C++ ratios play by the standard MAPF rules (right-angle following allowed), so they are a
reference, not a like-for-like target (docs/benchmarks.md)."""


def arrival_times(scenario: Scenario, trajectory: Trajectory) -> dict[str, float | None]:
    """For each robot, when it last reached its goal to stay there (None: it does not end there)."""
    out: dict[str, float | None] = {}
    for robot in scenario.robots:
        tr = trajectory.tracks.get(robot.name)
        out[robot.name] = None if tr is None else tr.arrival(robot.goal)
    return out


def lower_bounds(
    free: BoolArray, pairs: Sequence[tuple[tuple[int, int], tuple[int, int]]]
) -> IntArray:
    """Each agent's 4-connected shortest path length from start to goal (-1: unreachable).

    One breadth-first search per agent, all of them advanced together level by level with numpy
    (frontiers of (agent, cell) codes), each stopping as soon as it reaches its start.
    """
    graph = GridGraph.from_free(free)
    n_nodes = graph.num_nodes
    k = len(pairs)
    out = np.full(k, -1, dtype=np.int64)
    if k == 0 or n_nodes == 0:
        return out
    starts = np.array([graph.index[y, x] for (x, y), _ in pairs], dtype=np.int64)
    goals = np.array([graph.index[y, x] for _, (x, y) in pairs], dtype=np.int64)
    chunk = max(1, 40_000_000 // n_nodes)  # bound the visited array to ~40 MB
    for lo in range(0, k, chunk):
        hi = min(k, lo + chunk)
        out[lo:hi] = _bfs_batch(graph.neighbors, n_nodes, starts[lo:hi], goals[lo:hi])
    return out


def _bfs_batch(neighbors: IntArray, n_nodes: int, starts: IntArray, goals: IntArray) -> IntArray:
    k = len(starts)
    dist = np.full(k, -1, dtype=np.int64)
    visited = np.zeros(k * n_nodes, dtype=bool)
    frontier = np.arange(k, dtype=np.int64) * n_nodes + goals
    visited[frontier] = True
    level = 0
    while len(frontier):
        src = frontier // n_nodes
        node = frontier % n_nodes
        hit = node == starts[src]
        if hit.any():
            dist[src[hit]] = level
            frontier = frontier[dist[src] < 0]
            if not len(frontier):
                break
            src = frontier // n_nodes
            node = frontier % n_nodes
        # One direction at a time: within a direction, cell -> neighbour is injective, so the
        # new frontier has no duplicates once each direction sees the cells marked before it.
        parts = []
        for d in range(neighbors.shape[1]):
            nb = neighbors[node, d]
            ok = nb >= 0
            codes = src[ok] * n_nodes + nb[ok]
            codes = codes[~visited[codes]]
            visited[codes] = True
            parts.append(codes)
        frontier = np.concatenate(parts)
        level += 1
    return dist


def kei18_solution(scenario: Scenario, trajectory: Trajectory) -> str | None:
    """The plan in Kei18's text format, one ``t:(x,y),...`` line per step, agents in order.

    Positions are sampled every grid/speed seconds; None when a sample is off the cell
    corners (a plan that is not synchronous on the grid cannot be written in that format).
    """
    s = scenario.grid
    if len({scenario.speed_of(r) for r in scenario.robots}) > 1:
        return None
    step = s / scenario.speed
    end = max((tr.end for tr in trajectory.tracks.values()), default=0.0)
    steps = math.ceil(end / step - 1e-9)
    ts = np.arange(steps + 1, dtype=np.float64) * step
    cells = np.zeros((steps + 1, len(scenario.robots), 2), dtype=np.int64)
    for i, robot in enumerate(scenario.robots):
        tr = trajectory.tracks.get(robot.name)
        if tr is None or not len(tr.times):
            return None
        xy = np.stack(
            [np.interp(ts, tr.times, tr.xy[:, 0]), np.interp(ts, tr.times, tr.xy[:, 1])], axis=1
        )
        grid = np.round(xy / s)
        if np.any(np.abs(grid * s - xy) > 1e-6):
            return None
        cells[:, i] = grid.astype(np.int64)
    graph = GridGraph.from_free(scenario_free(scenario))
    nodes = graph.index[cells[:, :, 1], cells[:, :, 0]]
    if np.any(nodes < 0):
        return None
    return format_solution(graph, nodes)
