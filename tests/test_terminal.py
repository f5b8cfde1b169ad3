"""The terminal view: frames rendered into recorded consoles of fixed size."""

from __future__ import annotations

import io
import re
from typing import Literal

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from rich.console import Console
from rich.text import Text

from robomove.model import Robot, Scenario
from robomove.render import raster as R
from robomove.render.terminal import (
    SPEEDS,
    UPPER_HALF,
    HalfBlockCanvas,
    Mark,
    Playback,
    RunInfo,
    TerminalView,
    split_keys,
)
from robomove.results import Results, compute_results
from robomove.trajectory import Track, Trajectory
from robomove.verify import Violation

RECT = ((0.0, 0.0), (400.0, 0.0), (400.0, 200.0), (0.0, 200.0))
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def make_run() -> tuple[Scenario, Trajectory]:
    sc = Scenario(
        workspace=RECT,
        robots=(
            Robot("0", (20.0, 20.0), (300.0, 20.0), priority=2),
            Robot("7", (20.0, 150.0), (100.0, 150.0), priority=1),
        ),
        title="Two on a line",
    )
    tr = Trajectory(end_time=16.0)
    tr.tracks["0"] = Track("0", [0.0, 14.0], [[20.0, 20.0], [300.0, 20.0]])
    tr.tracks["7"] = Track("7", [0.0, 4.0], [[20.0, 150.0], [100.0, 150.0]])
    return sc, tr


def res(sc: Scenario, tr: Trajectory, violations: tuple[Violation, ...] = ()) -> Results:
    """The run's results with the given checker findings (the checker does not run)."""
    return compute_results(sc, tr, violations=list(violations))


def render(
    renderable: object,
    width: int,
    height: int,
    system: Literal["standard", "256", "truecolor"] = "truecolor",
) -> str:
    out = io.StringIO()
    console = Console(
        file=out,
        width=width,
        height=height,
        color_system=system,
        force_terminal=True,
    )
    console.print(renderable)
    return out.getvalue()


def plain(text: str) -> list[str]:
    return ANSI.sub("", text).rstrip("\n").split("\n")


def test_canvas_two_pixels_per_cell_with_exact_colours() -> None:
    pixels = np.array([[R.FLOOR, R.WALL, R.FLOOR], [R.FLOOR, R.FLAGGED, R.OUTSIDE]], np.uint8)
    text = render(HalfBlockCanvas(pixels), 10, 5)
    assert plain(text) == [" " + UPPER_HALF + UPPER_HALF]
    r, g, b = R.PALETTE[R.WALL]
    assert f"38;2;{r};{g};{b}" in text  # the upper pixel is the foreground
    r, g, b = R.PALETTE[R.FLAGGED]
    assert f"48;2;{r};{g};{b}" in text  # the lower pixel is the background
    r, g, b = R.PALETTE[R.FLOOR]
    assert f"48;2;{r};{g};{b}" in text  # equal pixels: a space on that background


def test_canvas_pads_an_odd_height_and_measures_its_width() -> None:
    canvas = HalfBlockCanvas(np.zeros((5, 7), np.uint8))
    assert canvas.height == 3 and canvas.width == 7
    assert len(plain(render(canvas, 20, 10))) == 3


def test_standard_colours_have_no_truecolor_codes() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    text = render(view.screen(Playback(16.0), 80, 20), 80, 20, "standard")
    assert "38;2;" not in text and "48;2;" not in text
    assert UPPER_HALF in text


def test_screen_fits_the_console_and_fills_the_results_in() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr), info=RunInfo("hybrid", 0.25, "solved"))
    early = plain(render(view.screen(Playback(16.0, time=2.0), 100, 24), 100, 24))
    assert 0 < len(early) <= 24
    assert all(len(line) <= 100 for line in early)
    joined = "\n".join(early)
    assert "Two on a line" in joined
    assert "t =    2.0 s / 16.0 s" in joined
    assert "planner: hybrid (0.25 s), solved" in joined
    assert "checker: verified" in joined
    assert "arrived 0 of 2" in joined
    assert not re.search(r"\b4\.0\b", joined)
    later = "\n".join(plain(render(view.screen(Playback(16.0, time=5.0), 100, 24), 100, 24)))
    assert re.search(r"7\s+1\s+4\.0", later)
    assert "arrived 1 of 2" in later
    final = "\n".join(plain(render(view.screen(Playback(16.0, time=16.0), 100, 24), 100, 24)))
    assert re.search(r"0\s+2\s+14\.0", final) and "finished" in final


def test_canvas_shows_the_robot_colour_where_it_is() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    raster = view.raster_for(60, 15)
    frame = raster.frame(0.0)
    c, r = raster.layout.to_px(30.0, 30.0)  # inside robot 0's square at t = 0
    assert frame[int(r), int(c)] == R.robot_ink(0, R.SOLID)
    text = render(view.screen(Playback(16.0), 60 + 37, 15), 60 + 37, 15)
    rgb = R.PALETTE[R.robot_ink(0, R.SOLID)]
    assert "{};{};{}".format(*rgb) in text


def test_violations_in_the_panel() -> None:
    sc, tr = make_run()
    v = Violation("robot-robot", ("0", "7"), 3.0, (0.0, 0.0))
    view = TerminalView(sc, tr, res(sc, tr, (v,)))
    text = "\n".join(plain(render(view.screen(Playback(16.0, time=3.2), 100, 30), 100, 30)))
    assert "checker: 1 violation(s)" in text
    assert "robot-robot 0, 7 at 3.0 s" in text


def test_rasterizer_rebuilt_only_on_resize() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    a = view.raster_for(80, 20)
    assert view.raster_for(80, 20) is a
    b = view.raster_for(120, 40)
    assert b is not a and b.layout.width > a.layout.width


def test_playback_keys() -> None:
    pb = Playback(end_time=10.0)
    pb.advance(1.0)
    assert pb.time == 1.0
    assert pb.handle_key(" ") and pb.paused
    pb.advance(5.0)
    assert pb.time == 1.0  # paused: the clock stands
    pb.handle_key(".")
    assert pb.time == 1.25
    pb.handle_key("+")
    assert pb.speed == 2.0
    pb.handle_key(".")
    assert pb.time == 1.75
    pb.handle_key(" ")
    pb.advance(100.0)
    assert pb.time == 10.0 and pb.finished
    pb.handle_key("r")
    assert pb.time == 0.0
    pb.handle_key("-")
    pb.handle_key("-")
    assert pb.speed == 0.5
    assert not pb.handle_key("q")


def test_step_only_while_paused() -> None:
    pb = Playback(end_time=10.0)
    pb.handle_key(".")
    assert pb.time == 0.0


@settings(max_examples=40)
@given(st.lists(st.sampled_from([" ", ".", "+", "-", "r", "x"]), max_size=30))
def test_speed_stays_on_the_ladder_and_time_in_range(keys: list[str]) -> None:
    pb = Playback(end_time=3.0)
    for key in keys:
        assert pb.handle_key(key)
        pb.advance(0.4)
        assert pb.speed in SPEEDS
        assert 0.0 <= pb.time <= 3.0


def crowd(n: int) -> tuple[Scenario, Trajectory]:
    """`n` robots on a 1200 x 800 floor, robot i arriving at time i / 10 + 1."""
    robots, tracks = [], {}
    for i in range(n):
        x, y = 20.0 * (i % 50), 40.0 * (i // 50)
        robots.append(Robot(str(i), (x, y), (x + 20.0, y)))
        tracks[str(i)] = Track(str(i), [0.0, 1.0 + i / 10], [[x, y], [x + 20.0, y]])
    ws = ((0.0, 0.0), (1200.0, 0.0), (1200.0, 800.0), (0.0, 800.0))
    return Scenario(workspace=ws, robots=tuple(robots)), Trajectory(tracks, {}, 2.0 + n / 10)


def test_panel_height_does_not_depend_on_the_robot_count() -> None:
    heights = []
    for n in (60, 600):
        sc, tr = crowd(n)
        view = TerminalView(sc, tr, res(sc, tr))
        pb = view.playback()
        pb.time = 3.0
        lines = plain(render(view.panel(pb, height=40), 36, 200))
        heights.append(len(lines))
        joined = "\n".join(lines)
        assert f"arrived 21 of {n}" in joined and "latest" in joined and "slowest" in joined
    assert heights[0] == heights[1] <= 40


def test_screen_of_many_robots_fits_the_console() -> None:
    sc, tr = crowd(300)
    view = TerminalView(sc, tr, res(sc, tr))
    lines = plain(render(view.screen(view.playback(), 160, 50), 160, 50))
    assert len(lines) <= 50 and all(len(line) <= 160 for line in lines)


def test_follow_keys_cycle_and_type_an_id() -> None:
    sc, tr = crowd(12)
    view = TerminalView(sc, tr, res(sc, tr))
    pb = view.playback()
    pb.handle_key("n")
    assert pb.selected == "0"
    pb.handle_key("p")
    assert pb.selected == "11"
    pb.handle_key("n")
    assert pb.selected == "0"
    for key in "f7\r":
        assert pb.handle_key(key)
    assert pb.selected == "7" and pb.entering is None
    for key in "f99\r":
        pb.handle_key(key)
    assert pb.selected == "7" and pb.message == "no robot 99"
    for key in "f1\x7f3\r":
        pb.handle_key(key)
    assert pb.selected == "3"
    pb.handle_key("f")
    assert pb.handle_key("q") and pb.entering == "q"  # typing: q is part of the id
    pb.handle_key("\x1b")
    assert pb.entering is None and pb.selected == "3"
    pb.handle_key("c")
    assert pb.selected is None


def test_followed_robot_is_highlighted_in_canvas_and_panel() -> None:
    sc, tr = crowd(40)
    view = TerminalView(sc, tr, res(sc, tr))
    pb = view.playback()
    pb.selected, pb.time = "5", 0.5
    text = render(view.screen(pb, 120, 40), 120, 40)
    assert "following 5 moving" in "\n".join(plain(text))
    r, g, b = R.PALETTE[R.SELECTED]
    assert f"{r};{g};{b}" in text


def test_key_help_toggles() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    pb = view.playback()
    short = "\n".join(plain(render(view.panel(pb), 40, 60)))
    pb.handle_key("?")
    long = "\n".join(plain(render(view.panel(pb), 40, 60)))
    assert "type a robot id" not in short and "type a robot id" in long


def test_titles_and_names_are_shown_as_written() -> None:
    sc = Scenario(
        workspace=RECT,
        robots=(Robot("[red]x", (20.0, 20.0), (60.0, 20.0)),),
        title="[bold]not markup[/bold]",
    )
    tr = Trajectory({"[red]x": Track("[red]x", [0.0, 2.0], [[20.0, 20.0], [60.0, 20.0]])}, {}, 3.0)
    view = TerminalView(sc, tr, res(sc, tr))
    joined = "\n".join(plain(render(view.screen(view.playback(), 100, 20), 100, 20)))
    assert "[bold]not markup[/bold]" in joined and "[red]x" in joined


def test_arrow_keys_arrive_as_one_key_each() -> None:
    assert split_keys("\x1b[A\x1b[B\x1b[C\x1b[Dq") == ["up", "down", "right", "left", "q"]
    assert split_keys("\x1bOA") == ["up"]  # application cursor mode
    assert split_keys("\x1b[5~x") == ["x"]  # page up: not one of ours
    assert split_keys("\x1b") == ["\x1b"]


def test_marks_are_drawn_over_the_canvas() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    plain_frame = view.frame(0.0, 80, 20).copy()
    marked = view.frame(0.0, 80, 20).copy()
    view.draw_marks(
        marked, [Mark("square", (200.0, 100.0)), Mark("line", (0.0, 0.0), (400.0, 200.0))], 80, 20
    )
    changed = marked != plain_frame
    assert changed.any() and set(np.unique(marked[changed]).tolist()) == {R.SELECTED}


def test_retarget_keeps_the_clock_and_the_followed_robot() -> None:
    pb = Playback(end_time=10.0, time=4.0, robots=("0", "1"), selected="1")
    pb.retarget(20.0, ("0", "1", "2"))
    assert (pb.time, pb.end_time, pb.selected) == (4.0, 20.0, "1")
    pb.cycle(1)
    assert pb.selected == "2"
    pb.retarget(3.0, ("0",))
    assert pb.time == 3.0 and pb.finished


def test_the_panel_shows_the_live_lines_and_the_help_the_live_keys() -> None:
    sc, tr = make_run()
    view = TerminalView(sc, tr, res(sc, tr))
    pb = view.playback()
    extra = [Text("[bold]refused at 1 add robot 2[/bold]")]
    shown = "\n".join(plain(render(view.panel(pb, extra=extra), 40, 60)))
    assert "[bold]refused at 1 add robot 2[/bold]" in shown
    assert "a/A/g add robot" in shown
    pb.handle_key("?")
    help_text = "\n".join(plain(render(view.panel(pb), 40, 60)))
    assert "add a robot typed as x,y x,y" in help_text and "save scenario with changes" in help_text
