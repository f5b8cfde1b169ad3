"""Hybrid's default refinement leaves time for the replans of later events, and the events
after a timeout still happen in the trajectory.

By default hybrid refines every complete plan for a share of the run's time left
(robomove.planners.lattice._REFINE_SHARE), shared with the replans of the events still to come.
The test stands in for a refinement that keeps improving until its deadline (which refine_plan's
contract allows) with one that returns the plan unchanged at its deadline, so that a tiny
scenario with twelve events shows the budget policy in about a second. After a timeout the
scenario's later events (a robot removed, a block lifted) must still be in the trajectory, or
the checker reports presence violations.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from robomove.dsl import load
from robomove.mapf import refine as refine_module
from robomove.mapf.graph import GridGraph, IntArray
from robomove.mapf.refine import RefineOptions, RefineResult, RefineStats
from robomove.planners import get_planner
from robomove.planners.base import PlanResult, Problem
from robomove.simulate import simulate
from robomove.verify import verify


def _busy_refine(
    graph: GridGraph,
    paths: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32] | None = None,
    options: RefineOptions | None = None,
    progress: Callable[[int], None] | None = None,
) -> RefineResult:
    """A refinement that works until its deadline and finds nothing better (allowed)."""
    while time.monotonic() < deadline:
        time.sleep(min(0.005, max(0.0, deadline - time.monotonic())))
    n = len(goals)
    soc = int(np.sum(paths != goals[None, :])) if n else 0
    return RefineResult(paths, RefineStats(soc, soc, 0, stop_reason="deadline"))


def _many_events(tmp_path: Path) -> Path:
    lines = [
        'title "twelve events"',
        "workspace 200 x 200",
        "grid 20",
        "robot a (0,0) -> (180,180)",
        "robot b (180,0) -> (0,180)",
    ]
    for k in range(6):
        lines.append(f"at {2 * k + 1} add block k{k} (80,80) 20 x 20")
        lines.append(f"at {2 * k + 2} remove block k{k}")
    path = tmp_path / "events.rmv"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.slow
def test_default_refinement_leaves_time_for_later_events(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc = load(_many_events(tmp_path))
    # without refinement the run is solved well within the limit (about 25 ms of planning)
    plain = simulate(sc, get_planner("hybrid", refine=0.0), time_limit=1.0)
    assert plain.status == "solved"
    monkeypatch.setattr(refine_module, "refine_plan", _busy_refine)
    out = simulate(sc, get_planner("hybrid"), time_limit=1.0, rng=np.random.default_rng(0))
    # refinement is an improvement on a plan that exists: it must not cost the run its plans
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory) == []


class _TimesOut:
    """A planner whose every answer is that the time limit ended its search."""

    name = "times-out"

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        return PlanResult("timeout", {}, message="no time")


def test_events_after_a_timeout_still_happen(tmp_path: Path) -> None:
    # once the time limit ends the run, the trajectory still has to honour the scenario's
    # later events: a robot removed at 5 s must not be present then (nor a block lifted at
    # 4 s), else the checker reports "presence" violations the planner never caused
    path = tmp_path / "later.rmv"
    path.write_text(
        "workspace 200 x 200\ngrid 20\nrobot a (0,0) -> (180,180)\nrobot b (180,0) -> (0,180)\n"
        "at 2 add block k (80,80) 20 x 20\nat 4 remove block k\nat 5 remove robot a\n"
    )
    sc = load(path)
    out = simulate(sc, _TimesOut(), time_limit=1.0)
    assert out.status == "timeout"
    assert verify(sc, out.trajectory) == []
