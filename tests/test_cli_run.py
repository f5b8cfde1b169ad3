"""``robomove run``: tables, the checker's verdict, JSON, trajectory files and exit codes."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest
from schema_check import results_json

from robomove import dsl
from robomove.cli import main
from robomove.trajectory import Trajectory
from robomove.verify import verify

LANES = """\
title "three lanes"
workspace 640 x 480
planner paper
robot a (20,20) -> (580,20)
robot b (580,60) -> (20,60) priority 2
robot c (20,100) -> (300,100) speed 40
"""

HEAD_ON = """\
workspace 640 x 480
robot A (0,0) -> (200,0)
robot B (200,0) -> (0,0)
"""

RESULT_KEYS = {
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
}
ROBOT_KEYS = {"name", "priority", "entered", "arrived", "distance", "waiting", "status"}


def write(tmp_path: Path, text: str, name: str = "s.rmv") -> str:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_lanes_are_solved_and_verified(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", write(tmp_path, LANES)])
    out = capsys.readouterr().out
    assert code == 0
    for word in ("robot", "priority", "entered", "arrived", "distance", "waiting", "status"):
        assert word in out
    assert "verified" in out
    assert "planner paper" in out
    # declaration order, whatever the priorities (b has the highest)
    assert out.index("│ a") < out.index("│ b") < out.index("│ c")


def test_json_has_the_documented_layout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, LANES)
    code = main(["run", path, "--json"])
    captured = capsys.readouterr()
    data = results_json(captured.out)
    assert code == 0
    assert set(data) >= RESULT_KEYS
    assert data["format"] == "robomove-results/1"
    assert data["scenario"] == path and data["title"] == "three lanes"
    assert data["planner"] == "paper" and data["status"] == "solved"
    assert data["verified"] is True and data["violations"] == []
    assert [r["name"] for r in data["robots"]] == ["a", "b", "c"]
    for r in data["robots"]:
        assert set(r) >= ROBOT_KEYS
        assert r["status"] == "arrived"
    a = next(r for r in data["robots"] if r["name"] == "a")
    assert a["arrived"] == 28.0 and a["distance"] == 560.0 and a["waiting"] == 0.0
    assert data["makespan"] == 28.0


def test_deadlock_exits_1_and_reports_who_did_not_arrive(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", write(tmp_path, HEAD_ON), "--planner", "paper", "--json"])
    captured = capsys.readouterr()
    data = results_json(captured.out)
    assert code == 1
    assert data["status"] == "deadlock"
    assert {r["status"] for r in data["robots"]} == {"not_arrived"}
    [failure] = data["failures"]
    assert failure["rule"] == "deadlock" and failure["robots"] == ["A", "B"]
    assert failure["time"] <= data["end_time"]
    assert "deadlock" in captured.err  # diagnostics on standard error


def test_checker_violations_are_listed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the two-corner DC check lets A step into B (tests/test_paper.py works it out)
    text = "workspace 640 x 480\nrobot A (0,20) -> (100,20)\nrobot B (50,10) -> (50,10)\n"
    code = main(["run", write(tmp_path, text), "--planner", "paper", "--json"])
    data = results_json(capsys.readouterr().out)
    assert code == 1
    assert data["status"] == "collided"  # the overlap outranks the deadlock that follows
    assert data["verified"] is False
    assert [f["rule"] for f in data["failures"]] == ["dc-check", "deadlock"]
    [v] = data["violations"]
    assert v["kind"] == "robot-robot" and sorted(v["subjects"]) == ["A", "B"]
    assert v["time"] == pytest.approx(1.5)
    code = main(["run", write(tmp_path, text), "--planner", "paper"])
    out = capsys.readouterr().out
    assert "1 violation" in out and "robot-robot" in out


def test_trajectory_file_is_written_and_checks_clean(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, LANES)
    target = tmp_path / "out" / "traj.json"
    target.parent.mkdir()
    code = main(["run", path, "--trajectory", str(target)])
    capsys.readouterr()
    assert code == 0
    traj = Trajectory.loads(target.read_text(encoding="utf-8"))
    assert set(traj.tracks) == {"a", "b", "c"}
    assert verify(dsl.load(path), traj) == []
    assert [p.name for p in target.parent.iterdir()] == ["traj.json"]  # no temporary left


def test_default_file_is_the_bundled_paper_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--planner", "paper", "--json"])
    data = results_json(capsys.readouterr().out)
    assert data["scenario"] == "scenarios/paper.rmv"
    assert data["planner"] == "paper"
    assert code in (0, 1)
    assert code == (0 if data["status"] == "solved" and data["verified"] else 1)
    assert len(data["robots"]) == 6


def test_standard_input(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(LANES.encode())))
    code = main(["run", "-", "--json", "--seed", "3"])
    assert code == 0
    assert results_json(capsys.readouterr().out)["scenario"] == "<stdin>"


def test_bad_scenario_exits_2_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", write(tmp_path, "workspace 640 x 480\nrobot a (20,20) -> \n")])
    captured = capsys.readouterr()
    assert code == 2
    assert "error" in captured.err and "Traceback" not in captured.err
    assert captured.out == ""


def test_missing_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(tmp_path / "nope.rmv")]) == 2
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args", [["--time-limit", "-1"], ["--horizon", "0"], ["--planner", "magic"], ["--seed", "x"]]
)
def test_bad_usage_exits_2(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["run", *args])
    assert info.value.code == 2
    capsys.readouterr()


def test_horizon_option_stops_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", write(tmp_path, LANES), "--horizon", "5", "--json"])
    data = results_json(capsys.readouterr().out)
    assert code == 1
    assert data["status"] == "incomplete"
    assert data["horizon"] == 5.0
    assert {r["status"] for r in data["robots"]} == {"not_arrived"}
    assert [f["rule"] for f in data["failures"]] == ["horizon"]


def test_gif_option_writes_an_animation(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from PIL import Image

    out = tmp_path / "lanes.gif"
    code = main(["run", write(tmp_path, LANES), "--gif", str(out), "--fps", "5", "--scale", "0.5"])
    capsys.readouterr()
    assert code == 0
    with Image.open(out) as im:
        assert im.size[0] <= 400  # scale 0.5 of a 640 px wide workspace (plus the result strip)
        assert getattr(im, "n_frames", 1) > 5
        assert im.info["duration"] == 200


@pytest.mark.parametrize("option", ["--fps", "--scale"])
def test_gif_options_reject_non_positive_without_talking_of_seconds(
    option: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["run", "--gif", "x.gif", option, "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}: expected a positive number, got '0'" in err
    assert "seconds" not in err.splitlines()[-1]


def test_an_unknown_option_gets_the_subcommands_usage(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["run", "--no-such-option"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: robomove run") and "--no-such-option" in err


def test_the_command_table_matches_what_the_modules_register() -> None:
    import argparse

    from robomove.cli import COMMANDS, build_parser

    parser = build_parser()
    [sub] = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    registered = [(c.dest, c.help) for c in sub._choices_actions]
    assert registered == [(name, help_line) for name, _module, help_line in COMMANDS]


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["run", "--help"]])
def test_version_and_help_import_no_planner_numpy_or_rich(argv: list[str]) -> None:
    """What makes ``robomove --version`` and ``--help`` answer at once: they import none of
    the heavy modules (the figures are in docs/benchmarks.md)."""
    import subprocess

    probe = (
        "import sys\n"
        "from robomove.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = ('numpy', 'rich', 'lark', 'PIL', 'robomove.planners', 'robomove.simulate')\n"
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    )
    assert done.stdout.strip().splitlines()[-1] == "[]"
