"""What the paper's method does on the two bundled paper scenarios, pinned.

scenarios/paper.rmv is the set-up of the paper's figures, laid out so that the method works
there as in the figures: every robot detours around boundary lines by the virtual-path
waypoints and all six arrive, checker clean. scenarios/paper-deadlock.rmv shows where the
method fails: a DC deadlock in a corridor and an overlap the two-corner DC check misses.
docs/paper.md ("Results on the bundled scenarios") quotes the numbers pinned here; a change
to the planner, the simulator or the checker that alters them shows up as a failure.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from robomove import dsl, geometry, resources
from robomove.model import AddRobot, Point, Scenario
from robomove.planners import get_planner
from robomove.planners.paper import dc_collision
from robomove.results import compute_results
from robomove.simulate import RunOutcome, simulate
from robomove.verify import Violation, verify

PAPER = "paper.rmv"
DEADLOCK = "paper-deadlock.rmv"


@cache
def _scenario(name: str) -> Scenario:
    return dsl.load(resources.scenario_path(name))


@cache
def _run(name: str, planner: str) -> tuple[RunOutcome, tuple[Violation, ...]]:
    """One run of a bundled scenario (cached: runs are deterministic, tests share them)."""
    sc = _scenario(name)
    out = simulate(sc, get_planner(planner), time_limit=20.0, rng=np.random.default_rng(0))
    return out, tuple(verify(sc, out.trajectory))


def _arrivals(name: str, planner: str) -> dict[str, float | None]:
    out, found = _run(name, planner)
    res = compute_results(_scenario(name), out.trajectory, violations=found)
    return {r.name: r.arrived for r in res.robots}


def _position(out: RunOutcome, robot: str, t: float) -> Point:
    """Where `robot` is at the step time `t` (a breakpoint of its track)."""
    tr = out.trajectory.tracks[robot]
    k = int(np.flatnonzero(np.isclose(tr.times, t))[0])
    return (float(tr.xy[k][0]), float(tr.xy[k][1]))


def _visits(out: RunOutcome, robot: str, point: Point) -> bool:
    xy = out.trajectory.tracks[robot].xy
    return bool(np.any(np.all(np.isclose(xy, point), axis=1)))


# ------------------------------------------------------------------ paper.rmv, paper method


def test_paper_scenario_keeps_the_figures_set_up() -> None:
    sc = _scenario(PAPER)
    assert sc.planner == "hybrid"
    xs = [p[0] for p in sc.workspace]
    ys = [p[1] for p in sc.workspace]
    assert (max(xs) - min(xs), max(ys) - min(ys)) == (640, 480)
    # every robot's straight line meets a boundary line: each one needs the virtual path
    for robot in sc.all_robots():
        assert any(
            geometry.swept_square_meets_segment(robot.start, robot.goal, 20, a, b)
            for wall in sc.walls
            for a, b in wall.segments()
        ), robot.name


def test_paper_method_brings_every_robot_home_checker_clean() -> None:
    out, found = _run(PAPER, "paper")
    assert out.status == "solved"
    assert out.not_arrived == ()
    assert not any("deadlock" in m for _t, m in out.planner_messages)
    assert found == ()
    assert out.entered["5"] == pytest.approx(6.0)
    assert _arrivals(PAPER, "paper") == {
        "0": 29.0,
        "1": 29.0,
        "2": 27.0,
        "3": 22.0,
        "4": 28.0,
        "5": 27.0,
    }


@pytest.mark.parametrize(
    ("robot", "waypoint", "rule"),
    [
        ("0", (360.0, 40.0), "forward into vertical v2: (top x - 20, top y - 20)"),
        ("0", (440.0, 20.0), "forward into vertical v3: (top x - 20, top y - 20)"),
        ("5", (260.0, 180.0), "forward into horizontal h2 from above: (right x, y - 20)"),
        ("2", (540.0, 280.0), "backward into vertical v4: (top x, top y - 20)"),
        ("4", (600.0, 320.0), "backward into vertical v5: (top x, top y - 20)"),
        ("5", (100.0, 140.0), "v1 hangs from the top: forward, bottom end (x - 20, y)"),
        ("1", (500.0, 320.0), "forward into horizontal h4 from below: mirror (right x, y)"),
        ("2", (120.0, 200.0), "backward into horizontal h2 from below: (left x - 20, y)"),
    ],
)
def test_paper_method_detours_by_the_virtual_path_waypoints(
    robot: str, waypoint: Point, rule: str
) -> None:
    out, _ = _run(PAPER, "paper")
    assert _visits(out, robot, waypoint), rule


# -------------------------------------------------------------- paper-deadlock.rmv, paper


def test_paper_method_deadlocks_in_the_corridor() -> None:
    out, _ = _run(DEADLOCK, "paper")
    assert out.status == "incomplete"
    assert out.not_arrived == ("2", "3")
    assert any("deadlock at 8" in m for _t, m in out.planner_messages)
    assert _arrivals(DEADLOCK, "paper") == {"0": 5.0, "1": 5.0, "2": None, "3": None}
    # DC stops each one in front of the other, a robot's width apart on their common line
    ends = {n: tuple(float(c) for c in out.trajectory.tracks[n].xy[-1]) for n in ("2", "3")}
    assert ends == {"2": (140.0, 200.0), "3": (180.0, 200.0)}


def test_two_corner_check_misses_the_overlap_and_the_checker_reports_it() -> None:
    out, found = _run(DEADLOCK, "paper")
    a, b = _position(out, "0", 3.0), _position(out, "1", 3.0)
    assert (a, b) == ((120.0, 72.0), (110.0, 80.0))
    assert geometry.square_overlaps_square(a, b, 20)
    assert not dc_collision(b, a, 20)  # robot 1's step into robot 0 passes DC
    assert [(v.kind, v.subjects) for v in found] == [("robot-robot", ("0", "1"))]
    assert 2.0 < found[0].time < 3.0


# ------------------------------------------------------------------ the other planners


@pytest.mark.parametrize("name", [PAPER, DEADLOCK])
@pytest.mark.parametrize("planner", ["hybrid", "lacam", "prioritized"])
def test_guaranteeing_planners_solve_both_files(name: str, planner: str) -> None:
    out, found = _run(name, planner)
    assert out.status == "solved", out.messages
    assert found == ()


def test_depot_robots_enter_one_by_one_through_the_same_door() -> None:
    """Every robot of the depot starts on one square: each enters once the one before has
    left it, all arrive, and the checker finds nothing."""
    scenario = _scenario("depot.rmv")
    out = simulate(scenario, get_planner("hybrid", refine=0), time_limit=30)
    assert out.status == "solved"
    assert verify(scenario, out.trajectory) == []
    times = {e.action.robot.name: e.time for e in scenario.events if isinstance(e.action, AddRobot)}
    assert all(out.entered[name] >= t for name, t in times.items())
    assert any(out.entered[name] > t for name, t in times.items())
    order = sorted(out.entered.values())
    assert len(set(order)) == len(order)  # one at a time through the door
