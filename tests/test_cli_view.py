"""`robomove play`, `robomove report` and `robomove demo` from the command line."""

from __future__ import annotations

import io
import os
import re
import sys
import termios
from collections.abc import Callable
from pathlib import Path

import pytest
from PIL import Image
from rich.console import Console

from robomove.cli import main
from robomove.cli import view as V
from robomove.fmt import format_scenario
from robomove.live import LiveSession
from robomove.model import Robot, Scenario
from robomove.run import Run, judge
from robomove.trajectory import Track, Trajectory

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")

SCENARIO = """\
title "CLI view test"
workspace (0,0) (200,0) (200,60) (120,60) (120,100) (0,100)
robot 0 (0,0) -> (60,0)
robot 1 (0,40) -> (0,80) priority 1
"""


def _frames(im: object) -> int:
    """Number of frames of an opened (animated) image."""
    n: int = getattr(im, "n_frames", 1)
    return n


@pytest.fixture()
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "two.rmv"
    path.write_text(SCENARIO)
    return path


def tiny_record() -> Run:
    sc = Scenario(
        workspace=((0.0, 0.0), (100.0, 0.0), (100.0, 60.0), (0.0, 60.0)),
        robots=(Robot("0", (0.0, 0.0), (40.0, 0.0)),),
        title="tiny",
    )
    tr = Trajectory(end_time=0.5)
    tr.tracks["0"] = Track("0", [0.0, 0.5], [[0.0, 0.0], [40.0, 0.0]])
    return judge(sc, tr, planner="paper")


def tiny_session() -> LiveSession:
    run = tiny_record()
    return LiveSession(format_scenario(run.scenario), "tiny.rmv", run=run)


def test_play_without_a_terminal_prints_the_results(
    scenario_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["play", str(scenario_file), "--planner", "paper"])
    out, err = capsys.readouterr()
    assert code == 0
    assert "CLI view test" in out and "arrived" in out
    assert "--gif" in err and "not a terminal" in err
    assert "\x1b[?1049h" not in out  # no alternate screen when not a terminal


def test_play_missing_file_is_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["play", str(tmp_path / "nope.rmv")])
    _, err = capsys.readouterr()
    assert code == 2
    assert "no such file" in err and "Traceback" not in err


def test_play_rejects_a_bad_speed(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["play", "--speed", "0"])
    assert exc.value.code == 2
    assert "positive number" in capsys.readouterr().err


def test_report_command(scenario_file: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "rep"
    code = main(["report", str(scenario_file), "-o", str(out_dir), "--planner", "paper"])
    assert code == 0
    names = sorted(p.name for p in out_dir.iterdir())
    assert names == ["report.md", "run.gif", "summary.png"]
    md = (out_dir / "report.md").read_text()
    assert md.startswith("# CLI view test") and "verified: no violations" in md
    with Image.open(out_dir / "run.gif") as im:
        assert _frames(im) > 2


@pytest.mark.slow
def test_demo_without_a_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code = main(["demo"])
    out, _ = capsys.readouterr()
    assert code in (0, 1)
    assert (tmp_path / "report" / "run.gif").is_file()
    assert (tmp_path / "report" / "report.md").is_file()
    assert "report written" in out


def test_interactive_playback_without_keyboard_ends_by_itself(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    sink = io.StringIO()
    console = Console(file=sink, width=90, height=20, force_terminal=True, color_system="256")
    V.play_interactive(tiny_session(), console, speed=4.0, hold_at_end=0.0)
    text = sink.getvalue()
    assert "\x1b[?1049h" in text and "\x1b[?1049l" in text  # alternate screen in and out
    assert "tiny" in text and "finished" in text


def test_interactive_keys_quit(monkeypatch: pytest.MonkeyPatch) -> None:
    keys = iter(["", " ", ".", "+", "q"])
    monkeypatch.setattr(V, "_read_keys", lambda fd, timeout: next(keys))
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    sink = io.StringIO()
    console = Console(file=sink, width=90, height=20, force_terminal=True)
    V.play_interactive(tiny_record(), console)
    assert "paused" in sink.getvalue()
    assert next(keys, "all keys used") == "all keys used"


def test_cbreak_mode_is_restored_after_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    master, slave = os.openpty()
    try:
        tty_in = os.fdopen(slave, "r", closefd=False)
        monkeypatch.setattr(sys, "stdin", tty_in)
        before = termios.tcgetattr(slave)
        with pytest.raises(KeyboardInterrupt), V.cbreak_keys() as fd:
            assert fd == slave
            inside = termios.tcgetattr(slave)
            assert not inside[3] & termios.ICANON and not inside[3] & termios.ECHO
            os.write(master, b"q")
            assert V._read_keys(fd, 1.0) == "q"
            raise KeyboardInterrupt
        assert termios.tcgetattr(slave) == before
    finally:
        os.close(master)
        os.close(slave)


def _scripted(
    session: LiveSession, keys: list[str], *, then: str | type[BaseException] = "q"
) -> Callable[[int | None, float], str]:
    """A key reader that hands out `keys`, then waits for the replans, then `then` (a key, or
    an exception raised as Ctrl-C would)."""
    pending = list(keys)

    def read(fd: int | None, timeout: float) -> str:
        if pending:
            return pending.pop(0)
        if session.pending is not None:
            session.pending.wait(30)  # the playback loop takes the new run in itself
            return ""
        if isinstance(then, str):
            return then
        raise then

    return read


def test_play_records_the_changes_made_with_keys(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    session = LiveSession(SCENARIO, "two.rmv")
    monkeypatch.setattr(V, "_read_keys", _scripted(session, [" ", "A", "100,0 160,40", "\r"]))
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    sink = io.StringIO()
    console = Console(file=sink, width=120, height=30, force_terminal=True)
    out = tmp_path / "rec.rmv"
    V.play_interactive(session, console, record=str(out))
    text = out.read_text()
    assert "at 0 add robot 2 (100,0) -> (160,40)" in text
    assert "replanned in" in ANSI.sub("", sink.getvalue())
    assert main(["run", str(out), "--planner", "hybrid"]) == 0


def test_ctrl_c_restores_and_still_writes_the_recording(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    session = LiveSession(SCENARIO, "two.rmv")
    reader = _scripted(session, [" ", "X", "1", "\r"], then=KeyboardInterrupt)
    monkeypatch.setattr(V, "_read_keys", reader)
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    sink = io.StringIO()
    console = Console(file=sink, width=120, height=30, force_terminal=True)
    out = tmp_path / "rec.rmv"
    with pytest.raises(KeyboardInterrupt):
        V.play_interactive(session, console, record=str(out))
    assert "\x1b[?1049l" in sink.getvalue()  # the alternate screen was left
    assert "at 0 remove robot 1" in out.read_text()


def test_play_help_names_the_live_keys(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["play", "--help"])
    out = capsys.readouterr().out
    assert "--record" in out and "add a robot" in out
