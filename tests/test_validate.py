"""The semantic checks: every error of the language reference, with its line and column."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import scenarios

from robomove import dsl, geometry, validate
from robomove.errors import Diagnostic, ScenarioError
from robomove.model import Robot, Scenario, Wall

WS = "workspace 640 x 480\n"


def errors(text: str) -> list[Diagnostic]:
    """The diagnostics of `text` (which must be syntactically valid)."""
    with pytest.raises(ScenarioError) as info:
        dsl.parse(text, file="v.rmv")
    return info.value.diagnostics


def one_error(text: str) -> Diagnostic:
    (d,) = errors(text)
    assert d.file == "v.rmv"
    return d


def at(d: Diagnostic) -> tuple[int, int, int]:
    return (d.line, d.column, d.width)


# ------------------------------------------------------------------------------- names


def test_robot_declared_twice() -> None:
    d = one_error(WS + "robot a (0,0) -> (20,0)\nrobot a (40,40) -> (80,40)\n")
    assert "'a' is already used (line 2)" in d.message
    assert at(d) == (3, 7, 1)
    assert d.source_line == "robot a (40,40) -> (80,40)"
    assert d.hint


def test_robot_added_with_a_declared_name() -> None:
    d = one_error(WS + "robot a (0,0) -> (20,0)\nat 3 add robot a (40,40) -> (80,40)\n")
    assert "already used" in d.message and at(d) == (3, 16, 1)


def test_wall_and_block_share_names() -> None:
    d = one_error(WS + "wall w (300,0) -> (300,40)\nblock w (400,400) 20 x 20\n")
    assert "'w' is already used by a wall (line 2)" in d.message
    assert at(d) == (3, 7, 1)


def test_event_adding_an_existing_wall_name() -> None:
    d = one_error(WS + "block b1 (400,400) 20 x 20\nat 2 add wall b1 (300,0) -> (300,40)\n")
    assert "already used by a block" in d.message and at(d) == (3, 15, 2)


def test_remove_unknown_robot_suggests_a_name() -> None:
    d = one_error(WS + "robot alpha (0,0) -> (20,0)\nat 3 remove robot alpah\n")
    assert d.message == "no robot is named 'alpah'"
    assert at(d) == (3, 19, 5) and d.hint == "did you mean 'alpha'?"


def test_remove_before_the_robot_is_added() -> None:
    d = one_error(WS + "at 2 remove robot r\nat 5 add robot r (0,0) -> (20,0)\n")
    assert "only added at 5 (line 3)" in d.message and at(d) == (2, 19, 1)


def test_remove_at_the_same_time_follows_file_order() -> None:
    ok = WS + "at 5 add robot r (0,0) -> (20,0)\nat 5 remove robot r\n"
    assert dsl.parse(ok).events[1].time == 5.0
    d = one_error(WS + "at 5 remove robot r\nat 5 add robot r (0,0) -> (20,0)\n")
    assert "only added at 5" in d.message and d.line == 2


def test_remove_twice() -> None:
    d = one_error(WS + "robot r (0,0) -> (20,0)\nat 1 remove robot r\nat 2 remove robot r\n")
    assert "already removed" in d.message and at(d) == (4, 19, 1)


def test_remove_wall_and_block_by_either_keyword() -> None:
    s = dsl.parse(
        WS + "wall w (300,0) -> (300,40)\nblock b (400,400) 20 x 20\n"
        "at 1 remove block w\nat 2 remove wall b\n"
    )
    assert len(s.events) == 2
    d = one_error(WS + "wall w (300,0) -> (300,40)\nat 1 remove wall q\n")
    assert d.message == "no wall or block is named 'q'" and at(d) == (3, 18, 1)


def test_remove_an_added_wall() -> None:
    s = dsl.parse(WS + "at 1 add wall g (300,0) -> (300,40)\nat 2 remove wall g\n")
    assert len(s.events) == 2


# ------------------------------------------------------------------------- values


def test_zero_length_segment_points_at_the_segment() -> None:
    d = one_error(WS + "wall w (300,0) -> (300,40) -> (300,40)\n")
    assert "zero length" in d.message and "(300,40)" in d.message
    assert at(d) == (2, 19, len("(300,40) -> (300,40)"))


def test_zero_length_single_segment() -> None:
    d = one_error(WS + "wall (30,30) -> (30,30)\n")
    assert at(d) == (2, 6, len("(30,30) -> (30,30)"))


@pytest.mark.parametrize("size", ["0 x 20", "20 x -5", "-1 x -1"])
def test_block_size_not_positive(size: str) -> None:
    d = one_error(WS + f"block b (400,400) {size}\n")
    assert "must be positive" in d.message and at(d) == (2, 19, len(size))


@pytest.mark.parametrize(
    ("setting", "column"), [("robot_size 0", 12), ("speed -2", 7), ("grid 0", 6)]
)
def test_settings_not_positive(setting: str, column: int) -> None:
    d = one_error(WS + setting + "\n")
    assert "must be positive" in d.message and (d.line, d.column) == (2, column)


def test_robot_speed_not_positive() -> None:
    d = one_error(WS + "robot r (0,0) -> (20,0) speed 0\n")
    assert "speed must be positive" in d.message and at(d) == (2, 31, 1)


def test_grid_below_robot_size() -> None:
    d = one_error(WS + "robot_size 20\ngrid 10\n")
    assert "below the robot size" in d.message and at(d) == (3, 6, 2)
    d = one_error(WS + "grid 19.5\n")  # the default robot size is 20
    assert "below the robot size (20)" in d.message
    assert dsl.parse(WS + "robot_size 10\ngrid 10\n").grid == 10.0


def test_unknown_planner() -> None:
    d = one_error(WS + "planner prioritised\n")
    assert d.message == "unknown planner 'prioritised'" and at(d) == (2, 9, 11)
    assert d.hint is not None and "did you mean 'prioritized'?" in d.hint


def test_negative_event_time() -> None:
    d = one_error(WS + "at -1 add wall (300,0) -> (300,40)\n")
    assert "0 or later" in d.message and at(d) == (2, 4, 2)


def test_event_time_zero_is_fine() -> None:
    assert dsl.parse(WS + "at 0 add wall (300,0) -> (300,40)\n").events[0].time == 0.0


# ------------------------------------------------------------- statements given twice


def test_second_workspace() -> None:
    d = one_error(WS + "workspace 10 x 10\n")
    assert d.message == "a second 'workspace'" and at(d) == (2, 1, 9)
    assert d.hint is not None and "line 1" in d.hint


@pytest.mark.parametrize(
    "setting", ['title "a"', "robot_size 20", "speed 3", "grid 40", "planner paper"]
)
def test_settings_given_twice(setting: str) -> None:
    d = one_error(WS + setting + "\n" + setting + "\n")
    assert "given twice" in d.message and (d.line, d.column) == (3, 1)


def test_robot_option_given_twice() -> None:
    d = one_error(WS + "robot r (0,0) -> (20,0) speed 2 speed 3\n")
    assert "'speed' is given twice" in d.message and at(d) == (2, 33, 5)


def test_no_workspace_and_empty_file() -> None:
    d = one_error("robot r (0,0) -> (20,0)\n")
    assert "no 'workspace'" in d.message and (d.line, d.column) == (1, 1)
    for empty in ("", "\n\n", "# only a comment\n"):
        d = one_error(empty)
        assert d.message == "the scenario is empty" and (d.line, d.column) == (1, 1)


# ----------------------------------------------------------------------- the workspace


def test_polygon_with_too_few_vertices() -> None:
    d = one_error("workspace (0,0) (640,0)\n")
    assert "needs at least 3" in d.message and at(d) == (1, 11, len("(0,0) (640,0)"))


def test_polygon_with_zero_area() -> None:
    d = one_error("workspace (0,0) (100,0) (300,0)\n")
    assert "zero area" in d.message and d.column == 11


def test_self_intersecting_polygon() -> None:
    d = one_error("workspace (0,0) (100,100) (100,0) (0,60)\n")
    assert "crosses itself" in d.message and d.column == 11
    d = one_error("workspace (0,0) (100,100) (100,0) (0,100)\n")  # a bow tie of zero area
    assert "crosses itself" in d.message


def test_rectangle_not_positive() -> None:
    d = one_error("workspace 0 x 480\n")
    assert "must be positive" in d.message and at(d) == (1, 11, 7)


def test_start_or_goal_outside_the_workspace() -> None:
    ds = errors(WS + "robot r (630,0) -> (0,470)\n")
    assert [at(d) for d in ds] == [(2, 9, 7), (2, 20, 7)]
    assert "start square of robot 'r' at (630,0) is not inside" in ds[0].message
    assert "goal square" in ds[1].message


def test_robot_in_the_cut_out_of_a_polygon() -> None:
    L = "workspace (0,0) (640,0) (640,240) (420,240) (420,480) (0,480)\n"
    d = one_error(L + "robot r (0,0) -> (500,300)\n")
    assert "goal square" in d.message and d.column == 18
    assert dsl.parse(L + "robot r (0,0) -> (400,460)\n")  # edges on the boundary: inside


def test_robot_touching_the_boundary_is_inside() -> None:
    assert dsl.parse(WS + "robot r (0,0) -> (620,460)\n")


# ------------------------------------------------------------------ walls and blocks


def test_start_meeting_a_wall() -> None:
    d = one_error(WS + "wall w1 (30,0) -> (30,100)\nrobot r (20,20) -> (100,20)\n")
    assert "start square of robot 'r' at (20,20) meets wall 'w1' (line 2)" in d.message
    assert at(d) == (3, 9, 7)
    assert d.hint is not None and "touch" in d.hint


def test_robot_touching_a_wall_is_fine() -> None:
    assert dsl.parse(WS + "wall w1 (40,0) -> (40,100)\nrobot r (20,20) -> (100,20)\n")


def test_goal_meeting_a_block_and_an_unnamed_wall() -> None:
    ds = errors(
        WS + "block (90,10) 20 x 20\nwall (0,60) -> (100,60)\nrobot r (40,50) -> (100,20)\n"
    )
    assert [at(d) for d in ds] == [(4, 9, 7), (4, 20, 8)]
    assert "meets a wall (line 3)" in ds[0].message
    assert "meets a block (line 2)" in ds[1].message


def test_wall_present_at_the_robots_entry_time() -> None:
    wall = "wall w (30,0) -> (30,100)\n"
    later = WS + wall + "at 5 remove wall w\nat 6 add robot r (20,20) -> (100,20)\n"
    assert dsl.parse(later)  # the wall is gone when the robot enters
    same_time = WS + wall + "at 6 remove wall w\nat 6 add robot r (20,20) -> (100,20)\n"
    assert dsl.parse(same_time)  # removed at 6: not present at 6
    early = WS + wall + "at 6 remove wall w\nat 5 add robot r (20,20) -> (100,20)\n"
    d = one_error(early)
    assert "when it enters at 5" in d.message and d.line == 4


def test_wall_added_by_an_event() -> None:
    text = WS + "robot a (20,20) -> (100,20)\nat 2 add wall w (30,0) -> (30,100)\n"
    assert dsl.parse(text)  # added after robot a entered: the simulation defers it
    d = one_error(text + "at 3 add robot b (20,60) -> (200,60)\n")
    assert "robot 'b'" in d.message and "meets wall 'w' (line 3)" in d.message and d.line == 4


def test_long_diagonal_wall_is_checked() -> None:
    # spans many buckets, so it takes the vectorised path
    d = one_error(WS + "wall (0,0) -> (640,480)\nrobot r (300,220) -> (0,460)\n")
    assert "start square" in d.message and d.line == 3


# -------------------------------------------------------------- robots among robots


def test_overlapping_starts() -> None:
    d = one_error(WS + "robot a (0,0) -> (100,0)\nrobot b (10,10) -> (200,0)\n")
    assert "start square of robot 'b' at (10,10) overlaps the start of robot 'a'" in d.message
    assert at(d) == (3, 9, 7)


def test_overlapping_goals() -> None:
    d = one_error(WS + "robot a (0,0) -> (100,100)\nrobot b (200,0) -> (119,119)\n")
    assert "goal square of robot 'b'" in d.message and at(d) == (3, 20, 9)


def test_touching_robots_are_fine() -> None:
    assert dsl.parse(WS + "robot a (0,0) -> (100,100)\nrobot b (20,20) -> (120,100)\n")


def test_goal_may_be_another_robots_start() -> None:
    assert dsl.parse(WS + "robot a (0,0) -> (40,0)\nrobot b (40,0) -> (0,0)\n")


def test_robots_present_at_different_times_may_share_squares() -> None:
    text = WS + "robot a (0,0) -> (100,0)\nat 4 remove robot a\nat 4 add robot b (0,0) -> (100,0)\n"
    assert dsl.parse(text)


def test_an_added_robot_may_start_where_an_earlier_robot_started() -> None:
    """The earlier robot may have left its start by then; the simulator defers the entry."""
    assert dsl.parse(WS + "robot a (0,0) -> (100,0)\nat 4 add robot b (0,0) -> (300,0)\n")


def test_a_start_held_by_a_robot_that_never_moves_is_refused() -> None:
    d = one_error(WS + "robot a (0,0) -> (0,0)\nat 4 add robot b (0,0) -> (300,0)\n")
    assert "overlaps the start of robot 'a'" in d.message and d.line == 3


def test_robots_entering_at_the_same_moment_need_clear_starts() -> None:
    d = one_error(WS + "robot a (0,0) -> (100,0)\nrobot b (10,10) -> (300,0)\n")
    assert "overlaps the start of robot 'a'" in d.message and d.line == 3
    d = one_error(WS + "at 4 add robot a (0,0) -> (100,0)\nat 4 add robot b (0,0) -> (300,0)\n")
    assert "overlaps the start of robot 'a'" in d.message and d.line == 3


# ------------------------------------------------------------------- reporting


def test_all_errors_of_a_file_in_one_run_sorted_by_line() -> None:
    text = (
        WS
        + "planner quick\n"
        + "wall w (30,30) -> (30,30)\n"
        + "robot a (0,0) -> (700,0)\n"
        + "robot a (300,300) -> (320,300)\n"
        + "block b (400,400) 0 x 0\n"
        + "at -3 remove robot z\n"
        + "workspace 1 x 1\n"
    )
    ds = errors(text)
    assert [d.line for d in ds] == sorted(d.line for d in ds)
    assert {d.line for d in ds} == {2, 3, 4, 5, 6, 7, 8}
    assert len(ds) == 8  # line 7: a negative time and an unknown robot
    rendered = str(ScenarioError(ds))
    assert rendered.count("error:") == 8


def test_programmatic_scenario_without_source() -> None:
    s = Scenario(
        workspace=((0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)),
        robots=(Robot("a", (0.0, 0.0), (200.0, 0.0)),),
        walls=(Wall("w", ((50.0, 50.0), (50.0, 50.0))),),
        source="made-in-code",
    )
    ds = validate.check(s)
    assert len(ds) == 2 and all(d.file == "made-in-code" and d.line == 0 for d in ds)
    with pytest.raises(ScenarioError):
        validate.validate(s)


@pytest.mark.slow
@settings(max_examples=80)
@given(scenarios())
def test_generated_scenarios_are_valid(s: Scenario) -> None:
    assert validate.check(s) == []
    assert validate.validate(s) is s


# ------------------------------------------- the buckets agree with brute force


coords = st.integers(-10, 120).map(float)


@settings(max_examples=120)
@given(
    st.lists(st.tuples(coords, coords, st.sampled_from([0.0, 2.0, 5.0])), min_size=1, max_size=25),
    st.sampled_from([10.0, 20.0, 7.5]),
)
def test_robot_overlaps_match_brute_force(
    robots: list[tuple[float, float, float]], size: float
) -> None:
    """Each robot is reported once, against the first earlier robot it overlaps while both
    are present (robots enter at 0, 2 or 5 s; the one at 2 s leaves at 5 s)."""
    squares = [
        validate._Square(
            Robot(str(k), (x, y), (0.0, 0.0)), "start", (x, y), t, 5.0 if t == 2.0 else math.inf
        )
        for k, (x, y, t) in enumerate(robots)
    ]
    expected = {}
    for j, b in enumerate(squares):
        for i in range(j):
            a = squares[i]
            together = a.entered < b.left and b.entered < a.left
            if together and geometry.square_overlaps_square(a.p, b.p, size):
                expected[j] = i
                break
    assert validate._first_overlaps(squares, size) == expected


@settings(max_examples=80)
@given(
    st.lists(
        st.tuples(st.integers(0, 4), st.integers(0, 4), st.sampled_from([0.0, 2.0, 5.0])),
        min_size=1,
        max_size=25,
    )
)
def test_robot_overlaps_on_the_lattice_match_brute_force(
    robots: list[tuple[int, int, float]],
) -> None:
    """The lattice fast path (every coordinate a multiple of the size) agrees too."""
    size = 20.0
    squares = [
        validate._Square(
            Robot(str(k), (x * size, y * size), (0.0, 0.0)),
            "goal",
            (x * size, y * size),
            t,
            5.0 if t == 2.0 else math.inf,
        )
        for k, (x, y, t) in enumerate(robots)
    ]
    expected = {}
    for j, b in enumerate(squares):
        for i in range(j):
            a = squares[i]
            together = a.entered < b.left and b.entered < a.left
            if together and geometry.square_overlaps_square(a.p, b.p, size):
                expected[j] = i
                break
    assert validate._first_overlaps(squares, size) == expected


def test_many_robots_on_one_spot_are_reported_once_each() -> None:
    text = WS + "".join(
        f"robot r{i} (100,100) -> ({i * 20 % 600},{i // 30 * 20})\n" for i in range(600)
    )
    ds = errors(text)
    assert len(ds) == 599 and all("overlaps the start of robot 'r0'" in d.message for d in ds)


segments = st.tuples(coords, coords, coords, coords)


@settings(max_examples=120)
@given(
    st.lists(st.tuples(coords, coords), min_size=1, max_size=12, unique=True),
    st.lists(segments, max_size=6),
    st.lists(st.tuples(coords, coords, st.integers(1, 60), st.integers(1, 60)), max_size=4),
)
@pytest.mark.slow
def test_wall_and_block_checks_match_brute_force(
    starts: list[tuple[float, float]],
    segs: list[tuple[float, float, float, float]],
    rects: list[tuple[float, float, int, int]],
) -> None:
    size = 20.0
    lines = ["workspace (-40,-40) (200,-40) (200,200) (-40,200)"]
    lines += [f"wall ({a:g},{b:g}) -> ({c:g},{d:g})" for a, b, c, d in segs if (a, b) != (c, d)]
    lines += [f"block ({x:g},{y:g}) {w} x {h}" for x, y, w, h in rects]
    lines += [f"robot r{i} ({x:g},{y:g}) -> (-40,-40)" for i, (x, y) in enumerate(starts)]
    s = dsl.parse("\n".join(lines), check=False)
    diags = validate.check(s)
    flagged = {
        d.message.split("'")[1]
        for d in diags
        if "start square" in d.message and "meets" in d.message
    }
    expected = set()
    for r in s.robots:
        hit = any(
            geometry.square_meets_segment(r.start, size, a, b)
            for w in s.walls
            for a, b in w.segments()
        )
        hit = hit or any(geometry.square_meets_rect(r.start, size, b.bounds) for b in s.blocks)
        if hit:
            expected.add(r.name)
    assert flagged == expected
