"""The wheel carries the grammar and the bundled scenarios (a non-editable install must parse)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_ships_grammar_and_scenarios(tmp_path: Path) -> None:
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--quiet",
            "--no-deps",
            "-w",
            str(tmp_path),
            str(ROOT),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("robomove-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "robomove/grammar/robomove.lark" in names
    assert "robomove/scenarios/paper.rmv" in names
    grammar = zipfile.ZipFile(wheel).read("robomove/grammar/robomove.lark").decode()
    assert grammar == (ROOT / "grammar" / "robomove.lark").read_text()
