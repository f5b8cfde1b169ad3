"""Reports: run.gif, summary.png and report.md of one run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from robomove.errors import RobomoveError
from robomove.model import Event, RemoveRobot, Robot, Scenario
from robomove.render import raster as R
from robomove.report import markdown, verdict, write_report
from robomove.run import Run, judge
from robomove.trajectory import Track, Trajectory

L_SHAPE = ((0.0, 0.0), (300.0, 0.0), (300.0, 100.0), (200.0, 100.0), (200.0, 200.0), (0.0, 200.0))


def _frames(im: object) -> int:
    """Number of frames of an opened (animated) image."""
    n: int = getattr(im, "n_frames", 1)
    return n


def make_record(*, clash: bool = False, **kw: object) -> Run:
    sc = Scenario(
        workspace=L_SHAPE,
        robots=(
            Robot("0", (20.0, 20.0), (260.0, 20.0), priority=1),
            Robot("1", (20.0, 160.0), (20.0, 60.0)),
            Robot("2", (100.0, 160.0), (160.0, 160.0)),
        ),
        events=(Event(4.0, RemoveRobot("2")),),
        title="Report test",
        source="scenarios/report-test.rmv",
    )
    tr = Trajectory(end_time=12.0)
    tr.tracks["0"] = Track("0", [0.0, 12.0], [[20.0, 20.0], [260.0, 20.0]])
    tr.tracks["1"] = Track("1", [0.0, 2.0, 7.0], [[20.0, 160.0], [20.0, 160.0], [20.0, 60.0]])
    tr.tracks["2"] = Track("2", [0.0, 3.0], [[100.0, 160.0], [130.0, 160.0]], left=4.0)
    if clash:  # 2 drives into 1, which waits until 4 s: they overlap from 3 s
        tr.tracks["1"] = Track("1", [0, 4, 9], [[20.0, 160.0], [20.0, 160.0], [20.0, 60.0]])
        tr.tracks["2"] = Track("2", [0.0, 3.5], [[100.0, 160.0], [30.0, 160.0]], left=4.0)
    args: dict[str, object] = {"planner": "hybrid", "plan_seconds": 0.125, "replans": 1}
    args.update(kw)
    return judge(sc, tr, **args)  # type: ignore[arg-type]


def test_rows_and_quality_come_from_the_runs_results() -> None:
    rec = make_record()
    rows = {r.name: r for r in rec.results.robots}
    assert [r.name for r in rec.results.robots] == ["0", "1", "2"]  # declaration order
    assert rows["0"].arrived == 12.0 and rows["0"].status == "arrived"
    assert rows["0"].distance == pytest.approx(240.0)
    assert rows["1"].arrived == 7.0 and rows["1"].distance == pytest.approx(100.0)
    assert rows["1"].waiting == 2.0
    assert rows["2"].arrived is None and rows["2"].status == "removed"
    assert (rec.results.makespan, rec.results.sum_of_arrival_times) == (12.0, 19.0)
    assert "| 1 | 0 | 0.0 | 7.0 | 100.0 | 2.0 | arrived |" in markdown(rec)


def test_markdown_content() -> None:
    rec = make_record(clash=True, stats={"sum_of_costs": 41}, last_plan_at=0.0)
    md = markdown(rec)
    assert md.startswith("# Report test\n")
    assert "planner: `hybrid`" in md and "status: **collided**" in md
    assert "| robot | priority | entered (s) | arrived (s) |" in md
    assert "| 2 | 0 | 0.0 |  | 70.0 | 0.5 | removed |" in md
    assert "- makespan: 12.0 s" in md
    assert "- waiting, all robots: 4.5 s" in md  # 1 waits 4 s, 2 half a second
    assert "- planning time: 0.125 s over 1 plan(s)" in md
    # the planner's figures are said to be the last plan's, not the run's
    assert "## Figures of the planner's last plan, made at 0 s" in md
    assert "- sum_of_costs: 41" in md
    assert "## Why it is not solved\n\n- robot-robot: robots 1 and 2 overlap\n" in md
    assert "**1 violation(s)**" in md
    assert "| robot-robot | 1, 2 | 3.00 |" in md
    assert "![animation of the run](run.gif)" in md
    assert "(summary.png)" in md
    assert "**verified: no violations**" in markdown(make_record())
    assert "status: **solved**" in markdown(make_record())
    assert "Why it is not solved" not in markdown(make_record())


def test_write_report_writes_three_files(tmp_path: Path) -> None:
    rec = make_record()
    files = write_report(rec, tmp_path / "out" / "deep", fps=10)
    assert files.gif.is_file() and files.png.is_file() and files.markdown.is_file()
    with Image.open(files.gif) as im:
        assert _frames(im) == files.gif_info.frames > 10
    raster = R.Rasterizer(rec.scenario, rec.trajectory, rec.results, scale=1.0)
    with Image.open(files.png) as im:
        assert im.format == "PNG"
        picture = np.asarray(im.convert("RGB"))
    # The summary is the final frame: every trail, start, goal and the full result box.
    assert np.array_equal(picture, R.to_rgb(raster.summary()))
    assert raster.box_lines(rec.trajectory.end_time)[1:] == ["1 0  7.0", "0 1 12.0"]
    assert files.markdown.read_text().startswith("# Report test")


def test_report_folder_that_is_a_file(tmp_path: Path) -> None:
    target = tmp_path / "taken"
    target.write_text("x")
    with pytest.raises(RobomoveError, match="not a folder"):
        write_report(make_record(), target)


def test_verdict_words() -> None:
    assert verdict(make_record()) == "verified: no violations"
    assert verdict(make_record(clash=True)) == "1 violation(s)"
