"""The discrete core: multi-agent path finding on a 4-connected grid graph.

It knows nothing of scenarios, robots or the simulator: its input is a `GridGraph`, start and
goal node ids, a deadline and a random generator; its output is a plan, one row of node ids per
time step. robomove.planners.lattice builds the graph from a scenario and times the plan.
"""

from __future__ import annotations

from robomove.mapf.distances import DistanceTimeout, distance_table, lower_bound
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GridGraph, IntArray, MapfResult, arrivals
from robomove.mapf.lacam import solve_lacam, sum_of_costs
from robomove.mapf.prioritized import solve_prioritized
from robomove.mapf.refine import RefineResult, RefineStats, refine_plan, tighten

__all__ = [
    "DistanceTimeout",
    "GridGraph",
    "IntArray",
    "InvalidInstance",
    "MapfResult",
    "RefineResult",
    "RefineStats",
    "arrivals",
    "distance_table",
    "lower_bound",
    "refine_plan",
    "solve_lacam",
    "solve_prioritized",
    "sum_of_costs",
    "tighten",
]
