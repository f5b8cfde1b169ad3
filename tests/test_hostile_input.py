"""Hostile and extreme input: every file and option gets a located error and exit 2 (or 1 for
`check`), never a traceback, within bounded memory and time."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from shipped_data import MOVINGAI

from robomove import dsl, validate
from robomove.cli import main
from robomove.cli._common import safe_markup, safe_text
from robomove.errors import Diagnostic, ScenarioError, ScenarioSyntaxError, printable

SCENARIO = "workspace 400 x 400\nrobot a (0,0) -> (100,0)\n"
HOSTILE_TITLE = 'title "[/bold] [link=http://evil]x[/link] [red]red \u202e"\n'


def _trajectory(points: object, **extra: object) -> str:
    doc = {
        "format": "robomove-trajectory/1",
        "end_time": 1,
        "robots": [{"name": "a", "left": None, "points": points}],
    }
    doc.update(extra)
    return json.dumps(doc)


def _run(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------- trajectory files


@pytest.mark.parametrize(
    "text, words",
    [
        (_trajectory([[0, 0, 0], [1, -5e20, 0]]), "beyond ±1e+09 pixels"),
        (_trajectory([[0, 0, 0], [1, 1e21, 0]]), "beyond ±1e+09 pixels"),
        (_trajectory([[0, 0, 0], [1, 1e308, 1e308]]), "beyond ±1e+09 pixels"),
        (_trajectory([[0, 0, 0], [1, 10**400, 0]]), "digits is too long"),
        (_trajectory([[0, 0, 0], [1, "1" * 5000, 0]]), "points must be numbers"),
        ('{"format": "robomove-trajectory/1", "end_time": ' + "7" * 4400 + "}", "4400 digits"),
        ("[" * 200_000, "nested deeper"),
        ('{"x":' * 100_000, "nested too deeply"),
        (_trajectory([[0, 0, 0]], end_time=float("inf")), "not a finite number"),
    ],
)
def test_verify_refuses_a_hostile_trajectory_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, words: str
) -> None:
    (tmp_path / "s.rmv").write_text(SCENARIO)
    (tmp_path / "t.json").write_text(text)
    code, out, err = _run(capsys, ["verify", str(tmp_path / "s.rmv"), str(tmp_path / "t.json")])
    assert code == 2, (out, err)
    assert words in err and "Traceback" not in err
    assert "t.json:" in err  # located


def test_verify_refuses_a_trajectory_file_beyond_the_input_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ROBOMOVE_MAX_INPUT_BYTES", "1000")
    (tmp_path / "s.rmv").write_text(SCENARIO)
    (tmp_path / "t.json").write_text(_trajectory([[t, 0, 0] for t in range(200)]))
    code, _, err = _run(capsys, ["verify", str(tmp_path / "s.rmv"), str(tmp_path / "t.json")])
    assert code == 2 and "larger than the input limit of 1,000 bytes" in err


def test_verify_of_a_still_trajectory_is_not_verified(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "s.rmv").write_text(SCENARIO)
    (tmp_path / "t.json").write_text(_trajectory([[0, 0, 0]]))
    code, out, _ = _run(capsys, ["verify", str(tmp_path / "s.rmv"), str(tmp_path / "t.json")])
    assert code == 1 and "not-at-goal" in out
    code, out, _ = _run(
        capsys, ["verify", str(tmp_path / "s.rmv"), str(tmp_path / "t.json"), "--json"]
    )
    data = json.loads(out)
    assert data["verified"] is False
    assert data["violations"] == [
        {"kind": "not-at-goal", "subjects": ["a"], "time": 1.0, "where": [10.0, 10.0]}
    ]


# ------------------------------------------------------------------- text to the terminal


def test_safe_text_is_plain_and_shows_control_characters() -> None:
    t = safe_text("[/bold] \x1b[2J")
    assert t.plain == "[/bold] \\x1b[2J" and not t.spans
    assert safe_markup("[/bold]\x07") == "\\[/bold]\\x07"
    assert printable("tab\tkept, cr\r shown") == "tab\tkept, cr\\r shown"


def test_a_diagnostic_shows_the_escape_codes_of_its_line_and_moves_the_caret() -> None:
    d = Diagnostic("bad", "f\x1b.rmv", 1, 9, 'title "\x1b[2J"', 1)
    text = d.render()
    assert "\x1b" not in text and "f\\x1b.rmv" in text
    line, caret = text.splitlines()[1:3]
    assert line == '  title "\\x1b[2J"' and caret.index("^") == line.index("[2J")


@pytest.mark.parametrize("command", ["run", "play"])
def test_a_hostile_title_is_printed_as_plain_text(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    path = tmp_path / "t.rmv"
    path.write_text("workspace 100 x 100\n" + HOSTILE_TITLE + "robot a (0,0) -> (40,0)\n")
    code, out, err = _run(capsys, [command, str(path), "--planner", "prioritized"])
    assert code == 0, err
    assert "\x1b]8" not in out and "\u202e" not in out and "\x1b" not in err
    assert "[/bold]" in out and "[link=http://evil]x[/link]" in out and "\\u202e" in out


def test_an_error_in_a_file_with_escape_codes_prints_no_escape_codes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "t.rmv"
    path.write_text('workspace 100 x 100\ntitle "\x1b]0;pwn\x07" oops\n')
    code, _, err = _run(capsys, ["check", str(path)])
    assert code == 1 and "\x1b" not in err and "\x07" not in err and "\\x1b]0;pwn" in err


# ------------------------------------------------------------------- numbers and sizes


def test_a_control_character_in_a_title_is_a_located_error() -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse('workspace 100 x 100\ntitle "red \x1b[31m"\n', file="t.rmv")
    d = info.value.diagnostics[0]
    assert (d.line, d.column) == (2, 12) and "control character '\\x1b'" in d.message
    assert "\x1b" not in info.value.diagnostics[0].render()


def test_fmt_on_a_terminal_shows_the_escape_codes_of_comments(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    path = tmp_path / "c.rmv"
    path.write_text("workspace 100 x 100  # \x1b[2J\n")
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    assert main(["fmt", str(path)]) == 0
    assert capsys.readouterr().out == "workspace 100 x 100  # \\x1b[2J\n"


def test_a_priority_of_5000_digits_is_a_located_error() -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse("workspace 400 x 400\nrobot a (0,0) -> (40,0) priority " + "9" * 5000 + "\n")
    d = info.value.diagnostics[0]
    assert (d.line, d.column) == (2, 34) and "priority is too large" in d.message


def test_a_priority_beyond_a_billion_is_refused_and_one_within_accepted() -> None:
    with pytest.raises(ScenarioSyntaxError, match="priority is too large"):
        dsl.parse("workspace 400 x 400\nrobot a (0,0) -> (40,0) priority -1000000001\n")
    s = dsl.parse("workspace 400 x 400\nrobot a (0,0) -> (40,0) priority -1000000000\n")
    assert s.robots[0].priority == -(10**9)


def test_a_number_of_thousands_of_digits_is_too_large() -> None:
    with pytest.raises(ScenarioSyntaxError, match="number is too large"):
        dsl.parse("workspace " + "1" * 5000 + " x 10\n")


def test_a_long_title_is_refused_before_it_costs_memory() -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse('workspace 100 x 100\ntitle "' + "a" * 200_000 + '"\n')
    d = info.value.diagnostics[0]
    assert d.line == 2 and "more than the limit of 100,000" in d.message
    with pytest.raises(ScenarioSyntaxError, match="longer than 1,000 characters"):
        dsl.parse('workspace 100 x 100\ntitle "' + "a" * 5000 + '"\n')


def test_touching_the_boundary_within_rounding_is_inside() -> None:
    s = dsl.parse("workspace 0.3 x 0.3\nrobot_size 0.1\nrobot a (0.2,0.2) -> (0,0)\n")
    assert s.robots[0].start == (0.2, 0.2)
    text = (
        "workspace 0.3 x 0.3\nrobot_size 0.1\n"
        "robot a (0.2,0.2) -> (0,0)\nrobot b (0.1,0.2) -> (0.1,0)\n"
    )
    assert dsl.parse(text).robots[1].name == "b"  # 0.1 + 0.1 touches 0.2, after rounding


def test_a_real_overlap_is_still_found_at_small_sizes() -> None:
    text = (
        "workspace 0.3 x 0.3\nrobot_size 0.1\n"
        "robot a (0.1,0.1) -> (0,0)\nrobot b (0.15,0.1) -> (0.2,0)\n"
    )
    with pytest.raises(ScenarioError, match="overlaps"):
        dsl.parse(text)


def test_a_robot_below_the_smallest_size_is_refused() -> None:
    with pytest.raises(ScenarioError, match="too small"):
        dsl.parse("workspace 1 x 1\nrobot_size 0.0000001\n")


@pytest.mark.parametrize("size", ["1e-12", "1e9"])
def test_import_writes_only_files_that_check_accepts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], size: str
) -> None:
    out = tmp_path / "imp.rmv"
    code, _, err = _run(
        capsys,
        [
            "import",
            str(MOVINGAI / "empty-8-8.map"),
            "--scen",
            str(MOVINGAI / "empty-8-8-random-1.scen"),
            "--agents",
            "3",
            "--robot-size",
            size,
            "-o",
            str(out),
        ],
    )
    assert code == 2 and not out.exists() and "Traceback" not in err


# ------------------------------------------------------------------- big inputs refused


def test_a_huge_workspace_is_refused_at_the_workspace_with_the_lattice_size() -> None:
    with pytest.raises(ScenarioError) as info:
        dsl.parse("workspace 1000000 x 1000000\nrobot a (0,0) -> (40,0)\n", file="big.rmv")
    d = info.value.diagnostics[0]
    assert (d.file, d.line, d.column) == ("big.rmv", 1, 11)
    assert "2.5e+09 nodes" in d.message and "raise `grid`" in (d.hint or "")


def test_the_lattice_limit_follows_grid_and_planner_and_can_be_raised(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    dsl.parse("workspace 1000000 x 1000000\ngrid 1000\nrobot a (0,0) -> (40,0)\n")
    dsl.parse("workspace 1000000 x 1000000\nplanner paper\nrobot a (0,0) -> (40,0)\n")
    s = dsl.parse("workspace 1000000 x 1000000\nrobot a (0,0) -> (40,0)\n", check=False)
    assert validate.resource_problems(s, planner="paper") == []
    monkeypatch.setenv("ROBOMOVE_MAX_LATTICE_NODES", "3e9")
    monkeypatch.setenv("ROBOMOVE_MAX_DISTANCE_ENTRIES", "3e9")
    assert validate.resource_problems(s) == []


def test_distance_tables_beyond_the_limit_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROBOMOVE_MAX_DISTANCE_ENTRIES", "1000")
    robots = "".join(f"robot r{i} ({i * 20},0) -> ({i * 20},20)\n" for i in range(3))
    with pytest.raises(ScenarioError, match=r"3 robots x 4e\+02 lattice nodes"):
        dsl.parse("workspace 400 x 400\n" + robots)


def test_a_speed_too_slow_to_cross_the_workspace_in_time_is_refused() -> None:
    with pytest.raises(ScenarioError) as info:
        dsl.parse("workspace 400 x 400\nrobot a (0,0) -> (40,0) speed 0.0000001\n")
    d = info.value.diagnostics[0]
    assert d.line == 2 and "time limit" in d.message


def test_run_refuses_a_huge_workspace_with_exit_2_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "big.rmv"
    path.write_text("workspace 1000000 x 1000000\nrobot a (0,0) -> (40,0)\n")
    code, _, err = _run(capsys, ["run", str(path)])
    assert code == 2 and "big.rmv:1:11: error: the lattice would have 2.5e+09 nodes" in err


def test_a_big_file_beyond_the_limits_is_refused_before_its_statements_are_parsed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("ROBOMOVE_MAX_DISTANCE_ENTRIES", "1e9")
    robots = "".join(
        f"robot r{i} ({(i % 320) * 20},{(i // 320) * 20}) -> (0,0)\n" for i in range(20_000)
    )
    # a syntax error far down: the full parse would report it; the early check comes first
    text = "workspace 6400 x 6400\n" + robots + "robot oops (0,0\n"
    with pytest.raises(ScenarioError) as info:
        dsl.parse(text, file="many.rmv")
    d = info.value.diagnostics[0]
    assert (d.line, d.column) == (1, 11)
    assert "20001 robots x 1e+05 lattice nodes" in d.message


def test_a_huge_movingai_map_header_is_refused_before_the_rows_are_read(tmp_path: Path) -> None:
    from robomove.benchmark.movingai import read_map
    from robomove.errors import InputFormatError

    path = tmp_path / "huge.map"
    path.write_text("type octile\nheight 100000000\nwidth 100000000\nmap\n....\n")
    with pytest.raises(InputFormatError, match="the map has 1e\\+16 cells"):
        read_map(path)


def test_a_scenario_built_in_code_with_a_control_character_in_its_title_is_invalid() -> None:
    from robomove import fmt
    from robomove.model import Scenario

    s = Scenario(workspace=((0.0, 0.0), (9.0, 0.0), (0.0, 9.0)), title="a\x1b[2J")
    assert [d.message for d in validate.check(s)] == ["the title holds a control character"]
    with pytest.raises(ValueError, match="control character"):
        fmt.format_scenario(s)


def test_priorities_at_the_limits_plan_without_overflow(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "p.rmv"
    path.write_text(
        "workspace 200 x 200\n"
        "robot a (0,0) -> (100,0) priority 1000000000\n"
        "robot b (100,0) -> (0,0) priority -1000000000\n"
        "robot c (0,100) -> (100,100) priority 1000000000\n"
    )
    code, out, err = _run(capsys, ["run", str(path), "--planner", "prioritized"])
    assert code == 0 and "verified" in out and "Traceback" not in err
