"""Changes made while a scenario plays: keys, replanning, refusals and the recording."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robomove.cli import main
from robomove.fileio import read_text
from robomove.fmt import format_number
from robomove.live import (
    Cursor,
    LiveSession,
    RunOptions,
    event_time,
    free_squares,
    next_obstacle_name,
    next_robot_name,
    same_before,
    with_event,
)
from robomove.model import AddRobot, AddWall, Event, RemoveObstacle, RemoveRobot, Robot
from robomove.render.terminal import LiveEditor, TerminalView, split_keys
from robomove.run import execute, parse_text, run_file
from robomove.validate import check
from robomove.verify import verify

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper.rmv"

SMALL = """\
title "Live test"
workspace 200 x 120
robot_size 20
speed 20
planner prioritized

wall w (100,0) -> (100,60)

robot 0 (0,0) -> (160,0)
robot 1 (0,100) -> (180,100) priority 1
"""


def session_of(text: str, **options: object) -> LiveSession:
    return LiveSession(text, "live.rmv", options=RunOptions(**options))  # type: ignore[arg-type]


def editor_of(session: LiveSession, save: Path) -> LiveEditor:
    view = TerminalView(session.scenario, session.run.trajectory, session.run.results)
    return LiveEditor(session, view.playback(), save_path=str(save))


def press(editor: LiveEditor, keys: str) -> None:
    """Feed `keys` as the terminal sends them (arrows as escape sequences)."""
    for key in split_keys(keys):
        assert editor.handle_key(key)


UP, DOWN, RIGHT, LEFT = "\x1b[A", "\x1b[B", "\x1b[C", "\x1b[D"


def arrivals(run: object) -> list[tuple[str, float | None]]:
    return [(r.name, r.arrived) for r in run.results.robots]  # type: ignore[attr-defined]


@pytest.mark.slow
def test_keys_add_two_robots_and_a_wall_and_the_recording_replays(tmp_path: Path) -> None:
    session = LiveSession(read_text(PAPER), str(PAPER))
    out = tmp_path / "live.rmv"
    ed = editor_of(session, out)
    assert ed.cursor.point == (320.0, 240.0)
    # a robot picked on the canvas at 3 s: start where the cursor is, goal 6 left and 3 down
    ed.playback.time = 3.0
    press(ed, "a\r" + LEFT * 6 + DOWN * 3 + "\r")
    assert session.wait(30) is not None and session.refused is None
    # a robot typed at 5.004 s (made at 5 s)
    ed.playback.time = 5.004
    press(ed, "A20,20 600,440\r")
    assert session.wait(30) is not None and session.refused is None
    # a wall picked at 7 s from (400,400) to (480,400)
    ed.playback.time = 7.0
    press(ed, "w" + RIGHT * 10 + DOWN * 5 + "\r" + RIGHT * 4 + "\r")
    assert session.wait(30) is not None and session.refused is None
    press(ed, "s")
    assert "saved 3 change(s)" in ed.note
    events = [(e.time, e.action) for e in session.scenario.events]
    assert (3.0, AddRobot(Robot("6", (320.0, 240.0), (200.0, 300.0)))) in events
    assert (5.0, AddRobot(Robot("7", (20.0, 20.0), (600.0, 440.0)))) in events
    assert any(t == 7.0 and isinstance(a, AddWall) and a.wall.name == "w1" for t, a in events)
    live = session.run
    assert live.solved and live.violations == ()
    assert verify(live.scenario, live.trajectory) == []
    # the recording parses, passes check, and a run of it has the arrival times seen
    text = out.read_text()
    assert "at 3 add robot 6 (320,240) -> (200,300)" in text
    assert "at 7 add wall w1 (400,400) -> (480,400)" in text
    assert parse_text(text, str(out)) == live.scenario
    assert main(["check", str(out)]) == 0
    replay = run_file(str(out))
    assert arrivals(replay) == arrivals(live) and replay.solved
    assert replay.trajectory.end_time == live.trajectory.end_time


def test_the_plan_before_a_change_stays_the_same() -> None:
    session = session_of(SMALL)
    before = session.run
    session.background = False
    session.add_robot((0.0, 40.0), (180.0, 40.0), 2.0)
    after = session.poll()
    assert after is not None and session.applied is not None
    assert session.applied.same_before
    assert same_before(before.trajectory, after.trajectory, 2.0)
    assert session.applied.plans_reused == 1
    # a run from scratch of the same scenario (no plans reused) is the same run
    fresh = execute(after.scenario)
    for name, track in fresh.trajectory.tracks.items():
        live = after.trajectory.tracks[name]
        assert track.times.tolist() == live.times.tolist()
        assert track.xy.tolist() == live.xy.tolist()


def test_the_paper_planner_replans_from_scratch_and_keeps_the_plan_before() -> None:
    session = session_of(SMALL, planner="paper")
    session.background = False
    session.remove_robot("1", 1.5)
    assert session.poll() is not None and session.applied is not None
    assert session.applied.same_before and session.applied.plans_reused == 0
    assert session.applied.plans_made == 2  # at 0 again, and at the change
    [(name, was, now, status)] = session.applied.arrivals
    assert (name, now, status) == ("1", None, "removed") and was is not None


def test_a_start_inside_a_wall_is_refused_with_checks_message() -> None:
    session = session_of(SMALL)
    run = session.run
    session.add_robot((90.0, 10.0), (160.0, 60.0), 1.0)
    assert session.wait(30) is None
    wanted = with_event(run.scenario, Event(1.0, AddRobot(Robot("2", (90.0, 10.0), (160.0, 60.0)))))
    [diag] = check(wanted)
    assert session.refused is not None and diag.message in session.refused
    assert session.run is run and session.changes == []


def test_a_robot_outside_the_workspace_is_refused_and_the_run_goes_on() -> None:
    session = session_of(SMALL)
    run = session.run
    session.add_robot((190.0, 10.0), (160.0, 60.0), 1.0)
    assert session.wait(30) is None
    assert session.refused is not None and "workspace" in session.refused
    assert session.run is run
    # the next change is made as if the refused one had not been asked for
    session.remove_robot("0", 1.0)
    assert session.wait(30) is not None and session.refused is None
    assert [e.action for e in session.scenario.events] == [RemoveRobot("0")]


def test_removing_by_cursor_by_id_and_a_wall_by_name(tmp_path: Path) -> None:
    session = session_of(SMALL)
    ed = editor_of(session, tmp_path / "out.rmv")
    ed.cursor.x, ed.cursor.y = 0.0, 100.0  # on robot 1 at time 0
    press(ed, "x\r")
    session.wait(30)
    press(ed, "X0\r")
    session.wait(30)
    ed.playback.time = 2.0
    press(ed, "dw\r")
    session.wait(30)
    press(ed, "x\r")  # nobody is under the cursor any more
    assert ed.note == "no robot under the cursor"
    actions = [e.action for e in session.scenario.events]
    assert actions == [RemoveRobot("1"), RemoveRobot("0"), RemoveObstacle("w", "wall")]


def test_a_random_robot_is_added_on_a_free_place() -> None:
    session = session_of(SMALL)
    session.add_random_robot(1.0)
    assert session.wait(30) is not None and session.refused is None
    [event] = session.scenario.events
    assert isinstance(event.action, AddRobot) and event.action.robot.name == "2"
    free = free_squares(session.run, 1.0)
    assert event.action.robot.goal not in free  # taken now


def test_changes_asked_for_meanwhile_wait_their_turn() -> None:
    session = session_of(SMALL)
    session.add_robot((0.0, 40.0), (180.0, 40.0), 1.0)
    session.add_robot((40.0, 60.0), (140.0, 60.0), 1.0)
    assert session.busy
    session.wait(30)
    assert [e.action.robot.name for e in session.scenario.events] == ["2", "3"]  # type: ignore[union-attr]
    assert not session.busy and session.run.solved


def test_escape_cancels_picking_and_typing(tmp_path: Path) -> None:
    session = session_of(SMALL)
    ed = editor_of(session, tmp_path / "out.rmv")
    press(ed, "a\r\x1b")
    assert ed.picking is None and not session.busy
    press(ed, "Wabc\x7f\x1b")
    assert ed.typing is None and not session.busy
    press(ed, "A1,2\r")  # one point only
    assert "two points" in ed.note and not session.busy


def test_picking_lets_the_playback_keys_through(tmp_path: Path) -> None:
    session = session_of(SMALL)
    ed = editor_of(session, tmp_path / "out.rmv")
    press(ed, "b ")
    assert ed.picking == "b" and ed.playback.paused
    press(ed, RIGHT + "\r")
    assert [m.kind for m in ed.marks()] == ["point", "rect", "point"]
    assert not ed.handle_key("q")


def test_names_of_added_robots_walls_and_blocks() -> None:
    sc = parse_text(SMALL, "s.rmv")
    assert next_robot_name(sc) == "2"
    assert next_obstacle_name(sc, "w") == "w1"


def test_the_cursor_stays_in_the_workspace_bounds() -> None:
    c = Cursor((0.0, 0.0, 200.0, 120.0), 20.0)
    for _ in range(50):
        c.move(-1, 1)
    assert c.point == (0.0, 120.0)


@given(st.floats(min_value=-5.0, max_value=1e5, allow_nan=False))
def test_event_times_read_back_as_written(t: float) -> None:
    made = event_time(t)
    assert float(format_number(made)) == made
    assert made >= 0.0 and (t < 0 or abs(made - t) <= 0.005 + 1e-9)


def test_a_recording_played_again_keeps_one_comment_over_its_changes(tmp_path: Path) -> None:
    first = session_of(SMALL, seed=3)
    first.remove_robot("1", 1.0)
    first.wait(30)
    again = session_of(first.record_text(), seed=3)
    again.remove_robot("0", 2.0)
    again.wait(30)
    text = again.record_text()
    assert text.count("changes made while the scenario played") == 1
    assert text.count("# replay with: robomove run FILE --seed 3") == 1
    assert text.rstrip().endswith("at 1 remove robot 1\nat 2 remove robot 0")


OPEN = """\
title "Live any-angle test"
workspace 400 x 240
robot_size 20
speed 20
planner hybrid

robot 0 (0,0) -> (200,120)
robot 1 (0,220) -> (200,140)
robot 2 (380,0) -> (260,100)
robot 3 (380,220) -> (260,200)
"""


def test_an_any_angle_recording_replays_the_plan_seen_with_the_kept_tracks() -> None:
    session = session_of(OPEN, refine=0.0)
    session.background = False
    session.add_robot((380.0, 100.0), (300.0, 120.0), 2.0)
    live = session.poll()
    assert live is not None and session.applied is not None and session.applied.same_before
    assert session.applied.plans_reused == 1
    assert int(live.results.stats["anyangle_kept"]) >= 2  # only the robots near it replanned
    assert live.solved and live.violations == ()
    # the recorded file run from scratch goes through the same plans, track by track
    replay = execute(parse_text(session.record_text(), "recorded.rmv"), refine=0.0)
    assert arrivals(replay) == arrivals(live)
    for name, track in replay.trajectory.tracks.items():
        seen = live.trajectory.tracks[name]
        assert track.times.tolist() == seen.times.tolist()
        assert track.xy.tolist() == seen.xy.tolist()
