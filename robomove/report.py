"""A report of one run: the animation, a summary picture and a markdown page.

``write_report(record, folder)`` writes ``run.gif`` (robomove.render.gif), ``summary.png``
(the final frame: every trail, start, goal and the result box) and ``report.md`` (title,
results table, quality figures, planner figures, the checker's verdict, links to both
pictures). Each file is written atomically. A `RunRecord` carries what a run produced; the
command line fills it from the simulator, the checker and the results.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from PIL import Image

from robomove.errors import RobomoveError
from robomove.fileio import atomic_path, atomic_write_text
from robomove.model import Scenario
from robomove.render.gif import SUFFIXES, GifInfo, Progress, write_animation
from robomove.render.raster import Rasterizer, to_rgb
from robomove.render.summary import Arrival, RunSummary
from robomove.results import Results, compute_results
from robomove.trajectory import Trajectory
from robomove.verify import Violation


@dataclass
class RunRecord:
    """One run as the views need it.

    `results` is a robomove.results object (or None: `run_results` computes them from the
    trajectory); `violations` the checker's findings; `checked` False when no checker ran.
    """

    scenario: Scenario
    trajectory: Trajectory
    planner: str = ""
    status: str = ""
    plan_seconds: float | None = None
    stats: Mapping[str, float | int | str] = field(default_factory=dict)
    results: Any = None
    violations: Sequence[Violation] = ()
    checked: bool = True
    messages: Sequence[str] = ()

    @property
    def title(self) -> str:
        return self.scenario.title or Path(self.scenario.source).stem or "robomove run"

    @property
    def verified(self) -> bool:
        return self.checked and not self.violations

    def verdict(self) -> str:
        """The checker's verdict in a few words."""
        if not self.checked:
            return "not checked"
        if not self.violations:
            return "verified: no violations"
        return f"{len(self.violations)} violation(s)"

    def arrivals(self) -> list[Arrival]:
        return list(RunSummary(self.scenario, self.trajectory, run_results(self)).arrivals)


def run_results(record: RunRecord) -> Results:
    """The record's results; computed from its trajectory and violations when it has none."""
    if isinstance(record.results, Results):
        return record.results
    return compute_results(
        record.scenario,
        record.trajectory,
        violations=list(record.violations),
        status=record.status or None,
        planner=record.planner or None,
        plan_seconds=record.plan_seconds,
    )


@dataclass(frozen=True)
class RobotRow:
    """One line of the results table, whatever produced the results."""

    name: str
    priority: int
    entered: float | None
    arrived: float | None
    distance: float | None
    waiting: float | None
    status: str


def _num(value: Any) -> float | None:
    return None if value is None else float(value)


def robot_rows(record: RunRecord) -> list[RobotRow]:
    """The results table's rows: from `record.results` when given, else from the trajectory."""
    if record.results is not None:
        rows = getattr(record.results, "robots", record.results)
        return [
            RobotRow(
                str(r.name),
                int(getattr(r, "priority", 0)),
                _num(getattr(r, "entered", None)),
                _num(getattr(r, "arrived", None)),
                _num(getattr(r, "distance", None)),
                _num(getattr(r, "waiting", None)),
                str(getattr(r, "status", "")),
            )
            for r in rows
        ]
    out = []
    for a in record.arrivals():
        track = record.trajectory.tracks.get(a.name)
        entered = track.entered if track is not None else None
        distance = None
        if track is not None and len(track.times) > 1:
            steps = track.xy[1:] - track.xy[:-1]
            distance = float(math.fsum(math.hypot(float(dx), float(dy)) for dx, dy in steps))
        if a.arrived is not None:
            status = "arrived"
        elif track is None or entered is None:
            status = "never_entered"
        elif track.left is not None:
            status = "removed"
        else:
            status = "not_arrived"
        out.append(RobotRow(a.name, a.priority, entered, a.arrived, distance, None, status))
    return out


def quality(record: RunRecord) -> dict[str, float | None]:
    """Makespan and sum of arrival times (None when no robot arrived)."""
    res = record.results
    if res is not None and hasattr(res, "makespan"):
        return {
            "makespan": _num(getattr(res, "makespan", None)),
            "sum_of_arrival_times": _num(getattr(res, "sum_of_arrival_times", None)),
        }
    times = [a.arrived for a in record.arrivals() if a.arrived is not None]
    return {
        "makespan": max(times) if times else None,
        "sum_of_arrival_times": math.fsum(times) if times else None,
    }


def _cell(value: float | None, unit: str = "") -> str:
    return "" if value is None else f"{value:.1f}{unit}"


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(record: RunRecord, *, gif_name: str = "run.gif", png_name: str = "summary.png") -> str:
    """The report page as markdown text."""
    lines = [f"# {_md_escape(record.title)}", ""]
    facts = [f"scenario: `{record.scenario.source}`"]
    if record.planner:
        facts.append(f"planner: `{record.planner}`")
    if record.status:
        facts.append(f"status: **{record.status}**")
    lines += ["; ".join(facts), "", f"![animation of the run]({gif_name})", ""]
    lines += ["## Results", ""]
    lines += [
        "| robot | priority | entered (s) | arrived (s) | distance (px) | waiting (s) | status |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in robot_rows(record):
        lines.append(
            f"| {_md_escape(r.name)} | {r.priority} | {_cell(r.entered)} | {_cell(r.arrived)} "
            f"| {_cell(r.distance)} | {_cell(r.waiting)} | {r.status.replace('_', ' ')} |"
        )
    q = quality(record)
    lines += ["", "## Quality", ""]
    lines.append(f"- makespan: {_cell(q['makespan'], ' s') or 'no robot arrived'}")
    lines.append(f"- sum of arrival times: {_cell(q['sum_of_arrival_times'], ' s') or '-'}")
    if record.plan_seconds is not None:
        lines.append(f"- planning time: {record.plan_seconds:.3f} s")
    lines.append(f"- simulated time: {record.trajectory.end_time:.1f} s")
    if record.stats:
        lines += ["", "## Planner figures", ""]
        lines += [f"- {_md_escape(str(k))}: {v}" for k, v in sorted(record.stats.items())]
    lines += ["", "## Checker", "", f"**{record.verdict()}**", ""]
    if record.violations:
        lines += [
            "| kind | robots / walls | first time (s) | where |",
            "| --- | --- | ---: | --- |",
        ]
        for v in record.violations:
            where = getattr(v, "where", None)
            at = "" if where is None else f"({float(where[0]):.1f}, {float(where[1]):.1f})"
            lines.append(f"| {v.kind} | {', '.join(v.subjects)} | {v.time:.2f} | {at} |")
        lines.append("")
    if record.messages:
        lines += ["## Notes", ""] + [f"- {_md_escape(m)}" for m in record.messages] + [""]
    lines += ["## Final picture", "", f"![every trail, start, goal and the result box]({png_name})"]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class ReportFiles:
    """Where `write_report` put its three files."""

    gif: Path
    png: Path
    markdown: Path
    gif_info: GifInfo


def write_summary_png(
    record: RunRecord, path: str | os.PathLike[str], *, scale: float | None = None
) -> None:
    """The final frame (every trail, start, goal and the result box) as a PNG, atomically."""
    raster = Rasterizer(record.scenario, record.trajectory, run_results(record), scale=scale)
    image = Image.fromarray(to_rgb(raster.summary()), "RGB")
    with atomic_path(path, suffix=".png") as tmp:
        image.save(tmp, format="PNG")


def write_report(
    record: RunRecord,
    folder: str | os.PathLike[str],
    *,
    fps: float = 10.0,
    scale: float | None = None,
    speed: float = 1.0,
    format: str = "gif",
    follow: str | None = None,
    progress: Progress | None = None,
) -> ReportFiles:
    """Write run.gif (run.apng, run.webp: `format`), summary.png and report.md into
    `folder` (created if missing); `progress(done, total)` is called after each frame."""
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise RobomoveError(f"{out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RobomoveError(f"{out}: cannot create the folder: {exc.strerror}") from None
    gif = out / f"run{SUFFIXES.get(format, '.gif')}"
    png, md = out / "summary.png", out / "report.md"
    try:
        info = write_animation(
            record.scenario,
            record.trajectory,
            run_results(record),
            gif,
            format=format,
            fps=fps,
            scale=scale,
            speed=speed,
            follow=follow,
            progress=progress,
        )
        write_summary_png(record, png, scale=scale)
        atomic_write_text(md, markdown(record, gif_name=gif.name, png_name=png.name))
    except OSError as exc:
        raise RobomoveError(f"{out}: cannot write the report: {exc.strerror or exc}") from None
    return ReportFiles(gif, png, md, info)
