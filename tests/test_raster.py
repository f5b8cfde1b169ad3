"""The rasterizer: pixel colours at known places and times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.model import Block, Event, RemoveObstacle, Robot, Scenario, Wall
from robomove.render import raster as R
from robomove.render.font import text_mask
from robomove.results import Results, RobotResult, compute_results
from robomove.trajectory import Track, Trajectory
from robomove.verify import Violation

L_SHAPE = ((0.0, 0.0), (200.0, 0.0), (200.0, 60.0), (120.0, 60.0), (120.0, 100.0), (0.0, 100.0))


def make_run() -> tuple[Scenario, Trajectory]:
    """Robot 0 moves right along y=20 from t=0 to 7; wall w1 at x=100 stands until t=5."""
    sc = Scenario(
        workspace=L_SHAPE,
        walls=(Wall("w1", ((100.0, 50.0), (100.0, 100.0))),),
        blocks=(Block("b1", (30.0, 70.0), (20.0, 20.0)),),
        robots=(Robot("0", (20.0, 20.0), (160.0, 20.0), priority=3),),
        events=(Event(5.0, RemoveObstacle("w1")),),
    )
    tr = Trajectory(end_time=9.0)
    tr.tracks["0"] = Track("0", [0.0, 7.0], [[20.0, 20.0], [160.0, 20.0]])
    tr.obstacles["w1"] = [(0.0, 5.0)]
    return sc, tr


def res(sc: Scenario, tr: Trajectory, violations: tuple[Violation, ...] = ()) -> Results:
    """The run's results with the given checker findings (the checker does not run)."""
    return compute_results(sc, tr, violations=list(violations))


def ink_at(r: R.Rasterizer, frame: R.Frame, x: float, y: float) -> int:
    """The palette index at world point (x, y)."""
    c, row = r.layout.to_px(x, y)
    return int(frame[int(row), int(c)])


def test_palette_is_small_and_distinct_where_it_matters() -> None:
    assert len(R.PALETTE) == R.PALETTE_SIZE <= 256
    assert len(R.palette_bytes()) == 3 * R.PALETTE_SIZE
    shades = {R.PALETTE[R.robot_ink(0, s)] for s in range(R.SHADES)}
    assert len(shades) == R.SHADES
    assert R.PALETTE[R.FLAGGED] != R.PALETTE[R.robot_ink(0, R.SOLID)]


def test_robot_square_at_known_times() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    solid = R.robot_ink(0, R.SOLID)
    # t = 0: on its start; t = 3.5: halfway, top-left corner at (90, 20).
    assert ink_at(r, r.frame(0.0), 22.5, 22.5) == solid
    f = r.frame(3.5)
    assert ink_at(r, f, 92.5, 22.5) == solid
    assert ink_at(r, f, 107.5, 37.5) == solid
    # The border is dark and the start it left is a light tint.
    assert ink_at(r, f, 90.2, 30.0) == R.TEXT
    assert ink_at(r, f, 22.5, 22.5) == R.robot_ink(0, R.TINT)
    # The label "0" is drawn in white at the centre of the square.
    assert R.LABEL in set(np.unique(r.frame(3.5)[int(r.layout.to_px(0, 26)[1]), :]).tolist())


def test_goal_is_opaque_until_the_robot_covers_it() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert ink_at(r, r.frame(1.0), 162.5, 22.5) == R.robot_ink(0, R.GOAL)
    assert ink_at(r, r.frame(8.0), 162.5, 22.5) == R.robot_ink(0, R.SOLID)


def test_wall_appears_and_disappears_with_its_interval() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert ink_at(r, r.frame(1.0), 99.6, 80.0) == R.WALL
    assert ink_at(r, r.frame(4.99), 99.6, 80.0) == R.WALL
    assert ink_at(r, r.frame(5.0), 99.6, 80.0) == R.FLOOR
    # A wall that no event touches stands all along: derived from the events when the
    # trajectory is silent about it.
    tr.obstacles.clear()
    r2 = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert ink_at(r2, r2.frame(1.0), 99.6, 80.0) == R.WALL
    assert ink_at(r2, r2.frame(6.0), 99.6, 80.0) == R.FLOOR


def test_block_outside_and_boundary() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    f = r.frame(0.0)
    assert ink_at(r, f, 40.0, 80.0) == R.BLOCK
    assert ink_at(r, f, 30.2, 80.0) == R.BLOCK_EDGE
    assert ink_at(r, f, 125.0, 70.0) == R.OUTSIDE  # the cut-out corner of the L
    assert ink_at(r, f, 60.0, 40.0) == R.FLOOR
    assert ink_at(r, f, 60.0, 0.2) == R.BOUNDARY
    assert ink_at(r, f, 160.0, 59.8) == R.BOUNDARY


def test_trail_shows_the_path_taken_and_the_red_line_the_straight_one() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    f = r.frame(3.5)
    assert ink_at(r, f, 60.0, 30.2) == R.robot_ink(0, R.TRAIL)  # behind the robot
    assert ink_at(r, f, 140.0, 30.2) == R.PATH_LINE  # ahead: the straight red line only
    no_trails = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0, trails=False)
    assert ink_at(no_trails, no_trails.frame(3.5), 60.0, 30.2) == R.PATH_LINE


def test_flagged_robot_is_red_at_the_violation_time_only() -> None:
    sc, tr = make_run()
    v = Violation("robot-wall", ("0",), 2.0, (60.0, 30.0))
    r = R.Rasterizer(sc, tr, res(sc, tr, (v,)), scale=1.0, flag_seconds=1.0)
    assert ink_at(r, r.frame(1.9), 60.5, 22.5) == R.robot_ink(0, R.SOLID)
    assert ink_at(r, r.frame(2.5), 72.5, 22.5) == R.FLAGGED
    assert ink_at(r, r.frame(2.5), 60.0, 30.0) == R.FLAGGED  # the cross where it happened
    assert ink_at(r, r.frame(3.5), 92.5, 22.5) == R.robot_ink(0, R.SOLID)
    assert r.flagged(2.0) == {"0"} and r.flagged(3.0) == set()


def test_result_box_fills_in_as_robots_arrive() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert r.box_lines(6.9) == ["R P   T"]
    assert r.box_lines(7.0) == ["R P   T", "0 3 7.0"]
    assert r.layout.box is not None
    bx, by, bw, bh = r.layout.box
    f = r.frame(8.0)
    assert f[by + 1, bx + 1] == R.PANEL
    assert R.TEXT in np.unique(f[by : by + bh, bx : bx + bw])
    # The L's cut-out corner holds the box, so the frame does not grow for it.
    assert (
        r.layout.width == R.Rasterizer(sc, tr, res(sc, tr), scale=1.0, show_box=False).layout.width
    )


def test_box_gets_its_own_strip_when_the_corner_is_floor() -> None:
    sc, tr = make_run()
    rect = Scenario(
        workspace=((0.0, 0.0), (200.0, 0.0), (200.0, 100.0), (0.0, 100.0)), robots=sc.robots
    )
    with_box = R.Rasterizer(rect, tr, res(rect, tr), scale=1.0)
    without = R.Rasterizer(rect, tr, res(rect, tr), scale=1.0, show_box=False)
    assert with_box.layout.width > without.layout.width
    assert with_box.layout.box is not None
    bx = with_box.layout.box[0]
    assert not with_box._floor[:, bx:].any()


def test_clock_is_drawn_in_the_header() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    header_a = r.frame(1.0)[: r.layout.header]
    header_b = r.frame(2.0)[: r.layout.header]
    assert (header_a == R.TEXT).any()
    assert not np.array_equal(header_a, header_b)
    assert R.Rasterizer(sc, tr, res(sc, tr), scale=1.0, show_clock=False).layout.header == 0


def test_static_layer_is_not_touched_by_frames() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    before = r.static.copy()
    buf = np.empty_like(before)
    r.frame(3.0, out=buf)
    r.frame(8.0)
    assert np.array_equal(before, r.static)
    assert np.array_equal(buf, r.frame(3.0))


def test_arrivals_come_from_the_results_not_the_trajectory() -> None:
    sc, tr = make_run()
    row = RobotResult("0", 3, 0.0, 6.5, 140.0, 0.0, "arrived")
    given = Results("", None, "hybrid", "solved", (row,), (), tr.end_time)
    r = R.Rasterizer(sc, tr, given, scale=1.0)
    assert [(a.name, a.arrived) for a in r.arrivals] == [("0", 6.5)]
    assert r.box_lines(6.6) == ["R P   T", "0 3 6.5"]


def test_rejects_bad_scale() -> None:
    sc, tr = make_run()
    with pytest.raises(ValueError):
        R.Rasterizer(sc, tr, res(sc, tr), scale=0.0)


def test_font_masks() -> None:
    assert text_mask("8").sum() == 13
    assert text_mask("a").tolist() == text_mask("A").tolist()
    assert text_mask("12", 3).shape == (15, 21)


@settings(max_examples=40)
@given(
    x=st.floats(0.0, 180.0),
    y=st.floats(0.0, 40.0),
    scale=st.sampled_from([0.5, 0.75, 1.0, 1.5, 2.0, 3.0]),
)
def test_robot_drawn_where_it_stands_at_any_scale(x: float, y: float, scale: float) -> None:
    sc, _ = make_run()
    tr = Trajectory(end_time=1.0)
    tr.tracks["0"] = Track("0", [0.0], [[x, y]])
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=scale, show_box=False)
    f = r.frame(0.5)
    # Near the corner, inside the border and away from the centred label.
    assert ink_at(r, f, x + 4.0, y + 4.0) == R.robot_ink(0, R.SOLID)
    assert ink_at(r, f, x + 16.0, y + 16.0) == R.robot_ink(0, R.SOLID)


@settings(max_examples=30)
@given(w=st.integers(20, 300), h=st.integers(10, 120))
def test_fit_scale_fits(w: int, h: int) -> None:
    sc, tr = make_run()
    s = R.fit_scale(sc, w, h)
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=s, show_box=False, show_clock=False)
    assert r.layout.width <= w and r.layout.height <= h


def test_a_huge_scale_is_refused_before_drawing() -> None:
    from robomove.errors import RobomoveError

    sc = Scenario(workspace=((0, 0), (640, 0), (640, 480), (0, 480)))
    with pytest.raises(RobomoveError, match=r"too large to draw; use a scale of at most"):
        R.Rasterizer(sc, Trajectory({}, {}, 0.0), res(sc, Trajectory()), scale=100.0)
    # a large but sane frame is fine
    R.Rasterizer(sc, Trajectory({}, {}, 0.0), res(sc, Trajectory()), scale=4.0)


def crowd(n: int, *, stuck: int = 0) -> tuple[Scenario, Trajectory]:
    """`n` robots on a 1200 x 800 floor, each moving 40 px right in 4 s; the first `stuck`
    robots stop 20 px short of their goals (they never arrive)."""
    robots, tracks = [], {}
    for i in range(n):
        x, y = 20.0 * (i % 50), 20.0 * (i // 50) * 2
        robots.append(Robot(str(i), (x, y), (x + 40.0, y)))
        end = x + (20.0 if i < stuck else 40.0)
        tracks[str(i)] = Track(str(i), [0.0, 4.0], [[x, y], [end, y]])
    sc = Scenario(workspace=((0.0, 0.0), (1200.0, 0.0), (1200.0, 800.0), (0.0, 800.0)))
    sc = Scenario(workspace=sc.workspace, robots=tuple(robots))
    return sc, Trajectory(tracks, {}, 5.0)


@pytest.mark.parametrize("n", [40, 300])
def test_result_box_height_does_not_depend_on_the_robot_count(n: int) -> None:
    sc, tr = crowd(n)
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=0.5)
    few_sc, few_tr = crowd(21)
    few = R.Rasterizer(few_sc, few_tr, res(few_sc, few_tr), scale=0.5)
    assert r.layout.compact and few.layout.compact
    assert r.layout.box is not None and few.layout.box is not None
    assert r.layout.box[3] == few.layout.box[3]
    assert len(r.box_lines(2.0)) == len(r.box_lines(5.0)) == 6 + 2 * R.COMPACT_ROWS
    # the frame is no taller than the workspace plus the clock strip and margins
    _, ws_h = r.layout.width, r.layout.height
    assert ws_h <= r.layout.header + math.ceil(800 * 0.5) + 1 + 2 * r.layout.margin


def test_compact_box_counts_and_lists() -> None:
    sc, tr = crowd(60, stuck=2)
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=0.5)
    mid = r.box_lines(2.0)
    assert mid[:4] == ["ARRIVED 0/60", "MOVING 60", "WAITING 0", "NOT ARRIVED 60"]
    end = r.box_rows(5.0)
    assert [line.text for line in end[:4]] == [
        "ARRIVED 58/60",
        "MOVING 0",
        "WAITING 2",
        "NOT ARRIVED 2",
    ]
    assert end[3].ink == R.FLAGGED
    slowest = end[5 + R.COMPACT_ROWS + 1 :]
    assert [line.text.split()[0] for line in slowest[:2]] == ["0", "1"]  # never arrive: first
    assert all(line.ink == R.FLAGGED for line in slowest[:2])


def test_many_robots_thin_the_picture_out() -> None:
    sc, tr = crowd(40, stuck=1)
    dense = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert dense.dense
    static = dense.static
    # only the robot that does not arrive keeps its straight red line
    assert ink_at(dense, static, 30.0, 10.5) == R.PATH_LINE
    assert ink_at(dense, static, 50.0, 50.5) != R.PATH_LINE  # robot 1's: in another row
    # no start squares; goals stay
    assert ink_at(dense, static, 22.0, 2.0) == R.FLOOR
    assert ink_at(dense, static, 62.0, 2.0) == R.robot_ink(1, R.GOAL)
    # at the end the robot that did not arrive is red
    assert ink_at(dense, dense.frame(5.0), 22.0, 2.0) == R.FLAGGED


def test_trails_drawn_forward_or_backward_give_the_same_frames() -> None:
    sc, tr = make_run()
    a = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    later = a.frame(8.0)
    earlier = a.frame(3.0)
    b = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert np.array_equal(earlier, b.frame(3.0))
    assert np.array_equal(later, b.frame(8.0))
    assert not np.array_equal(earlier, later)


def test_followed_robot_and_its_path_are_highlighted() -> None:
    sc, tr = make_run()
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    f = r.frame(1.0, selected="0")
    assert ink_at(r, f, 44.0, 24.0) == R.SELECTED  # the robot, now at (40, 20)
    assert ink_at(r, f, 140.0, 30.0) == R.SELECTED  # the path still ahead of it
    assert ink_at(r, r.frame(1.0), 140.0, 30.0) == R.PATH_LINE


def test_default_scale_keeps_the_longer_side_near_1000_px() -> None:
    sc, tr = crowd(300)
    r = R.Rasterizer(sc, tr, res(sc, tr), scale=None)
    assert max(r.layout.width, r.layout.height) <= R.DEFAULT_LONGEST
    assert max(r.layout.width, r.layout.height) >= 0.9 * R.DEFAULT_LONGEST
    small_sc, small_tr = make_run()
    assert R.Rasterizer(small_sc, small_tr, res(small_sc, small_tr), scale=None).layout.scale == 1.0


def test_tiny_squares_drawn_all_at_once_match_their_sprites(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sc, tr = crowd(60, stuck=3)
    fast = R.Rasterizer(sc, tr, res(sc, tr), scale=0.2)
    assert fast._side_px < R.PLAIN_SIDE
    frames = [fast.frame(t, selected="7").copy() for t in (0.0, 1.3, 5.0)]
    monkeypatch.setattr(R, "PLAIN_SIDE", 0)  # every square through its sprite
    slow = R.Rasterizer(sc, tr, res(sc, tr), scale=0.2)
    for t, frame in zip((0.0, 1.3, 5.0), frames, strict=True):
        assert np.array_equal(frame, slow.frame(t, selected="7"))
