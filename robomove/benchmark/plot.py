"""The plot of a sweep: for each map, success rate and median seconds against agent count."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robomove.benchmark.records import Measurement

PLOT_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
)


@dataclass(frozen=True)
class CurvePoint:
    """One point of the plot: at `agents`, the share of runs solved and their median seconds
    to the first complete plan (a refining planner's refinement not counted: the plot shows
    how fast a planner solves) and median sum of costs over the lower bound (final plans)."""

    agents: int
    runs: int
    solved: int
    median_seconds: float | None
    median_soc_over_lb: float | None = None

    @property
    def success_rate(self) -> float:
        return self.solved / self.runs if self.runs else 0.0


def summarize(records: Iterable[Measurement]) -> dict[str, dict[str, list[CurvePoint]]]:
    """``{map: {planner: [CurvePoint by agents]}}``: success rate, medians over solved runs
    (seconds to the first complete plan, see CurvePoint)."""
    groups: dict[tuple[str, str, int], list[Measurement]] = {}
    for r in records:
        groups.setdefault((r.map, r.planner, r.agents), []).append(r)
    out: dict[str, dict[str, list[CurvePoint]]] = {}
    for (m, p, n), runs in sorted(groups.items()):
        ok = [r for r in runs if r.status == "solved"]
        secs = [
            r.first_seconds if r.first_seconds is not None else r.seconds
            for r in ok
            if r.seconds is not None
        ]
        ratios = [r.soc_over_lb for r in ok if r.soc_over_lb is not None]
        point = CurvePoint(
            n,
            len(runs),
            len(ok),
            float(np.median(secs)) if secs else None,
            float(np.median(ratios)) if ratios else None,
        )
        out.setdefault(m, {}).setdefault(p, []).append(point)
    return out


@dataclass(frozen=True)
class _Axes:
    """A plot panel's box in pixels and its data ranges (y on a log scale when `log`)."""

    box: tuple[int, int, int, int]  # x0, y0 (top), x1, y1 (bottom)
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    log: bool = False

    def px(self, n: float) -> float:
        x0, _, x1, _ = self.box
        lo, hi = self.x_range
        return (x0 + x1) / 2 if hi == lo else x0 + (n - lo) / (hi - lo) * (x1 - x0)

    def py(self, v: float) -> float:
        _, y0, _, y1 = self.box
        lo, hi = self.y_range
        if self.log:
            v, lo, hi = math.log10(v), math.log10(lo), math.log10(hi)
        return y1 - (v - lo) / (hi - lo) * (y1 - y0)


def render_plot(records: Iterable[Measurement]) -> Any:
    """A PIL image: for each map, success rate and median seconds against agent count.

    One row per map, one line per planner; seconds on a log scale (only solved runs count).
    """
    from PIL import Image, ImageDraw, ImageFont

    data = summarize(records)
    planners = sorted({p for by_planner in data.values() for p in by_planner})
    color = {p: PLOT_COLORS[i % len(PLOT_COLORS)] for i, p in enumerate(planners)}
    pw, ph, legend_h = 440, 270, 34
    maps = sorted(data)
    img = Image.new("RGB", (2 * pw, legend_h + max(1, len(maps)) * ph), "white")
    draw = ImageDraw.Draw(img)
    font = ImageFont.load_default(size=13)
    small = ImageFont.load_default(size=11)
    x = 12
    for p in planners:
        draw.line([(x, 17), (x + 24, 17)], fill=color[p], width=3)
        draw.text((x + 30, 9), p, fill="black", font=font)
        x += 40 + int(draw.textlength(p, font=font))
    if not maps:
        draw.text((12, legend_h + 10), "no runs", fill="black", font=font)
    for row, m in enumerate(maps):
        by_planner = data[m]
        all_n = sorted({pt.agents for pts in by_planner.values() for pt in pts})
        secs = [pt.median_seconds for pts in by_planner.values() for pt in pts]
        known = [v for v in secs if v]
        s_lo = 10.0 ** math.floor(math.log10(min(known))) if known else 0.01
        s_hi = max(10.0 ** math.ceil(math.log10(max(known))) if known else 10.0, s_lo * 10)
        for col in range(2):
            ox, oy = col * pw, legend_h + row * ph
            box = (ox + 62, oy + 34, ox + pw - 18, oy + ph - 44)
            n_range = (float(all_n[0]), float(all_n[-1]))
            if col == 0:
                title = f"{m}: success rate"
                axes = _Axes(box, n_range, (0.0, 1.0))
                ticks = [(axes.py(v), f"{round(v * 100)}%") for v in (0.0, 0.25, 0.5, 0.75, 1.0)]
            else:
                title = f"{m}: seconds to a first plan (median of solved)"
                axes = _Axes(box, n_range, (s_lo, s_hi), log=True)
                exps = range(round(math.log10(s_lo)), round(math.log10(s_hi)) + 1)
                ticks = [(axes.py(10.0**e), f"{10.0**e:g}") for e in exps]
            x0, y0, x1, y1 = box
            draw.text((x0, oy + 10), title, fill="black", font=font)
            for yy, label in ticks:
                draw.line([(x0, yy), (x1, yy)], fill=(225, 225, 225))
                tw = draw.textlength(label, font=small)
                draw.text((x0 - 6 - tw, yy - 6), label, fill="black", font=small)
            for n in all_n:
                xx = axes.px(n)
                draw.line([(xx, y1), (xx, y1 + 4)], fill="black")
                tw = draw.textlength(str(n), font=small)
                draw.text((xx - tw / 2, y1 + 6), str(n), fill="black", font=small)
            draw.rectangle([x0, y0, x1, y1], outline="black")
            tw = draw.textlength("agents", font=small)
            draw.text(((x0 + x1) / 2 - tw / 2, y1 + 22), "agents", fill="black", font=small)
            for k, p in enumerate(planners):
                # earlier planners are drawn wider, so a line hidden under a later one shows
                width = 2 + 2 * (len(planners) - 1 - k)
                pts = by_planner.get(p, [])
                if col == 0:
                    xy = [(axes.px(pt.agents), axes.py(pt.success_rate)) for pt in pts]
                else:
                    xy = [
                        (axes.px(pt.agents), axes.py(pt.median_seconds))
                        for pt in pts
                        if pt.median_seconds
                    ]
                if len(xy) > 1:
                    draw.line(xy, fill=color[p], width=width, joint="curve")
                r = 1 + width
                for cx, cy in xy:
                    draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=color[p])
    return img


def write_plot(path: str | Path, records: Iterable[Measurement]) -> None:
    """Write `render_plot` as a PNG, atomically."""
    from robomove.fileio import atomic_path

    img = render_plot(records)
    with atomic_path(path, suffix=".png") as tmp:
        img.save(tmp, format="PNG")
