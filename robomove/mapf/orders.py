"""The priority orders of prioritized planning."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from robomove.mapf.distances import path_visits
from robomove.mapf.graph import GridGraph, IntArray


def shortest_first(
    starts: IntArray, dist: npt.NDArray[np.int32], priorities: Sequence[int] | None = None
) -> list[int]:
    """The first attempt's order: the robots' own `priorities` first (higher first), then the
    shortest trips first (ties by agent index).

    A robot cannot finish before the last pass of the robots before it over its goal (the
    floor E of robomove.mapf.sipp). When those robots have shorter trips, they have mostly
    passed by the time it could arrive at all, so almost nobody waits for a goal to clear; the
    price is a detour round the goals parked earlier, small on open maps. Where parked robots
    close corridors it fails fast, and the next attempt plans in `default_order`.
    """
    n = len(starts)
    length = dist[np.arange(n), starts].astype(np.int64)
    prio = np.zeros(n, dtype=np.int64) if priorities is None else np.asarray(priorities, np.int64)
    return [int(a) for a in np.lexsort((np.arange(n), length, -prio))]


def default_order(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    dist: npt.NDArray[np.int32],
    priorities: Sequence[int] | None = None,
) -> list[int]:
    """A priority order that keeps parked goals out of the others' way.

    The robots' own `priorities`, if given, come first (higher first); the rule below orders
    robots of equal priority.

    Each robot's greedy shortest path (all robots stepped together with numpy) is traced, and
    every node counts the paths through it. A robot whose goal many others cross goes late (it
    parks once they have passed, instead of closing their corridor), one whose start others
    cross goes early (it gets out of their way before they come); ties go to the longer trip.
    """
    n = len(starts)
    agents = np.arange(n)
    through = path_visits(graph, starts, dist)
    goal_cross = through[goals] - 1  # minus the robot's own arrival
    start_cross = through[starts] - 1
    length = dist[agents, starts].astype(np.int64)
    prio = np.zeros(n, dtype=np.int64) if priorities is None else np.asarray(priorities, np.int64)
    keys = np.lexsort((-length, goal_cross - start_cross, -prio))
    return [int(a) for a in keys]
