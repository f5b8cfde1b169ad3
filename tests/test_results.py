"""Results from a trajectory: arrivals, distances, waiting, statuses, JSON layout, tables."""

from __future__ import annotations

import io
import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console
from schema_check import schema, validate_results

from robomove.cli.tables import results_table, violations_table
from robomove.model import AddRobot, Event, RemoveRobot, Robot, Scenario
from robomove.results import FORMAT, Results, compute_results, run_status
from robomove.trajectory import Track, Trajectory
from robomove.verify import Violation

BOX = ((0.0, 0.0), (400.0, 0.0), (400.0, 400.0), (0.0, 400.0))


def track(name: str, *pts: tuple[float, float, float], left: float | None = None) -> Track:
    arr = np.array(pts, dtype=float).reshape(-1, 3)
    return Track(name, arr[:, 0], arr[:, 1:], left)


def scenario() -> Scenario:
    return Scenario(
        workspace=BOX,
        robots=(
            Robot("a", (0, 0), (100, 0), priority=2),
            Robot("b", (0, 100), (100, 100)),
            Robot("c", (0, 200), (100, 200)),
            Robot("d", (0, 300), (100, 300)),
        ),
        events=(
            Event(3.0, RemoveRobot("c")),
            Event(1.0, AddRobot(Robot("e", (300, 300), (300, 340)))),
        ),
        title="results test",
    )


def run() -> Results:
    sc = scenario()
    tr = Trajectory(
        {
            # waits 1 s, moves 100 px in 5 s, arrives at 6 s and stays
            "a": track("a", (0, 0, 0), (1, 0, 0), (6, 100, 0)),
            # reaches its goal at 5 s, leaves it, comes back at 9 s
            "b": track(
                "b",
                (0, 0, 100),
                (5, 100, 100),
                (6, 80, 100),
                (7, 80, 100),
                (8, 100, 100),
                (9, 100, 100),
            ),
            # removed at 3 s on the way
            "c": track("c", (0, 0, 200), (5, 100, 200), left=3.0),
            # moves then is stuck until the end of the run
            "d": track("d", (0, 0, 300), (2, 40, 300)),
        },
        {},
        end_time=10.0,
    )
    return compute_results(
        sc, tr, violations=[], planner="test", plan_seconds=0.5, stats={"sum_of_costs": 12}
    )


def test_per_robot_figures() -> None:
    res = run()
    rows = {r.name: r for r in res.robots}
    assert [r.name for r in res.robots] == ["a", "b", "c", "d", "e"]
    a, b, c, d, e = (rows[n] for n in "abcde")
    assert (a.entered, a.arrived, a.distance, a.waiting, a.status) == (
        0.0,
        6.0,
        100.0,
        1.0,
        "arrived",
    )
    assert a.priority == 2
    # arrival is the last time it reached the goal; the 1 s pause at (80,100) is waiting
    assert (b.arrived, b.distance, b.waiting, b.status) == (8.0, 140.0, 1.0, "arrived")
    assert (c.arrived, c.distance, c.status) == (None, 60.0, "removed")
    assert c.waiting == 0.0
    # d is stuck from 2 s to the end at 10 s: 8 s waiting, not arrived
    assert (d.arrived, d.distance, d.waiting, d.status) == (None, 40.0, 8.0, "not_arrived")
    assert (e.entered, e.arrived, e.status) == (None, None, "never_entered")
    assert res.makespan == 8.0
    assert res.sum_of_arrival_times == 14.0
    assert res.status == "incomplete"  # d did not arrive


def test_json_layout_matches_the_contract() -> None:
    res = run()
    data = validate_results(json.loads(json.dumps(res.to_json())))
    assert set(data) == set(schema()["required"])  # every key, always
    for key in (
        "format",
        "scenario",
        "title",
        "planner",
        "status",
        "plan_seconds",
        "makespan",
        "sum_of_arrival_times",
        "robots",
        "violations",
        "verified",
    ):
        assert key in data
    assert data["format"] == FORMAT
    assert data["planner"] == "test" and data["plan_seconds"] == 0.5
    assert data["stats"]["sum_of_costs"] == 12
    assert data["stats"]["lower_bound_method"] == "visibility"
    assert data["stats"]["geometric_lower_bound"] > 0
    assert data["verified"] is True and data["violations"] == []
    assert set(data["robots"][0]) == {
        "name",
        "priority",
        "entered",
        "arrived",
        "distance",
        "waiting",
        "status",
    }
    assert data["robots"][4]["entered"] is None and data["robots"][4]["arrived"] is None


def test_violations_make_it_unverified_and_run_checker_by_default() -> None:
    sc = Scenario(workspace=BOX, robots=(Robot("a", (0, 0), (40, 0)), Robot("b", (40, 0), (0, 0))))
    tr = Trajectory(
        {"a": track("a", (0, 0, 0), (2, 40, 0)), "b": track("b", (0, 40, 0), (2, 0, 0))}, {}, 2.0
    )
    res = compute_results(sc, tr)  # the checker runs here
    assert not res.verified
    assert res.to_json()["violations"][0]["kind"] == "robot-robot"
    assert res.status == "collided"  # both arrived, through each other: not solved
    assert res.planner == sc.planner


def test_run_status_helper() -> None:
    res = run()
    assert run_status(res.robots) == "incomplete"
    # e never entered: not every robot arrived
    assert run_status([r for r in res.robots if r.name != "d"]) == "incomplete"
    assert run_status([r for r in res.robots if r.name not in "de"]) == "solved"
    assert run_status([]) == "solved"
    assert run_status([], simulated="timeout") == "timeout"
    assert run_status([], deadlock=True) == "deadlock"
    clash = Violation("robot-wall", ("a", "w"), 1.0, (0.0, 0.0))
    fast = Violation("too-fast", ("a",), 1.0, (0.0, 0.0))
    assert run_status(res.robots, [fast]) == "invalid"
    assert run_status(res.robots, [fast, clash], deadlock=True) == "collided"


def test_a_robot_removed_before_it_entered_counts_as_removed() -> None:
    sc = Scenario(
        workspace=BOX,
        robots=(Robot("a", (0, 0), (0, 0)),),
        events=(Event(1.0, AddRobot(Robot("b", (0, 0), (40, 0)))), Event(2.0, RemoveRobot("b"))),
    )
    res = compute_results(sc, Trajectory({"a": track("a", (0, 0, 0))}, {}, 3.0), violations=[])
    assert [(r.name, r.status) for r in res.robots] == [("a", "arrived"), ("b", "removed")]
    assert res.status == "solved"


def test_tables_render() -> None:
    res = run()
    buf = io.StringIO()
    console = Console(file=buf, width=120, color_system=None)
    console.print(results_table(res))
    console.print(
        violations_table(
            [Violation("too-fast", ("a",), 1.25, (10.0, 10.0), "robot a moves at 40 px/s")]
        )
    )
    text = buf.getvalue()
    for word in (
        "robot",
        "waiting",
        "never entered",
        "not arrived",
        "too-fast",
        "1.250",
        "makespan 8.0",
    ):
        assert word in text


@settings(max_examples=60)
@given(
    st.lists(
        st.tuples(st.integers(0, 3), st.integers(-2, 2), st.integers(-2, 2)),
        min_size=1,
        max_size=12,
    )
)
def test_figures_are_consistent(steps) -> None:
    # a random walk: distance is the sum of step lengths; waiting + moving time <= presence
    t, x, y = 0.0, 100.0, 100.0
    pts = [(t, x, y)]
    for dt, dx, dy in steps:
        t += dt + 1
        x, y = x + 10 * dx, y + 10 * dy
        pts.append((t, x, y))
    goal = (x, y)
    sc = Scenario(workspace=BOX, robots=(Robot("r", (100, 100), goal),))
    res = compute_results(sc, Trajectory({"r": track("r", *pts)}, {}, t + 5), violations=[])
    validate_results(json.loads(json.dumps(res.to_json())))
    r = res.robots[0]
    lengths = [np.hypot(b[1] - a[1], b[2] - a[2]) for a, b in itertools.pairwise(pts)]
    assert r.distance == pytest.approx(sum(lengths))
    assert r.status == "arrived" and r.arrived is not None
    assert r.arrived <= t
    moving = sum(b[0] - a[0] for a, b, ln in zip(pts, pts[1:], lengths, strict=False) if ln > 0)
    assert r.waiting + moving == pytest.approx(r.arrived)
