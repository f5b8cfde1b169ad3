"""A report of one run: the animation, a summary picture and a markdown page.

``write_report(run, folder)`` writes ``run.gif`` (robomove.render.gif), ``summary.png``
(the final frame: every trail, start, goal and the result box) and ``report.md`` (title,
results table, quality figures, why the run is not solved, the last plan's figures, the
checker's verdict, links to both pictures). Each file is written atomically. The run is a
`robomove.run.Run`; every figure and the robot order come from its results.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from PIL import Image

from robomove.errors import RobomoveError
from robomove.fileio import atomic_path, atomic_write_text
from robomove.lowerbound import BOUND_KEYS
from robomove.render.gif import SUFFIXES, GifInfo, Progress, write_animation
from robomove.render.raster import Rasterizer, to_rgb
from robomove.run import Run


def _cell(value: float | None, unit: str = "") -> str:
    return "" if value is None else f"{value:.1f}{unit}"


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def verdict(run: Run) -> str:
    """The checker's verdict in a few words."""
    if not run.violations:
        return "verified: no violations"
    return f"{len(run.violations)} violation(s)"


def markdown(run: Run, *, gif_name: str = "run.gif", png_name: str = "summary.png") -> str:
    """The report page as markdown text."""
    res = run.results
    lines = [f"# {_md_escape(run.title)}", ""]
    facts = [
        f"scenario: `{res.scenario}`",
        f"planner: `{res.planner}`",
        f"status: **{res.status}**",
        f"seed: {res.seed}",
    ]
    lines += ["; ".join(facts), "", f"![animation of the run]({gif_name})", ""]
    lines += ["## Results", ""]
    lines += [
        "| robot | priority | entered (s) | arrived (s) | distance (px) | waiting (s) | status |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for r in res.robots:
        lines.append(
            f"| {_md_escape(r.name)} | {r.priority} | {_cell(r.entered)} | {_cell(r.arrived)} "
            f"| {_cell(r.distance)} | {_cell(r.waiting)} | {r.status.replace('_', ' ')} |"
        )
    lines += ["", "## Quality", ""]
    lines.append(f"- makespan: {_cell(res.makespan, ' s') or 'no robot arrived'}")
    lines.append(f"- sum of arrival times: {_cell(res.sum_of_arrival_times, ' s') or '-'}")
    if res.geometric_lower_bound is not None:
        lines.append(f"- geometric lower bound: {res.geometric_lower_bound:.1f} s")
    if res.quality is not None:
        lines.append(f"- sum of arrival times / lower bound: {res.quality:.3f}")
    lines.append(f"- waiting, all robots: {math.fsum(r.waiting for r in res.robots):.1f} s")
    if res.plan_seconds is not None:
        lines.append(f"- planning time: {res.plan_seconds:.3f} s over {res.replans} plan(s)")
    lines.append(f"- simulated time: {res.end_time:.1f} s")
    if res.failures:
        lines += ["", "## Why it is not solved", ""]
        lines += [f"- {f.rule}: {_md_escape(f.message)}" for f in res.failures]
    figures = {k: v for k, v in res.stats.items() if k not in BOUND_KEYS}
    if figures:
        at = "" if res.last_plan_at is None else f", made at {res.last_plan_at:g} s"
        lines += ["", f"## Figures of the planner's last plan{at}", ""]
        lines += [f"- {_md_escape(str(k))}: {v}" for k, v in sorted(figures.items())]
    lines += ["", "## Checker", "", f"**{verdict(run)}**", ""]
    if run.violations:
        lines += [
            "| kind | robots / walls | first time (s) | where |",
            "| --- | --- | ---: | --- |",
        ]
        for v in run.violations:
            at = f"({float(v.where[0]):.1f}, {float(v.where[1]):.1f})"
            lines.append(f"| {v.kind} | {', '.join(v.subjects)} | {v.time:.2f} | {at} |")
        lines.append("")
    if res.messages:
        lines += ["## Notes", ""] + [f"- {_md_escape(m)}" for m in res.messages] + [""]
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
    run: Run, path: str | os.PathLike[str], *, scale: float | None = None
) -> None:
    """The final frame (every trail, start, goal and the result box) as a PNG, atomically."""
    raster = Rasterizer(run.scenario, run.trajectory, run.results, scale=scale)
    image = Image.fromarray(to_rgb(raster.summary()), "RGB")
    with atomic_path(path, suffix=".png") as tmp:
        image.save(tmp, format="PNG")


def write_report(
    run: Run,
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
            run.scenario,
            run.trajectory,
            run.results,
            gif,
            format=format,
            fps=fps,
            scale=scale,
            speed=speed,
            follow=follow,
            progress=progress,
        )
        write_summary_png(run, png, scale=scale)
        atomic_write_text(md, markdown(run, gif_name=gif.name, png_name=png.name))
    except OSError as exc:
        raise RobomoveError(f"{out}: cannot write the report: {exc.strerror or exc}") from None
    return ReportFiles(gif, png, md, info)
