"""`robomove bench` shows the progress of its runs on a terminal, and nothing when standard
error is not one; the runs tell their phases through small files."""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import pytest
from rich.console import Console
from test_bench import write_instance

from robomove.benchmark.isolated import run_spec
from robomove.benchmark.progress_file import ProgressFile, read_progress
from robomove.benchmark.records import Measurement
from robomove.benchmark.sweep import make_specs
from robomove.cli import main
from robomove.cli.progress import BenchDisplay
from robomove.progress import ProgressEvent


def test_a_progress_file_keeps_the_latest_phase_and_the_time_left(tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    assert read_progress(path) is None
    sink = ProgressFile(path, every=3600.0)
    sink(ProgressEvent("planning", deadline=time.monotonic() + 5.0))
    sink(ProgressEvent("refining", best=120, lower_bound=100, deadline=time.monotonic() + 2.0))
    sink(ProgressEvent("refining", best=110, lower_bound=100))  # within `every`: not written
    seen = read_progress(path)
    assert seen is not None and (seen.phase, seen.best, seen.lower_bound) == ("refining", 120, 100)
    left = seen.seconds_left(time.time())
    assert left is not None and 0.0 < left <= 2.0
    sink(ProgressEvent("checking"))  # a new phase is written at once
    again = read_progress(path)
    assert again is not None and again.phase == "checking"


def test_an_unreadable_progress_file_reads_as_none(tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    path.write_text("{not json", encoding="utf-8")
    assert read_progress(path) is None
    path.write_text(json.dumps({"best": 3}), encoding="utf-8")
    assert read_progress(path) is None


def test_a_benchmark_run_tells_its_phases_to_its_progress_file(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path, agents=4)
    [spec] = make_specs([m], agents=[4], planners=["hybrid"], time_limit=5)
    display = BenchDisplay([spec], tmp_path, Console(file=io.StringIO()))
    [spec] = display.specs
    record = run_spec(spec)
    assert record.status == "solved"
    assert spec.progress_path is not None
    seen = read_progress(spec.progress_path)
    assert seen is not None and seen.phase == "checking"


def test_the_display_shows_runs_in_progress_and_the_finished_ones(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path)
    specs = make_specs([m], agents=[2, 4, 6], planners=["hybrid"], time_limit=10)
    out = io.StringIO()
    console = Console(file=out, width=200, force_terminal=False)
    display = BenchDisplay(specs, tmp_path, console)
    running = display.specs[1]
    assert running.progress_path is not None
    ProgressFile(running.progress_path)(
        ProgressEvent("refining", best=57, lower_bound=50, deadline=time.monotonic() + 3.0)
    )
    finished = Measurement.for_spec(specs[0], "solved")
    finished.seconds, finished.soc_over_lb = 0.5, 1.04
    display.done(finished)
    console.print(display)
    shown = out.getvalue().splitlines()
    assert shown[0] == "1/3 empty-8-8-random-1 x2 hybrid: solved in 0.5 s, SoC/LB 1.040"
    assert shown[1] == "bench: 1 of 3 runs done · 0 s"
    assert shown[2].startswith(
        "  2/3 empty-8-8-random-1 x4 hybrid · refining · best sum of costs 57 (lower bound 50)"
        " · at most "
    )
    assert len(shown) == 3  # run 3 has not started: no line


@pytest.mark.slow
def test_bench_shows_nothing_but_its_summary_when_stderr_is_no_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    m, _ = write_instance(tmp_path)
    assert main(["bench", str(m), "-p", "hybrid", "-a", "3", "-t", "5", "-w", "1"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "1 of 1 runs solved\n"
    assert "empty-8-8" in captured.out
