"""`robomove check` and `robomove fmt`: output, exit codes, standard input."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest

from robomove import resources
from robomove.cli import main

VALID = "workspace 640 x 480\nwall w (300,0) -> (300,40)\nrobot 0 (0,0) -> (20,0)\n"
UNFORMATTED = "workspace 640x480\nrobot 0 (0,0)->(20,0)  # keep me\n"
INVALID = "workspace 640 x 480\nrobot 0 (0,0) -> (20,0) prority 2\n"
SEMANTIC = "workspace 640 x 480\nrobot a (0,0) -> (900,0)\nrobot a (40,0) -> (60,0)\n"


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def set_stdin(monkeypatch: pytest.MonkeyPatch, data: bytes) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))


# ------------------------------------------------------------------------------ check


def test_check_valid_file_prints_a_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = write(tmp_path, "a.rmv", VALID)
    code, out, err = run(["check", f], capsys)
    assert code == 0 and err == ""
    assert out == f"{f}: ok: 1 robot, 1 wall, 0 events\n"


def test_check_summary_counts_added_things(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(["check", str(resources.scenario_path("tour.rmv"))], capsys)
    assert code == 0
    assert out.endswith(": ok: 4 robots (1 added later), 4 walls, 2 blocks, 6 events\n")


def test_check_every_bundled_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    paths = [str(p) for p in resources.bundled_scenarios()]
    code, out, _ = run(["check", *paths], capsys)
    assert code == 0 and out.count(": ok: ") == len(paths)


def test_check_points_at_the_typo(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "bad.rmv", INVALID)
    code, out, err = run(["check", f], capsys)
    assert code == 1 and out == ""
    assert err.splitlines() == [
        f"{f}:2:25: error: unknown word 'prority'",
        "  robot 0 (0,0) -> (20,0) prority 2",
        "                          ^^^^^^^",
        "  hint: did you mean 'priority'?",
    ]


def test_check_reports_all_semantic_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = write(tmp_path, "sem.rmv", SEMANTIC)
    code, _, err = run(["check", f], capsys)
    assert code == 1
    assert f"{f}:2:18: error: the goal square" in err
    assert f"{f}:3:7: error: the robot name 'a' is already used (line 2)" in err
    assert err.rstrip().endswith("2 errors")


def test_check_several_files_goes_on_after_a_bad_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad, good = write(tmp_path, "bad.rmv", INVALID), write(tmp_path, "good.rmv", VALID)
    code, out, err = run(["check", bad, good], capsys)
    assert code == 1 and f"{good}: ok:" in out and f"{bad}:2:25" in err


def test_check_standard_input(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    set_stdin(monkeypatch, VALID.encode())
    code, out, _ = run(["check", "-"], capsys)
    assert code == 0 and out.startswith("<stdin>: ok: 1 robot")


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "the scenario is empty"),
        (b"\x00\x01\x02binary", "binary"),
        (b"workspace 640 x 480\n\xff\xfe", "not UTF-8"),
    ],
)
def test_check_empty_binary_and_undecodable_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: bytes, message: str
) -> None:
    p = tmp_path / "odd.rmv"
    p.write_bytes(data)
    code, _, err = run(["check", str(p)], capsys)
    assert code == 1 and message in err and "Traceback" not in err


def test_check_missing_file_is_bad_usage(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run(["check", str(tmp_path / "nope.rmv")], capsys)
    assert code == 2 and "no such file" in err
    code, _, err = run(["check", str(tmp_path)], capsys)
    assert code == 2 and "is a folder" in err


def test_check_without_files_is_bad_usage(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["check"])
    assert info.value.code == 2


def test_stdin_twice_is_bad_usage(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["check", "-", "-"], capsys)
    assert code == 2 and "only once" in err


# -------------------------------------------------------------------------------- fmt


def test_fmt_prints_the_canonical_form(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "u.rmv", UNFORMATTED)
    code, out, _ = run(["fmt", f], capsys)
    assert code == 0
    assert out == "workspace 640 x 480\nrobot 0 (0,0) -> (20,0)  # keep me\n"
    assert Path(f).read_text() == UNFORMATTED  # printing does not touch the file


def test_fmt_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good, messy = write(tmp_path, "g.rmv", VALID), write(tmp_path, "m.rmv", UNFORMATTED)
    code, out, err = run(["fmt", "--check", good], capsys)
    assert (code, out, err) == (0, "", "")
    code, out, err = run(["fmt", "--check", good, messy], capsys)
    assert code == 1 and out == ""
    assert f"would reformat {messy}" in err and "1 file would be reformatted" in err


def test_fmt_write_rewrites_then_check_passes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = write(tmp_path, "m.rmv", UNFORMATTED)
    code, _, err = run(["fmt", "--write", f], capsys)
    assert code == 0 and f"reformatted {f}" in err
    assert Path(f).read_text() == "workspace 640 x 480\nrobot 0 (0,0) -> (20,0)  # keep me\n"
    assert [p.name for p in tmp_path.iterdir()] == ["m.rmv"]  # no temporary file left behind
    code, _, err = run(["fmt", "--write", f], capsys)
    assert code == 0 and err == ""  # already formatted: nothing rewritten
    assert run(["fmt", "--check", f], capsys)[0] == 0


def test_fmt_syntax_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = write(tmp_path, "bad.rmv", INVALID)
    code, out, err = run(["fmt", "--write", f], capsys)
    assert code == 1 and out == "" and f"{f}:2:25: error" in err
    assert Path(f).read_text() == INVALID


def test_fmt_standard_input(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    set_stdin(monkeypatch, UNFORMATTED.encode())
    code, out, _ = run(["fmt", "-"], capsys)
    assert code == 0 and out.startswith("workspace 640 x 480\n")
    set_stdin(monkeypatch, UNFORMATTED.encode())
    code, _, err = run(["fmt", "--check", "-"], capsys)
    assert code == 1 and "would reformat <stdin>" in err


def test_fmt_bad_usage(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run(["fmt", "--write", "-"], capsys)
    assert code == 2 and "standard input" in err
    code, _, _ = run(["fmt", str(tmp_path / "missing.rmv")], capsys)
    assert code == 2
    with pytest.raises(SystemExit) as info:
        main(["fmt", "--check", "--write", "x.rmv"])
    assert info.value.code == 2


@pytest.mark.slow
def test_the_installed_command_never_shows_a_traceback(tmp_path: Path) -> None:
    f = write(tmp_path, "bad.rmv", "workspace 640 x 480\nrobot 0 (0,0 -> (20,0)\n")
    proc = subprocess.run(
        [sys.executable, "-m", "robomove", "check", f], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 1
    assert "missing ')'" in proc.stderr and "Traceback" not in proc.stderr
