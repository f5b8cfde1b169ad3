"""The independent checker: one hand-made trajectory per violation kind, the touching cases,
tunnelling, and property tests against dense sampling and against robomove.geometry."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove import geometry
from robomove.model import (
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Event,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
)
from robomove.trajectory import Track, Trajectory
from robomove.verify import KINDS, Violation, verify

BOX = ((0.0, 0.0), (400.0, 0.0), (400.0, 400.0), (0.0, 400.0))
L_SHAPE = ((0.0, 0.0), (200.0, 0.0), (200.0, 80.0), (80.0, 80.0), (80.0, 200.0), (0.0, 200.0))


def scen(*robots: Robot, workspace=BOX, walls=(), blocks=(), events=(), speed=20.0) -> Scenario:
    return Scenario(
        workspace=workspace,
        walls=tuple(walls),
        blocks=tuple(blocks),
        robots=tuple(robots),
        events=tuple(events),
        speed_setting=speed,
    )


def track(name: str, *pts: tuple[float, float, float], left: float | None = None) -> Track:
    arr = np.array(pts, dtype=float).reshape(-1, 3)
    return Track(name, arr[:, 0], arr[:, 1:], left)


def traj(*tracks: Track, obstacles=None, end: float = 0.0) -> Trajectory:
    return Trajectory({t.name: t for t in tracks}, dict(obstacles or {}), end)


def motion_only(sc: Scenario, tr: Trajectory) -> list[Violation]:
    """The checker without the goal rule, for tests of one other rule."""
    return verify(sc, tr, goals=False)


def kinds(vs: list[Violation]) -> list[tuple[str, tuple[str, ...]]]:
    return [(v.kind, v.subjects) for v in vs]


def only(vs: list[Violation], kind: str) -> Violation:
    hits = [v for v in vs if v.kind == kind]
    assert len(hits) == 1, vs
    return hits[0]


# ----------------------------------------------------------------- one trajectory per kind


def test_robot_robot_head_on() -> None:
    sc = scen(Robot("a", (0, 100), (100, 100)), Robot("b", (100, 100), (0, 100)))
    vs = verify(
        sc, traj(track("a", (0, 0, 100), (5, 100, 100)), track("b", (0, 100, 100), (5, 0, 100)))
    )
    assert kinds(vs) == [("robot-robot", ("a", "b"))]
    # gap 100 closes at 40 px/s; the squares (side 20) start to overlap at t = 2
    assert vs[0].time == pytest.approx(2.0, abs=1e-6)
    assert vs[0].where == pytest.approx((60.0, 110.0))
    assert vs[0].to_json() == {
        "kind": "robot-robot",
        "subjects": ["a", "b"],
        "time": vs[0].time,
        "where": [60.0, 110.0],
    }


@pytest.mark.parametrize("size", [7.5, 20.0, 33.0])
def test_robot_size_is_honoured(size: float) -> None:
    sc = Scenario(
        workspace=BOX,
        robots=(Robot("a", (0, 100), (100, 100)), Robot("b", (100, 100), (0, 100))),
        robot_size_setting=size,
    )
    vs = verify(
        sc, traj(track("a", (0, 0, 100), (5, 100, 100)), track("b", (0, 100, 100), (5, 0, 100)))
    )
    assert only(vs, "robot-robot").time == pytest.approx((100 - size) / 40, abs=1e-6)
    # side by side at exactly one robot size apart: touching, clean
    sc2 = Scenario(
        workspace=BOX,
        robots=(Robot("a", (0, 0), (100, 0)), Robot("b", (0, size), (100, size))),
        robot_size_setting=size,
    )
    assert (
        verify(
            sc2, traj(track("a", (0, 0, 0), (5, 100, 0)), track("b", (0, 0, size), (5, 100, size)))
        )
        == []
    )


def test_robot_robot_between_breakpoints_is_found() -> None:
    # they cross at right angles in the middle of one long piece each: no sample is needed
    sc = scen(Robot("a", (0, 100), (200, 100)), Robot("b", (100, 0), (100, 200)))
    vs = verify(
        sc, traj(track("a", (0, 0, 100), (10, 200, 100)), track("b", (0, 100, 0), (10, 100, 200)))
    )
    v = only(vs, "robot-robot")
    assert v.time == pytest.approx(4.0, abs=1e-6)


def test_robot_robot_with_a_waiting_robot() -> None:
    # b waits (single breakpoint, held until the end); a runs into it
    sc = scen(Robot("a", (0, 0), (100, 0)), Robot("b", (60, 0), (60, 0)))
    vs = verify(sc, traj(track("a", (0, 0, 0), (5, 100, 0)), track("b", (0, 60, 0)), end=5))
    v = only(vs, "robot-robot")
    assert v.time == pytest.approx(2.0, abs=1e-6)


def test_robot_wall() -> None:
    sc = scen(Robot("a", (0, 100), (100, 100)), walls=[Wall("w", ((50, 90), (50, 130)))])
    vs = verify(sc, traj(track("a", (0, 0, 100), (5, 100, 100))))
    assert kinds(vs) == [("robot-wall", ("a", "w"))]
    assert vs[0].time == pytest.approx(1.5, abs=1e-6)  # right edge reaches x = 50


def test_robot_wall_unnamed_and_diagonal() -> None:
    sc = scen(Robot("a", (0, 0), (100, 0)), walls=[Wall(None, ((60, -20), (100, 40)))])
    vs = verify(sc, traj(track("a", (0, 0, 0), (5, 100, 0))))
    v = only(vs, "robot-wall")
    assert v.subjects == ("a", "wall#0")
    # the wall x = 60 + 2/3 (y + 20); the square's top-right corner (x+20, 0) meets it at x=53.3
    assert v.time == pytest.approx((60 + 40 / 3 - 20) / 20, abs=1e-6)


def test_no_tunnelling_through_thin_wall() -> None:
    # one 200 px jump over a 1 px tall wall between two breakpoints, legal speed
    sc = scen(Robot("a", (0, 0), (0, 200)), walls=[Wall("thin", ((0, 100), (20, 100)))], speed=200)
    vs = verify(sc, traj(track("a", (0, 0, 0), (1, 0, 200))))
    v = only(vs, "robot-wall")
    assert v.subjects == ("a", "thin")
    assert v.time == pytest.approx(0.4, abs=1e-6)


def test_teleport_through_wall_is_caught() -> None:
    # a zero-duration jump across a wall: too fast, and the jump's sweep crosses the wall
    sc = scen(Robot("a", (0, 0), (0, 200)), walls=[Wall("w", ((0, 100), (20, 100)))])
    vs = verify(sc, traj(track("a", (0, 0, 0), (1, 0, 0), (1, 0, 200))))
    assert set(kinds(vs)) == {("too-fast", ("a",)), ("robot-wall", ("a", "w"))}
    assert all(v.time == 1.0 for v in vs)


def test_robot_block() -> None:
    sc = scen(Robot("a", (0, 0), (100, 0)), blocks=[Block("b1", (50, 10), (20, 20))])
    vs = verify(sc, traj(track("a", (0, 0, 0), (5, 100, 0))))
    assert kinds(vs) == [("robot-block", ("a", "b1"))]
    assert vs[0].time == pytest.approx(1.5, abs=1e-6)


def test_outside_workspace_cutting_the_inner_corner() -> None:
    sc = scen(Robot("a", (100, 0), (0, 100)), workspace=L_SHAPE, speed=100)
    # diagonal from the top arm to the left arm: it cuts the inner corner (80, 80)
    vs = verify(sc, traj(track("a", (0, 100, 40), (1, 40, 100))))
    v = only(vs, "outside-workspace")
    # square at (100 - 60 t, 40 + 60 t) spans x in (100-60t, 120-60t), y in (40+60t, 60+60t):
    # the boundary edge y = 80 (x >= 80) enters its interior once 60 + 60 t > 80, at t = 1/3
    assert v.subjects == ("a",)
    assert v.time == pytest.approx(1 / 3, abs=1e-6)


def test_outside_workspace_at_entry() -> None:
    sc = scen(Robot("a", (120, 120), (120, 120)), workspace=L_SHAPE)
    vs = verify(sc, traj(track("a", (0, 120, 120))))
    v = only(vs, "outside-workspace")
    assert v.time == 0.0


def test_too_fast_and_jump() -> None:
    sc = scen(Robot("a", (0, 0), (100, 0)), Robot("b", (0, 100), (0, 200), speed=50))
    vs = motion_only(
        sc,
        traj(
            track("a", (0, 0, 0), (1, 10, 0), (2, 40, 0)),
            track("b", (0, 0, 100), (2, 0, 200), (2, 0, 210)),
        ),
    )
    va = [v for v in vs if v.subjects == ("a",)]
    vb = [v for v in vs if v.subjects == ("b",)]
    assert kinds(va) == [("too-fast", ("a",))] and va[0].time == 1.0
    assert kinds(vb) == [("too-fast", ("b",))] and vb[0].time == 2.0  # the jump


def test_speed_is_per_axis() -> None:
    # 20 px in x and 20 px in y in one second at speed 20: legal under the L-infinity rule
    sc = scen(Robot("a", (0, 0), (20, 20)))
    assert verify(sc, traj(track("a", (0, 0, 0), (1, 20, 20)))) == []


def test_wrong_start_position_and_early_entry() -> None:
    sc = scen(
        Robot("a", (0, 0), (40, 0)), events=[Event(5.0, AddRobot(Robot("b", (0, 100), (40, 100))))]
    )
    vs = motion_only(sc, traj(track("a", (0, 1, 0), (2, 40, 0)), track("b", (4, 0, 100))))
    assert kinds(vs) == [("wrong-start", ("a",)), ("wrong-start", ("b",))]
    assert [v.time for v in vs] == [0.0, 4.0]


def test_late_entry_and_never_entering_are_fine() -> None:
    sc = scen(
        Robot("a", (0, 0), (40, 0)), events=[Event(5.0, AddRobot(Robot("b", (0, 100), (40, 100))))]
    )
    assert motion_only(sc, traj(track("a", (0, 0, 0), (2, 40, 0)), track("b", (7, 0, 100)))) == []
    assert motion_only(sc, traj(track("a", (0, 0, 0), (2, 40, 0)))) == []


def test_presence_robot_removal() -> None:
    sc = scen(
        Robot("a", (0, 0), (100, 0)),
        Robot("b", (0, 100), (100, 100)),
        Robot("c", (0, 200), (100, 200)),
        events=[Event(3.0, RemoveRobot("a")), Event(3.0, RemoveRobot("c"))],
    )
    vs = verify(
        sc,
        traj(
            track("a", (0, 0, 0), (5, 100, 0), left=3.0),  # cut at 3 but its breakpoints go on
            track("b", (0, 0, 100), (5, 100, 100), left=4.0),  # removed with no event
            track("c", (0, 0, 200), (5, 100, 200)),  # never removed
            end=5,
        ),
    )
    got = {v.subjects: v for v in vs}
    assert kinds(vs) == [("presence", ("a",)), ("presence", ("c",)), ("presence", ("b",))]
    assert got[("a",)].time == 3.0
    assert got[("c",)].time == 3.0
    assert got[("b",)].time == 4.0


def test_removed_robot_that_stops_is_clean_and_does_not_collide_afterwards() -> None:
    sc = scen(
        Robot("a", (0, 0), (100, 0)),
        Robot("b", (100, 0), (0, 0)),
        events=[Event(1.0, RemoveRobot("a"))],
    )
    vs = verify(
        sc, traj(track("a", (0, 0, 0), (1, 20, 0), left=1.0), track("b", (0, 100, 0), (5, 0, 0)))
    )
    assert vs == []


def test_presence_walls() -> None:
    w_early = Wall("early", ((300, 0), (300, 50)))
    w_stuck = Wall("stuck", ((350, 0), (350, 50)))
    w_over = Wall("over", ((50, 90), (50, 130)))
    sc = scen(
        Robot("a", (40, 100), (40, 100)),
        walls=[w_stuck],
        events=[
            Event(5.0, AddWall(w_early)),
            Event(2.0, AddWall(w_over)),
            Event(4.0, RemoveObstacle("stuck")),
        ],
    )
    vs = verify(
        sc,
        traj(
            track("a", (0, 40, 100)),
            obstacles={"early": [(3.0, None)], "over": [(2.0, None)]},
            end=10,
        ),
    )
    got = {v.subjects: v for v in vs if v.kind == "presence"}
    assert got[("early",)].time == 3.0  # raised before its event
    assert got[("stuck",)].time == 4.0  # not listed: stands all run, after its removal
    assert got[("over", "a")].time == 2.0  # raised while a overlaps it
    assert only(vs, "robot-wall").subjects == ("a", "over")


def test_presence_wall_lowered_early_or_unknown() -> None:
    w = Wall("w", ((300, 0), (300, 50)))
    plain = Wall("plain", ((350, 0), (350, 50)))
    sc = scen(
        Robot("a", (0, 100), (0, 100)), walls=[w, plain], events=[Event(6.0, RemoveObstacle("w"))]
    )
    vs = verify(
        sc,
        traj(
            track("a", (0, 0, 100)),
            end=10,
            obstacles={
                "w": [(0.0, 4.0)],  # lowered at 4 s, its removal is at 6 s
                "plain": [(0.0, 2.0), (3.0, None)],  # no events, yet missing from 2 s to 3 s
                "ghost": [(1.0, None)],
            },
        ),
    )  # not in the scenario
    got = {v.subjects: v.time for v in vs}
    assert got == {("w",): 4.0, ("plain",): 2.0, ("ghost",): 1.0}
    assert {v.kind for v in vs} == {"presence"}


def test_event_wall_presence_respected() -> None:
    # the wall stands only from 4 s on; the robot passes it at 1.5 s: clean. Not listed: never
    # raised, also clean.
    w = Wall("w", ((50, 90), (50, 130)))
    sc = scen(Robot("a", (0, 100), (100, 100)), events=[Event(4.0, AddWall(w))])
    tr = traj(track("a", (0, 0, 100), (5, 100, 100)), obstacles={"w": [(4.0, None)]})
    assert verify(sc, tr) == []
    assert verify(sc, traj(track("a", (0, 0, 100), (5, 100, 100)))) == []
    # raised at 1 s (still legal? no: before its event at 4 s) and crossed at 1.5 s
    vs = verify(sc, traj(track("a", (0, 0, 100), (5, 100, 100)), obstacles={"w": [(1.0, None)]}))
    assert set(kinds(vs)) == {("presence", ("w",)), ("robot-wall", ("a", "w"))}


def test_removed_block_and_unnamed_event_block() -> None:
    b = Block("b1", (50, 0), (20, 20))
    sc = scen(
        Robot("a", (0, 0), (100, 0)),
        blocks=[b],
        events=[
            Event(1.0, RemoveObstacle("b1", "block")),
            Event(0.0, AddBlock(Block(None, (200, 200), (10, 10)))),
        ],
    )
    # removed at 1 s, the robot reaches it at 1.5 s: clean
    tr = traj(track("a", (0, 0, 0), (5, 100, 0)), obstacles={"b1": [(0.0, 1.0)]})
    assert verify(sc, tr) == []
    # the unnamed event block is keyed "@<event index>" like robomove.simulate does
    sc2 = scen(
        Robot("a", (0, 0), (100, 0)), events=[Event(0.0, AddBlock(Block(None, (50, 0), (20, 20))))]
    )
    vs = verify(sc2, traj(track("a", (0, 0, 0), (5, 100, 0)), obstacles={"@0": [(0.0, None)]}))
    assert kinds(vs) == [("robot-block", ("a", "@0"))]


def test_unknown_robot_is_presence() -> None:
    sc = scen(Robot("a", (0, 0), (0, 0)))
    vs = verify(sc, traj(track("a", (0, 0, 0)), track("ghost", (0, 100, 100))))
    assert kinds(vs) == [("presence", ("ghost",))]


def test_each_kind_reported_once_at_first_time() -> None:
    sc = scen(Robot("a", (0, 100), (100, 100)), walls=[Wall("w", ((50, 90), (50, 130)))])
    vs = motion_only(sc, traj(track("a", (0, 0, 100), (5, 100, 100), (10, 0, 100))))
    assert kinds(vs) == [("robot-wall", ("a", "w"))]
    assert vs[0].time == pytest.approx(1.5, abs=1e-6)


# ----------------------------------------------------------------- touching is clean


def test_touching_cases_are_clean() -> None:
    sc = scen(
        Robot("a", (0, 0), (100, 0)),
        Robot("b", (0, 20), (100, 20)),
        Robot("c", (20, 60), (0, 80)),
        Robot("d", (0, 60), (20, 80)),
        walls=[Wall("along", ((0, 40), (200, 40)))],
        blocks=[Block("blk", (0, 100), (100, 20))],
    )
    vs = motion_only(
        sc,
        traj(
            track("a", (0, 0, 0), (5, 100, 0)),  # edge to edge with b, moving side by side
            track("b", (0, 0, 20), (5, 100, 20)),  # bottom edge slides along wall "along"
            # c and d swap corners diagonally: at the midpoint they touch corner to corner? no,
            # they pass each other's corners: c (20,60)->(0,80), d (0,60)->(20,80) would cross, so
            # instead c moves down the right column and d stays: they only share an edge
            track("c", (0, 20, 60), (1, 20, 80)),
            track("d", (0, 0, 60), (1, 0, 80)),
            end=5,
        ),
    )
    assert vs == []


def test_corner_to_corner_is_clean() -> None:
    sc = scen(
        Robot("a", (0, 0), (0, 0)), Robot("b", (20, 20), (40, 40)), Robot("c", (40, 0), (20, 20))
    )
    # b starts touching a's corner; c slides diagonally into the corner gap beside a and b
    vs = motion_only(
        sc,
        traj(
            track("a", (0, 0, 0)),
            track("b", (0, 20, 20), (1, 40, 40)),
            track("c", (0, 40, 0), (1, 40, 0)),
            end=1,
        ),
    )
    assert vs == []


def test_edge_along_walls_and_workspace_is_clean() -> None:
    sc = scen(
        Robot("a", (0, 0), (380, 0)),
        walls=[Wall("top", ((0, 20), (380, 20))), Wall("end", ((400, 0), (400, 20)))],
        speed=400,
    )
    # runs the whole top edge of the workspace, its bottom edge along wall "top"
    assert verify(sc, traj(track("a", (0, 0, 0), (1, 380, 0)))) == []


# ----------------------------------------------------------------- property tests

coord = st.integers(0, 120)
tstep = st.integers(1, 4)


@st.composite
def motions(draw: st.DrawFn) -> list[tuple[float, float, float]]:
    """A robot's breakpoints: 1 to 3 points at increasing integer times."""
    n = draw(st.integers(1, 3))
    t = float(draw(st.integers(0, 2)))
    pts = []
    for _ in range(n):
        pts.append((t, float(draw(coord)), float(draw(coord))))
        t += draw(tstep)
    return pts


def _positions(
    pts: list[tuple[float, float, float]], ts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    arr = np.array(pts)
    x = np.interp(ts, arr[:, 0], arr[:, 1])
    y = np.interp(ts, arr[:, 0], arr[:, 2])
    present = ts >= arr[0, 0]
    return np.stack([x, y], axis=1), present


@pytest.mark.slow
@settings(max_examples=150)
@given(motions(), motions())
def test_pair_verdict_matches_dense_sampling(ma, mb) -> None:
    sc = scen(Robot("a", ma[0][1:], ma[-1][1:]), Robot("b", mb[0][1:], mb[-1][1:]), speed=1e6)
    end = max(ma[-1][0], mb[-1][0]) + 1
    vs = verify(sc, traj(track("a", *ma), track("b", *mb), end=end))
    rr = [v for v in vs if v.kind == "robot-robot"]
    # declared robots that enter after 0 are flagged wrong-start; nothing else may appear
    assert all(v.kind in ("robot-robot", "wrong-start") for v in vs)
    assert any(v.kind == "wrong-start" for v in vs) == (ma[0][0] > 0 or mb[0][0] > 0)
    step = 1 / 512
    ts = np.arange(0, end + step / 2, step)
    pa, ina = _positions(ma, ts)
    pb, inb = _positions(mb, ts)
    depth = 20 - np.abs(pa - pb).max(axis=1)
    colliding = ina & inb & (depth > 1e-6)
    if colliding.any():
        assert rr, "the sampling oracle found a collision the checker missed"
        first = ts[colliding][0]
        last = ts[colliding][-1]
        assert first - step - 1e-9 <= rr[0].time <= last + 1e-9
    if rr:
        # the checker's claim is real: geometry finds the same first time
        exact = _geometry_pair_verdict(ma, mb, end)
        assert exact is not None
        assert rr[0].time == pytest.approx(exact, abs=1e-6)
    else:
        assert _geometry_pair_verdict(ma, mb, end) is None


def _geometry_pair_verdict(ma, mb, end: float) -> float | None:
    """First overlap time by robomove.geometry.moving_squares_overlap on common sub-intervals."""
    cuts = sorted({p[0] for p in ma} | {p[0] for p in mb} | {end})
    start = max(ma[0][0], mb[0][0])
    for t0, t1 in itertools.pairwise(cuts):
        if t1 <= start:
            continue
        t0 = max(t0, start)
        (p0, q0), (p1, q1) = (
            [tuple(_positions(m, np.array([t]))[0][0]) for m in (ma, mb)] for t in (t0, t1)
        )
        span = geometry.moving_squares_overlap(p0, p1, q0, q1, 20.0)
        if span is not None:
            return float(t0 + span[0] * (t1 - t0))
    return None


point = st.tuples(st.integers(-20, 100), st.integers(-20, 100))


@pytest.mark.slow
@settings(max_examples=200)
@given(point, point, point, point)
def test_checker_agrees_with_geometry_on_walls(p0, p1, a, b) -> None:
    if a == b:
        b = (b[0] + 1, b[1])
    sc = scen(
        Robot("r", p0, p1),
        walls=[Wall("w", (a, b))],
        workspace=((-100.0, -100.0), (300.0, -100.0), (300.0, 300.0), (-100.0, 300.0)),
        speed=1e6,
    )
    vs = verify(sc, traj(track("r", (0, p0[0], p0[1]), (1, p1[0], p1[1]))))
    assert (("robot-wall", ("r", "w")) in kinds(vs)) == geometry.swept_square_meets_segment(
        p0, p1, 20.0, a, b
    )


@pytest.mark.slow
@settings(max_examples=200)
@given(point, point, point, st.integers(1, 40), st.integers(1, 40))
def test_checker_agrees_with_geometry_on_blocks(p0, p1, c, w, h) -> None:
    sc = scen(
        Robot("r", p0, p1),
        blocks=[Block("k", c, (w, h))],
        workspace=((-100.0, -100.0), (300.0, -100.0), (300.0, 300.0), (-100.0, 300.0)),
        speed=1e6,
    )
    vs = verify(sc, traj(track("r", (0, p0[0], p0[1]), (1, p1[0], p1[1]))))
    rect = (c[0], c[1], c[0] + w, c[1] + h)
    assert (("robot-block", ("r", "k")) in kinds(vs)) == geometry.swept_square_meets_rect(
        p0, p1, 20.0, rect
    )


lpoint = st.tuples(st.integers(-10, 190), st.integers(-10, 190))


@pytest.mark.slow
@settings(max_examples=200)
@given(lpoint, lpoint)
def test_checker_agrees_with_geometry_on_workspace(p0, p1) -> None:
    sc = scen(Robot("r", p0, p1), workspace=L_SHAPE, speed=1e6)
    vs = verify(sc, traj(track("r", (0, p0[0], p0[1]), (1, p1[0], p1[1]))))
    outside = ("outside-workspace", ("r",)) in kinds(vs)
    assert outside == (not geometry.swept_square_in_polygon(p0, p1, 20.0, L_SHAPE))


def test_json_roundtrip_of_violations_and_kinds() -> None:
    v = Violation("too-fast", ("a",), 1.5, (10.0, 20.0), "detail")
    assert json.loads(json.dumps(v.to_json())) == v.to_json()
    assert set(v.to_json()) == {"kind", "subjects", "time", "where"}
    assert "presence" in KINDS and "not-at-goal" in KINDS and len(KINDS) == 8
    assert not math.isnan(v.time)


# ----------------------------------------------------------------- the command line

SCENARIO_TEXT = """workspace 400 x 400
wall w (50,90) -> (50,130)
robot a (0,100) -> (100,100)
robot b (0,200) -> (100,200)
"""


def _files(tmp_path, points_a):
    sc = tmp_path / "s.rmv"
    sc.write_text(SCENARIO_TEXT)
    tr = Trajectory(
        {"a": track("a", *points_a), "b": track("b", (0, 0, 200), (5, 100, 200))}, {}, 5.0
    )
    path = tmp_path / "t.json"
    tr.save(path)
    return str(sc), str(path)


def test_cli_clean_and_dirty(tmp_path, capsys) -> None:
    from robomove.cli import main

    sc, tr = _files(tmp_path, [(0, 0, 100), (5, 0, 200 - 20)])  # along the left edge
    assert main(["verify", sc, tr]) == 1  # clean, but a does not end on its goal
    assert "not-at-goal" in capsys.readouterr().out
    # along the left edge, under the wall and up to the goal: clean
    sc, tr = _files(tmp_path, [(0, 0, 100), (2, 0, 140), (7, 100, 140), (9, 100, 100)])
    assert main(["verify", sc, tr]) == 0
    assert "verified" in capsys.readouterr().out
    sc, tr = _files(tmp_path, [(0, 0, 100), (5, 100, 100)])  # through wall w
    assert main(["verify", sc, tr]) == 1
    assert "robot-wall" in capsys.readouterr().out
    assert main(["verify", sc, tr, "--json"]) == 1
    from schema_check import validate_verification

    data = validate_verification(json.loads(capsys.readouterr().out))
    assert data["verified"] is False
    assert data["violations"][0]["kind"] == "robot-wall"
    assert data["violations"][0]["subjects"] == ["a", "w"]
    assert data["violations"][0]["time"] == pytest.approx(1.5, abs=1e-6)


def test_cli_bad_input_is_exit_2_without_traceback(tmp_path, capsys) -> None:
    from robomove.cli import main

    sc, tr = _files(tmp_path, [(0, 0, 100)])
    assert main(["verify", sc, str(tmp_path / "missing.json")]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["verify", sc, str(bad)]) == 2
    bad_sc = tmp_path / "bad.rmv"
    bad_sc.write_text("workspace 400 x\n")
    assert main(["verify", str(bad_sc), tr]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error" in err


# ----------------------------------------------------------------- pruning loses nothing


@st.composite
def crowds(draw: st.DrawFn) -> list[list[tuple[float, float, float]]]:
    """Several robots with pieces of very different lengths in time and space."""
    n = draw(st.integers(2, 7))
    out = []
    for _ in range(n):
        k = draw(st.integers(1, 5))
        t = float(draw(st.integers(0, 3)))
        pts = []
        for _ in range(k):
            pts.append((t, float(draw(st.integers(-60, 200))), float(draw(st.integers(-60, 200)))))
            t += draw(st.sampled_from([0.25, 0.5, 1.0, 3.0, 10.0]))
        out.append(pts)
    return out


def _all_pairs_reference(ms, end: float) -> dict[tuple[str, str], float]:
    found = {}
    for i in range(len(ms)):
        for j in range(i + 1, len(ms)):
            t = _geometry_pair_verdict(ms[i], ms[j], end)
            if t is not None:
                found[(str(i), str(j))] = t
    return found


@pytest.mark.slow
@pytest.mark.parametrize("max_entries", [None, 5])
@settings(max_examples=60)
@given(ms=crowds())
def test_grid_hash_finds_every_colliding_pair(max_entries, ms) -> None:
    import robomove.verify as rv

    old = rv._MAX_ENTRIES
    if max_entries is not None:
        rv._MAX_ENTRIES = max_entries  # force the coarsening path
    try:
        robots = [Robot(str(i), m[0][1:], m[-1][1:]) for i, m in enumerate(ms)]
        sc = scen(
            *robots,
            speed=1e6,
            workspace=((-100.0, -100.0), (300.0, -100.0), (300.0, 300.0), (-100.0, 300.0)),
        )
        end = max(m[-1][0] for m in ms) + 1
        vs = verify(sc, traj(*(track(str(i), *m) for i, m in enumerate(ms)), end=end))
    finally:
        rv._MAX_ENTRIES = old
    got = {v.subjects: v.time for v in vs if v.kind == "robot-robot"}
    want = _all_pairs_reference(ms, end)
    assert set(got) == set(want)
    for k, t in want.items():
        assert got[k] == pytest.approx(t, abs=1e-6)


def test_a_declared_robot_left_out_of_the_plan_is_a_presence_violation() -> None:
    sc = scen(Robot("a", (0, 0), (40, 0)), Robot("b", (0, 60), (40, 60)))
    vs = verify(sc, traj(track("a", (0, 0, 0), (2, 40, 0)), end=2))
    assert kinds(vs) == [("presence", ("b",))]
    assert vs[0].time == 0.0


def test_a_declared_robot_entering_late_is_a_wrong_start() -> None:
    sc = scen(Robot("a", (0, 0), (40, 0)))
    vs = verify(sc, traj(track("a", (1, 0, 0), (3, 40, 0)), end=3))
    assert kinds(vs) == [("wrong-start", ("a",))]
    assert vs[0].time == 1.0


def test_an_event_robot_may_enter_late_or_never() -> None:
    late = Robot("c", (0, 60), (40, 60))
    sc = scen(Robot("a", (0, 0), (40, 0)), events=[Event(1.0, AddRobot(late))])
    late_and_stays = traj(track("a", (0, 0, 0), (2, 40, 0)), track("c", (5, 0, 60)), end=5)
    never = traj(track("a", (0, 0, 0), (2, 40, 0)), end=5)
    assert motion_only(sc, late_and_stays) == []
    assert motion_only(sc, never) == []
    # judged completely, neither reached its goal
    assert kinds(verify(sc, late_and_stays, goals=True)) == [("not-at-goal", ("c",))]
    assert kinds(verify(sc, never, goals=True)) == [("not-at-goal", ("c",))]
    arrives = traj(track("a", (0, 0, 0), (2, 40, 0)), track("c", (5, 0, 60), (7, 40, 60)), end=7)
    assert verify(sc, arrives, goals=True) == []


# ----------------------------------------------------------------- judged completely


def test_a_trajectory_in_which_no_robot_moves_is_not_at_goal() -> None:
    sc = scen(Robot("a", (0, 0), (100, 0)), Robot("b", (0, 40), (0, 40)))
    still = traj(track("a", (0, 0, 0)), track("b", (0, 0, 40)), end=0)
    vs = verify(sc, still, goals=True)
    assert kinds(vs) == [("not-at-goal", ("a",))]  # b's goal is its start: it is there
    assert vs[0].where == (10.0, 10.0) and vs[0].time == 0.0
    assert verify(sc, still) == []  # the motion alone is clean


def test_a_removed_robot_owes_no_goal() -> None:
    sc = scen(Robot("a", (0, 0), (100, 0)), events=[Event(1.0, RemoveRobot("a"))])
    assert verify(sc, traj(track("a", (0, 0, 0), left=1.0), end=2), goals=True) == []


def test_a_collision_at_the_final_instant_only_is_found() -> None:
    sc = scen(Robot("a", (0, 0), (40, 0)), Robot("b", (100, 0), (40, 0)))
    # b jumps onto a at the very end: a zero-length piece at end_time
    tr = traj(
        track("a", (0, 0, 0), (2, 40, 0)),
        track("b", (0, 100, 0), (3, 100, 0), (3, 40, 0)),
        end=3,
    )
    found = kinds(verify(sc, tr))
    assert ("robot-robot", ("a", "b")) in found and ("too-fast", ("b",)) in found
    assert [v.time for v in verify(sc, tr) if v.kind == "robot-robot"] == [3.0]


def test_two_robots_ending_on_one_spot_collide_at_the_end() -> None:
    sc = scen(Robot("a", (0, 0), (40, 0)), Robot("b", (80, 0), (40, 0)))
    # both reach (40, 0) exactly at end_time: no open interval of overlap, only the instant
    tr = traj(track("a", (0, 0, 0), (2, 40, 0)), track("b", (0, 80, 0), (2, 40, 0)), end=2)
    assert ("robot-robot", ("a", "b")) in kinds(verify(sc, tr))


def test_a_wall_raised_onto_a_robot_at_the_final_instant_is_found() -> None:
    w = Wall("w9", ((50, 0), (50, 40)))
    sc = scen(Robot("a", (40, 0), (40, 0)), events=[Event(5.0, AddWall(w))])
    tr = traj(track("a", (0, 40, 0)), obstacles={"w9": [(5.0, None)]}, end=5)
    found = kinds(verify(sc, tr))
    assert ("robot-wall", ("a", "w9")) in found and ("presence", ("w9", "a")) in found


def test_a_wall_removed_at_the_end_is_gone_at_the_end() -> None:
    w = Wall("w1", ((50, 0), (50, 40)))
    sc = scen(
        Robot("a", (0, 0), (40, 0)), walls=[w], events=[Event(2.0, RemoveObstacle("w1", "wall"))]
    )
    # a jumps onto the wall's line at the moment it goes: too fast, but no wall there then
    tr = traj(track("a", (0, 0, 0), (2, 0, 0), (2, 40, 0)), obstacles={"w1": [(0.0, 2.0)]}, end=2)
    assert kinds(verify(sc, tr, goals=True)) == [("too-fast", ("a",))]


def test_a_robot_removed_at_the_end_does_not_collide_with_its_successor() -> None:
    sc = scen(
        Robot("a", (0, 0), (0, 0)),
        events=[Event(2.0, RemoveRobot("a")), Event(2.0, AddRobot(Robot("b", (0, 0), (0, 0))))],
    )
    tr = traj(track("a", (0, 0, 0), left=2.0), track("b", (2, 0, 0)), end=2)
    assert verify(sc, tr, goals=True) == []


def test_a_jump_through_a_robot_is_too_fast_and_a_collision() -> None:
    sc = scen(Robot("a", (0, 0), (200, 0)), Robot("b", (100, 0), (100, 0)))
    tr = traj(track("a", (0, 0, 0), (1, 0, 0), (1, 200, 0)), track("b", (0, 100, 0)), end=3)
    found = kinds(verify(sc, tr, goals=True))
    assert ("too-fast", ("a",)) in found and ("robot-robot", ("a", "b")) in found
    hit = next(v for v in verify(sc, tr) if v.kind == "robot-robot")
    assert hit.time == 1.0


def test_a_far_away_coordinate_is_checked_in_bounded_memory() -> None:
    # a single piece a billion pixels out: the grid hash is clipped to the workspace
    sc = scen(Robot("a", (0, 0), (0, 0)), Robot("b", (40, 0), (40, 0)))
    tr = traj(track("a", (0, 0, 0), (1, -1e9, 0), (2, 0, 0)), track("b", (0, 40, 0)), end=2)
    found = kinds(verify(sc, tr))
    assert ("outside-workspace", ("a",)) in found and ("too-fast", ("a",)) in found
