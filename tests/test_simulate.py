"""The run loop (robomove.simulate), tested with trivial planners independent of the paper's.

`StraightPlanner` sends every robot straight to its goal in one linear piece; `StepPlanner`
walks it there in S-sized steps, x first, then y, so robots are often mid-move at events.
Both ignore each other: the loop, not the planner, is under test.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove import geometry
from robomove.model import (
    AddRobot,
    AddWall,
    Event,
    Point,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
    overlap_tolerance,
)
from robomove.planners.base import PlanResult, Problem, Status
from robomove.simulate import default_horizon, obstacle_key, simulate

BOX = ((0.0, 0.0), (640.0, 0.0), (640.0, 480.0), (0.0, 480.0))
Tracks = dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]


class Recorder:
    """Keeps every problem it was asked."""

    name = "recorder"

    def __init__(self) -> None:
        self.problems: list[Problem] = []


class StraightPlanner(Recorder):
    name = "straight"

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        self.problems.append(problem)
        tracks: Tracks = {}
        for s in problem.robots:
            (x, y), (gx, gy) = s.position, s.robot.goal
            dt = max(abs(gx - x), abs(gy - y)) / s.speed
            tracks[s.robot.name] = (np.array([s.ready, s.ready + dt]), np.array([[x, y], [gx, gy]]))
        return PlanResult("solved", tracks)


class StepPlanner(Recorder):
    name = "steps"

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        self.problems.append(problem)
        size = problem.scenario.robot_size
        tracks: Tracks = {}
        for s in problem.robots:
            t, (x, y) = s.ready, s.position
            gx, gy = s.robot.goal
            times, xy = [t], [(x, y)]
            while (x, y) != (gx, gy):
                if x != gx:
                    x = gx if abs(gx - x) <= size else x + math.copysign(size, gx - x)
                else:
                    y = gy if abs(gy - y) <= size else y + math.copysign(size, gy - y)
                t += size / s.speed
                times.append(t)
                xy.append((x, y))
            tracks[s.robot.name] = (np.array(times), np.array(xy))
        return PlanResult("solved", tracks)


class FixedStatus(StraightPlanner):
    """Moves nobody and reports a given status."""

    def __init__(self, status: Status) -> None:
        super().__init__()
        self.status = status

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        self.problems.append(problem)
        return PlanResult(self.status, {}, tuple(s.robot.name for s in problem.robots), "no")


class Shuttle(Recorder):
    """Goes back and forth for ever (until the horizon it is given)."""

    name = "shuttle"

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        self.problems.append(problem)
        tracks: Tracks = {}
        for s in problem.robots:
            x, y = s.position
            n = int((problem.horizon - s.ready) / 1.0) + 3
            times = s.ready + np.arange(n, dtype=np.float64)
            xs = x + 20.0 * (np.arange(n) % 2)
            tracks[s.robot.name] = (times, np.stack([xs, np.full(n, y)], axis=1))
        return PlanResult("solved", tracks)


def scenario(*robots: Robot, **kw: object) -> Scenario:
    return Scenario(workspace=BOX, robots=robots, **kw)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- the basics


def test_straight_robot_arrives_in_one_piece() -> None:
    p = StraightPlanner()
    out = simulate(scenario(Robot("a", (0, 0), (200, 100))), p)
    tr = out.trajectory.tracks["a"]
    # speed is per axis: 200 px in x at 20 px/s takes 10 s
    assert tr.times.tolist() == [0.0, 10.0]
    assert tr.xy.tolist() == [[0, 0], [200, 100]]
    assert out.status == "solved" and out.not_arrived == ()
    assert out.trajectory.end_time == 10.0
    assert len(p.problems) == 1 and out.replans == 1
    assert out.entered == {"a": 0.0}
    assert out.plan_seconds >= 0.0


def test_problem_lists_robots_in_priority_order_and_the_horizon() -> None:
    p = StraightPlanner()
    sc = scenario(
        Robot("a", (0, 0), (100, 0)),
        Robot("b", (0, 40), (100, 40), priority=3),
        Robot("c", (0, 80), (100, 80), speed=40),
        events=(Event(1.0, AddRobot(Robot("d", (0, 120), (100, 120), priority=3))),),
    )
    out = simulate(sc, p, horizon=50.0)
    assert [s.robot.name for s in p.problems[0].robots] == ["b", "a", "c"]
    assert [s.robot.name for s in p.problems[1].robots] == ["b", "d", "a", "c"]
    assert p.problems[0].horizon == 50.0
    assert p.problems[0].robots[2].speed == 40.0
    assert out.priority == ("b", "d", "a", "c")
    assert out.entered["d"] == 1.0


def test_robot_in_the_middle_of_a_move_finishes_it() -> None:
    p = StepPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        walls=(Wall("w", ((300, 300), (400, 300))),),
        events=(Event(2.5, RemoveObstacle("w")),),
    )
    out = simulate(sc, p)
    state = p.problems[1].robots[0]
    # at 2.5 it is halfway from (40, 0) to (60, 0): ready at 3 on (60, 0)
    assert (state.position, state.ready) == ((60.0, 0.0), 3.0)
    assert p.problems[1].walls == ()
    tr = out.trajectory.tracks["a"]
    assert tr.position(2.5) == (50.0, 0.0)
    assert tr.times.tolist() == [float(k) for k in range(11)]
    assert out.trajectory.obstacles == {"w": [(0.0, 2.5)]}


def test_robot_at_a_breakpoint_is_ready_at_once() -> None:
    p = StepPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        events=(Event(3.0, AddRobot(Robot("b", (0, 200), (40, 200)))),),
    )
    simulate(sc, p)
    state = p.problems[1].robots[0]
    assert (state.position, state.ready) == ((60.0, 0.0), 3.0)


def test_remove_robot_cuts_its_track() -> None:
    p = StraightPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        Robot("b", (0, 40), (400, 40)),
        events=(Event(4.0, RemoveRobot("b")),),
    )
    out = simulate(sc, p)
    tb = out.trajectory.tracks["b"]
    assert tb.times.tolist() == [0.0, 4.0]
    assert tb.xy.tolist()[-1] == [80.0, 40.0]
    assert tb.left == 4.0
    assert tb.position(4.0) is None and tb.position(3.0) == (60.0, 40.0)
    assert [s.robot.name for s in p.problems[1].robots] == ["a"]
    assert out.status == "solved"  # removed robots count as done
    assert out.trajectory.end_time == 10.0


def test_events_at_one_time_run_in_file_order() -> None:
    # b stands where c wants to start; b is removed at 2, then c is added at 2: it enters at 2
    sc = scenario(
        Robot("b", (100, 100), (100, 100)),
        events=(
            Event(2.0, RemoveRobot("b")),
            Event(2.0, AddRobot(Robot("c", (110, 100), (300, 100)))),
        ),
    )
    out = simulate(sc, StraightPlanner())
    assert out.entered["c"] == 2.0
    assert not any("entered at" in m for m in out.messages)


# --------------------------------------------------------------------------- deferred entry


def test_robot_added_onto_an_occupied_start_enters_later() -> None:
    """a walks (0,0) -> (200,0) in 1 s steps of 20 px; c wants to start at (100, 0) at 4.5.
    a's square covers it until a stands on (120, 0) at t = 6 (touching is clear)."""
    p = StepPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        events=(Event(4.5, AddRobot(Robot("c", (100, 0), (100, 200)))),),
    )
    out = simulate(sc, p)
    assert out.entered["c"] == pytest.approx(6.0)
    assert out.trajectory.tracks["c"].times[0] == pytest.approx(6.0)
    assert any("entered at 6" in m for m in out.messages)
    assert out.status == "solved"


def test_entry_waits_for_an_in_progress_move_to_clear() -> None:
    """At 1, a is in one long move from (0, 0) to (200, 0) that crosses c's start (100, 0):
    c must wait until a has gone by, not enter in front of it."""
    p = StraightPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        events=(Event(1.0, AddRobot(Robot("c", (100, 0), (100, 200)))),),
    )
    out = simulate(sc, p)
    # a passes x = 100..120 and is clear of c's square once its left edge reaches 120: t = 6
    assert out.entered["c"] == pytest.approx(6.0)


def test_robot_whose_start_is_never_clear_never_enters() -> None:
    sc = scenario(
        Robot("a", (100, 0), (100, 0)),
        events=(Event(1.0, AddRobot(Robot("c", (110, 10), (300, 300)))),),
    )
    out = simulate(sc, StraightPlanner())
    assert "c" not in out.entered and "c" not in out.trajectory.tracks
    assert "c" in out.never_entered
    assert any("never entered" in m for m in out.messages)


def test_robot_removed_before_it_could_enter() -> None:
    sc = scenario(
        Robot("a", (100, 0), (100, 0)),
        events=(
            Event(1.0, AddRobot(Robot("c", (110, 10), (300, 300)))),
            Event(2.0, RemoveRobot("c")),
        ),
    )
    out = simulate(sc, StraightPlanner())
    assert out.never_entered == {}
    assert any("removed at 2 before it could enter" in m for m in out.messages)


# --------------------------------------------------------------------------- deferred raise


def test_wall_added_under_a_robot_is_raised_after_it_left() -> None:
    """At 2.5 a is between (40,0) and (60,0); the wall x = 70 is inside the rest of that move
    and of the next one until a's left edge reaches 70, at t = 3.5."""
    p = StepPlanner()
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        events=(Event(2.5, AddWall(Wall(None, ((70, -10), (70, 30))))),),
    )
    out = simulate(sc, p)
    key = obstacle_key(sc, 0)
    assert key == "@0"
    assert out.raised[key] == pytest.approx(3.5, abs=1e-6)
    ((start, end),) = out.trajectory.obstacles[key]
    assert start == pytest.approx(3.5, abs=1e-6) and end is None
    assert any("raised at 3.5" in m for m in out.messages)
    # the replan at the raise sees the wall; a is mid-move and ready at 4 on (80, 0)
    last = p.problems[-1]
    assert len(last.walls) == 1
    assert (last.robots[0].position, last.robots[0].ready) == ((80.0, 0.0), 4.0)
    # and nobody ever had the wall inside: from its raise on, a's square is right of it
    tr = out.trajectory.tracks["a"]
    for t in np.linspace(out.raised[key] + 1e-6, 10, 50):
        pos = tr.position(float(t))
        assert pos is not None
        assert not geometry.square_meets_segment(pos, 20, (70, -10), (70, 30))


def test_wall_on_free_ground_is_raised_at_once() -> None:
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        events=(Event(2.0, AddWall(Wall("w", ((300, 300), (400, 300))))),),
    )
    out = simulate(sc, StraightPlanner())
    assert out.raised == {"w": 2.0}
    assert out.trajectory.obstacles == {"w": [(2.0, None)]}


def test_wall_under_a_parked_robot_is_never_raised_and_removal_cancels() -> None:
    sc = scenario(
        Robot("a", (100, 100), (100, 100)),
        events=(
            Event(1.0, AddWall(Wall("w", ((90, 110), (130, 110))))),
            Event(1.0, AddWall(Wall("v", ((95, 105), (135, 105))))),
            Event(5.0, RemoveObstacle("v")),
        ),
    )
    out = simulate(sc, StraightPlanner())
    assert out.raised == {}
    assert any("w was never raised" in m for m in out.messages)
    assert any("v was removed at 5 before it could be raised" in m for m in out.messages)


# --------------------------------------------------------------------------- ends and statuses


def test_horizon_ends_a_run_that_never_finishes() -> None:
    out = simulate(scenario(Robot("a", (0, 0), (300, 0))), Shuttle(), horizon=7.5)
    assert out.trajectory.end_time == 7.5
    tr = out.trajectory.tracks["a"]
    assert tr.times[-1] == 7.5
    assert out.status == "incomplete" and out.not_arrived == ("a",)


@pytest.mark.parametrize(
    ("said", "status"),
    [("infeasible", "infeasible"), ("incomplete", "incomplete"), ("timeout", "timeout")],
)
def test_planner_status_is_reported_honestly(said: Status, status: Status) -> None:
    out = simulate(scenario(Robot("a", (0, 0), (300, 0))), FixedStatus(said))
    assert out.status == status
    assert out.not_arrived == ("a",)
    assert out.trajectory.tracks["a"].xy.tolist()[-1] == [0.0, 0.0]


def test_planner_claiming_solved_is_not_believed() -> None:
    out = simulate(scenario(Robot("a", (0, 0), (300, 0))), FixedStatus("solved"))
    assert out.status == "incomplete"


def test_no_time_at_all_is_a_timeout() -> None:
    p = StraightPlanner()
    out = simulate(scenario(Robot("a", (0, 0), (300, 0))), p, time_limit=0.0)
    assert out.status == "timeout"
    assert p.problems == []


def test_default_horizon_is_generous() -> None:
    sc = scenario(
        Robot("a", (0, 0), (300, 0)),
        Robot("b", (0, 40), (300, 40), speed=10),
        events=(Event(30.0, RemoveRobot("b")),),
    )
    # 30 + (2 + 2) * (640 + 480) / 10
    assert default_horizon(sc) == pytest.approx(30 + 4 * 1120 / 10)


# --------------------------------------------------------------------------- properties


@st.composite
def eventful(draw: st.DrawFn) -> Scenario:
    """Robots on a 20 px lattice with random adds and removes, built constructively."""
    n = draw(st.integers(1, 4))
    cells = draw(
        st.lists(
            st.tuples(st.integers(0, 15), st.integers(0, 11)),
            min_size=2 * n + 4,
            max_size=2 * n + 4,
            unique=True,
        )
    )
    pts: list[Point] = [(40.0 * c, 40.0 * r) for c, r in cells]
    robots = tuple(
        Robot(f"r{i}", pts[2 * i], pts[2 * i + 1], priority=draw(st.integers(0, 2)))
        for i in range(n)
    )
    events = []
    extra = draw(st.integers(0, 2))
    for j in range(extra):
        t = float(draw(st.integers(0, 20)))
        events.append(
            Event(t, AddRobot(Robot(f"e{j}", pts[2 * n + 2 * j], pts[2 * n + 2 * j + 1])))
        )
    if draw(st.booleans()):
        events.append(Event(float(draw(st.integers(0, 20))), RemoveRobot("r0")))
    events.sort(key=lambda e: e.time)
    return scenario(*robots, events=tuple(events))


@settings(max_examples=40)
@given(eventful(), st.sampled_from(["straight", "steps"]))
def test_runs_keep_their_invariants(sc: Scenario, which: str) -> None:
    planner = StraightPlanner() if which == "straight" else StepPlanner()
    out = simulate(sc, planner)
    traj = out.trajectory
    size = sc.robot_size
    assert traj.end_time <= out.horizon
    for robot in sc.all_robots():
        if robot.name not in traj.tracks:
            assert robot.name in out.never_entered
            continue
        tr = traj.tracks[robot.name]
        assert np.all(np.diff(tr.times) >= 0)
        assert tuple(tr.xy[0]) == robot.start
        assert tr.times[0] == out.entered[robot.name] >= sc.entry_time(robot.name)
    # at each entry, nobody present overlaps the start square, now or until its move ends
    for name, t in out.entered.items():
        robot = next(r for r in sc.all_robots() if r.name == name)
        for other, tr in traj.tracks.items():
            if (
                other == name
                or tr.entered is None
                or tr.entered > t
                or (tr.left is not None and tr.left <= t)
            ):
                continue
            pos = tr.position(t)
            assert pos is not None
            assert not geometry.square_overlaps_square(pos, robot.start, size)
            k = int(np.searchsorted(tr.times, t, side="right"))
            if k < len(tr.times) and tr.times[k - 1] < t:
                end = (float(tr.xy[k][0]), float(tr.xy[k][1]))
                # an overlap counts when deeper than the checker's tolerance (corner to corner
                # at an interpolated position is touching)
                inner = size - overlap_tolerance(size)
                assert (
                    geometry.moving_squares_overlap(pos, end, robot.start, robot.start, inner)
                    is None
                )
    # with planners that ignore each other, solved means every entered robot got home
    if out.status == "solved":
        for name, tr in traj.tracks.items():
            goal = next(r.goal for r in sc.all_robots() if r.name == name)
            assert tr.left is not None or tuple(tr.xy[-1]) == goal


def test_a_robot_waiting_mid_plan_is_ready_at_once() -> None:
    """An event in the middle of a wait does not hold the replan until the wait's end."""
    from robomove.simulate import _TrackBuilder

    b = _TrackBuilder("r", 0.0, (0.0, 0.0))
    b.splice(0.0, [0.0, 1.0, 9.0, 10.0], [(0.0, 0.0), (20.0, 0.0), (20.0, 0.0), (40.0, 0.0)])
    assert b.ready(0.5) == (1.0, (20.0, 0.0))  # moving: finishes its move
    assert b.ready(4.0) == (4.0, (20.0, 0.0))  # waiting: ready now
    assert b.ready(9.5) == (10.0, (40.0, 0.0))
