"""Planning a benchmark instance: the plan functions a run can use.

A plan function is ``fn(scenario, time_limit, rng) -> Attempt``: the continuous pipeline
(robomove.simulate with a planner of robomove.model.PLANNERS), a discrete solver straight on
the map's grid (GRID_PLANNERS), or any ``package.module:function`` of the user's.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from robomove.benchmark.mapimport import scenario_cells, scenario_free
from robomove.benchmark.records import GRID_PLANNERS, KNOWN_PLANNERS
from robomove.errors import RobomoveError
from robomove.mapf.graph import GridGraph
from robomove.model import PLANNERS, Scenario
from robomove.progress import ProgressSink
from robomove.trajectory import Track, Trajectory

IntArray = npt.NDArray[np.int64]


@dataclass
class Attempt:
    """A plan function's answer: its status, the trajectory (when any) and its figures."""

    status: Literal["solved", "timeout", "infeasible", "incomplete"]
    trajectory: Trajectory | None
    plan_seconds: float
    message: str = ""
    stats: dict[str, float | int | str] = field(default_factory=dict)


PlanFunction = Callable[[Scenario, float, np.random.Generator], Attempt]
"""``fn(scenario, time_limit, rng) -> Attempt``: plans an imported scenario within the limit."""


def plan_with_simulator(name: str, progress: ProgressSink | None = None) -> PlanFunction:
    """The real pipeline: robomove.simulate with planner `name` on the imported scenario;
    `progress` hears of its phases (robomove.progress)."""

    def run(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
        from robomove.planners import get_planner
        from robomove.simulate import simulate

        outcome = simulate(
            scenario, get_planner(name), time_limit=time_limit, rng=rng, progress=progress
        )
        notes = [f"path {outcome.stats['path']}"] if "path" in outcome.stats else []
        if outcome.planner_messages:  # the last plan's word, then the run's last fact
            at, said = outcome.planner_messages[-1]
            notes.append(f"planner at {at:g}: {said}")
        notes += outcome.messages[-1:]
        return Attempt(
            outcome.status,
            outcome.trajectory,
            outcome.plan_seconds,
            "; ".join(notes),
            outcome.stats,
        )

    return run


def plan_on_grid(name: str) -> PlanFunction:
    """A discrete solver straight on the grid of the map, its plan stepped at robot speed.

    This measures the MAPF solver alone (no roadmap, no timing of the plan by the executor),
    as MovingAI results are usually reported; the checker still judges the trajectory.
    """

    def run(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
        from robomove.planners.roadmap import right_angle_follow_is_safe

        free = scenario_free(scenario)
        graph = GridGraph.from_free(
            free,
            right_angle_follow=right_angle_follow_is_safe(scenario.grid, scenario.robot_size),
        )
        pairs = scenario_cells(scenario)
        starts = np.array([graph.index[y, x] for (x, y), _ in pairs], dtype=np.int64)
        goals = np.array([graph.index[y, x] for _, (x, y) in pairs], dtype=np.int64)
        t0 = time.monotonic()
        deadline = t0 + time_limit
        if name == "grid-lacam":
            from robomove.mapf.lacam import solve_lacam

            result = solve_lacam(graph, starts, goals, deadline=deadline, rng=rng)
        else:
            from robomove.mapf.prioritized import solve_prioritized

            result = solve_prioritized(graph, starts, goals, deadline=deadline, rng=rng)
        seconds = time.monotonic() - t0
        trajectory = None
        if result.paths is not None and result.status == "solved":
            trajectory = grid_trajectory(scenario, graph, result.paths)
        return Attempt(result.status, trajectory, seconds, result.message)

    return run


def resolve_planner(name: str, progress: ProgressSink | None = None) -> PlanFunction:
    """The plan function for a planner name or a ``module:function`` reference; `progress`
    hears of the phases of the planners of robomove.model.PLANNERS (the others say nothing)."""
    if name in PLANNERS:
        return plan_with_simulator(name, progress)
    if name in GRID_PLANNERS:
        return plan_on_grid(name)
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            fn = getattr(importlib.import_module(module_name), attr)
        except (ImportError, AttributeError) as exc:
            raise RobomoveError(f"cannot load planner function {name!r}: {exc}") from None
        if not callable(fn):
            raise RobomoveError(f"{name!r} is not a function")
        return fn  # type: ignore[no-any-return]
    raise RobomoveError(
        f"unknown planner {name!r}; choose one of {', '.join(KNOWN_PLANNERS)}"
        " or give package.module:function"
    )


def grid_trajectory(scenario: Scenario, graph: GridGraph, paths: IntArray) -> Trajectory:
    """A discrete plan (T+1, n node ids) as a Trajectory: one cell per grid/speed seconds.

    Each robot's trailing waits at its goal are dropped (a track holds its last point).
    """
    s = scenario.grid
    paths = np.asarray(paths, dtype=np.int64)
    tracks: dict[str, Track] = {}
    for i, robot in enumerate(scenario.robots):
        step = s / scenario.speed_of(robot)
        col = paths[:, i]
        last = len(col) - 1
        while last > 0 and col[last - 1] == col[last]:
            last -= 1
        xy = graph.cells[col[: last + 1]].astype(np.float64) * s
        times = np.arange(last + 1, dtype=np.float64) * step
        tracks[robot.name] = Track(robot.name, times, xy)
    end = max((tr.end for tr in tracks.values()), default=0.0)
    return Trajectory(tracks, {}, end)
