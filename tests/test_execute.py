"""Timing lattice plans: synchronous steps, own speeds in the plan's order, legs, events."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from strategies_mapf import Generated, solvable_scenarios

from robomove.mapf.conflict import plan_violations
from robomove.mapf.lacam import solve_lacam
from robomove.mapf.prioritized import solve_prioritized
from robomove.model import Robot, Scenario
from robomove.planners.execute import compress, execute_plan
from robomove.planners.roadmap import Lattice, build_lattice
from robomove.trajectory import Track, Trajectory
from robomove.verify import verify


def _trajectory(
    sc: Scenario, names: list[str], tracks: list[tuple[np.ndarray, np.ndarray]]
) -> Trajectory:
    end = max(float(t[-1]) for t, _ in tracks)
    return Trajectory(
        {n: Track(n, t, xy) for n, (t, xy) in zip(names, tracks, strict=True)}, {}, end
    )


def _plan(sc: Scenario) -> tuple[Lattice, np.ndarray, list[Robot]]:
    lat = build_lattice(sc, sc.walls, sc.blocks)
    robots = list(sc.robots)
    starts = np.array([lat.anchor(r.name, r.start, "start") for r in robots])
    goals = np.array([lat.anchor(r.name, r.goal, "goal") for r in robots])
    res = solve_prioritized(
        lat.graph, starts, goals, deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
    )
    if res.status != "solved":  # the decoupled planner may leave robots short: use the complete one
        res = solve_lacam(
            lat.graph, starts, goals, deadline=time.monotonic() + 10, rng=np.random.default_rng(0)
        )
    assert res.status == "solved" and res.paths is not None
    assert plan_violations(lat.graph, res.paths) == []
    return lat, res.paths, robots


def _entries(
    times: np.ndarray, xy: np.ndarray, node_xy: dict[tuple[float, float], int]
) -> list[tuple[float, int]]:
    """(time of arrival, node) for every lattice node a track arrives at."""
    out = []
    for k in range(1, len(times)):
        p = (float(xy[k, 0]), float(xy[k, 1]))
        if p in node_xy and tuple(xy[k - 1]) != p:
            out.append((float(times[k]), node_xy[p]))
    return out


@pytest.mark.slow
@settings(max_examples=40)
@given(solvable_scenarios(max_robots=20))
def test_own_speeds_keep_the_plan_order_and_pass_the_checker(gen: Generated) -> None:
    sc = gen.scenario
    lat, paths, robots = _plan(sc)
    speeds = [sc.speed_of(r) for r in robots]
    run = execute_plan(
        lat,
        paths,
        start_time=0.0,
        speeds=speeds,
        origins=[r.start for r in robots],
        targets=[None if lat.node_at(r.goal) >= 0 else r.goal for r in robots],
    )
    assert run.stuck == []
    names = [r.name for r in robots]
    assert verify(sc, _trajectory(sc, names, run.tracks)) == []
    for (_t, xy), r in zip(run.tracks, robots, strict=True):
        assert tuple(xy[-1]) == r.goal
    # every node is entered in the plan's order
    node_xy = {lat.position(v): v for v in range(lat.graph.num_nodes)}
    seen: dict[int, list[tuple[float, int]]] = {}
    for i, (t, xy) in enumerate(run.tracks):
        entries = _entries(t, xy, node_xy)
        if (float(xy[0, 0]), float(xy[0, 1])) not in node_xy:
            entries = entries[1:]  # the start leg onto the lattice is not a plan move
        for when, v in entries:
            seen.setdefault(v, []).append((when, i))
    for v, visits in seen.items():
        plan_order = []
        for step in range(1, len(paths)):
            for i in np.nonzero((paths[step] == v) & (paths[step - 1] != v))[0].tolist():
                plan_order.append(i)
        by_time = [i for _w, i in sorted(visits)]
        assert by_time == plan_order[: len(by_time)], (v, by_time, plan_order)


def test_same_speed_steps_are_synchronous() -> None:
    sc = Scenario(
        workspace=((0, 0), (100, 0), (100, 20), (0, 20)),
        robots=(Robot("a", (0, 0), (60, 0)),),
        speed_setting=40.0,
    )
    lat, paths, _robots = _plan(sc)
    run = execute_plan(
        lat,
        paths,
        start_time=2.0,
        speeds=[40.0],
        origins=[(0, 0)],
        targets=[None],
    )
    times, xy = run.tracks[0]
    # a breakpoint at every node passed: the simulator may stop a robot at the end of a piece
    assert times.tolist() == [2.0, 2.5, 3.0, 3.5]
    assert xy[:, 0].tolist() == [0.0, 20.0, 40.0, 60.0]
    assert run.arrival == [3.5]


def test_a_fast_follower_never_overtakes_its_slow_leader() -> None:
    sc = Scenario(
        workspace=((0, 0), (200, 0), (200, 20), (0, 20)),
        robots=(
            Robot("lead", (20, 0), (180, 0), speed=10),
            Robot("fast", (0, 0), (160, 0), speed=40),
        ),
    )
    lat, paths, robots = _plan(sc)
    run = execute_plan(
        lat,
        paths,
        start_time=0.0,
        speeds=[10.0, 40.0],
        origins=[r.start for r in robots],
        targets=[None, None],
    )
    assert verify(sc, _trajectory(sc, ["lead", "fast"], run.tracks)) == []
    # the follower arrives one step of the leader after it: no earlier than the leader does
    assert run.arrival[1] >= run.arrival[0] - 1e-9
    assert run.arrival[0] == 16.0  # the leader is never held up


def test_a_rotation_moves_in_lockstep_at_the_slowest_speed() -> None:
    # pitch 20, size 10: right-angle following is safe, so four robots may rotate in a 2 x 2
    sc = Scenario(
        workspace=((0, 0), (40, 0), (40, 40), (0, 40)),
        robot_size_setting=10.0,
        grid_setting=20.0,
        robots=(
            Robot("a", (0, 0), (20, 0), speed=10),
            Robot("b", (20, 0), (20, 20), speed=20),
            Robot("c", (20, 20), (0, 20), speed=40),
            Robot("d", (0, 20), (0, 0), speed=30),
        ),
    )
    lat = build_lattice(sc, (), ())
    assert lat.graph.right_angle_follow
    idx = [lat.node_at(r.start) for r in sc.robots]
    paths = np.array([idx, idx[1:] + idx[:1]])
    assert plan_violations(lat.graph, paths) == []
    run = execute_plan(
        lat,
        paths,
        start_time=0.0,
        speeds=[10.0, 20.0, 40.0, 30.0],
        origins=[r.start for r in sc.robots],
        targets=[None] * 4,
    )
    assert run.arrival == [2.0] * 4
    assert verify(sc, _trajectory(sc, [r.name for r in sc.robots], run.tracks)) == []


def test_off_lattice_goals_side_by_side() -> None:
    sc = Scenario(
        workspace=((0, 0), (120, 0), (120, 60), (0, 60)),
        robots=(
            Robot("a", (0, 0), (47, 33)),
            Robot("b", (0, 20), (67, 33)),
            Robot("c", (100, 40), (27, 37)),
        ),
    )
    lat, paths, robots = _plan(sc)
    run = execute_plan(
        lat,
        paths,
        start_time=0.0,
        speeds=[20.0] * 3,
        origins=[r.start for r in robots],
        targets=[r.goal for r in robots],
    )
    assert run.stuck == []
    assert [tuple(xy[-1]) for _t, xy in run.tracks] == [r.goal for r in robots]
    assert verify(sc, _trajectory(sc, ["a", "b", "c"], run.tracks)) == []


def test_compress_keeps_the_motion() -> None:
    t = np.array([0.0, 1, 1, 2, 3, 4, 5])
    xy = np.array([[0.0, 0], [0, 0], [0, 0], [0, 0], [20, 0], [40, 0], [40, 0]])
    ct, cxy = compress(t, xy)
    assert ct.tolist() == [0.0, 2.0, 3.0, 4.0, 5.0]
    mt, mxy = compress(t, xy, merge_moves=True)
    assert mt.tolist() == [0.0, 2.0, 4.0, 5.0]
    for tt in np.linspace(0, 5, 41):
        for a, b in ((ct, cxy), (mt, mxy)):
            assert np.interp(tt, a, b[:, 0]) == np.interp(tt, t, xy[:, 0])
