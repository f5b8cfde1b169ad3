"""Terminal playback: half-block canvas, side panel and the playback state.

Everything here is a pure function of (scenario, trajectory, playback state, size): it builds
rich renderables and never reads the keyboard or writes to the terminal (robomove.cli.view
does that). `HalfBlockCanvas` shows a palette-index frame with two pixels per character
cell: the upper-half block "▀" with the upper pixel as foreground colour and the lower one
as background. `TerminalView.screen(...)` lays the canvas and the panel (clock, planner,
checker verdict, results table filling in as robots arrive, keys) side by side.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rich.console import Console, ConsoleOptions, RenderResult
from rich.measure import Measurement
from rich.segment import Segment
from rich.style import Style
from rich.table import Table
from rich.text import Text

from robomove.model import Scenario
from robomove.render.raster import (
    PALETTE,
    SOLID,
    Frame,
    Rasterizer,
    ViolationLike,
    fit_scale,
    robot_ink,
)
from robomove.trajectory import Trajectory

UPPER_HALF = "▀"
PANEL_WIDTH = 36
SPEEDS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*rgb)


class HalfBlockCanvas:
    """A rich renderable showing a palette-index frame, two pixel rows per text line.

    Runs of equal colour pairs become one segment, and styles are cached per colour pair,
    so a frame costs a few hundred segments rather than one per cell.
    """

    # Styles per (upper, lower, colour system): rich caches a style's escape codes for the
    # first colour system it is rendered with, so one style must not serve two systems.
    _styles: dict[tuple[int, int, str | None], Style] = {}  # noqa: RUF012 - shared cache

    def __init__(self, pixels: Frame, palette: Sequence[tuple[int, int, int]] = PALETTE) -> None:
        if pixels.shape[0] % 2:
            pixels = np.vstack([pixels, pixels[-1:]])
        self.pixels = pixels
        self.palette = palette

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        """Height in text lines."""
        return int(self.pixels.shape[0]) // 2

    def _style(self, top: int, bottom: int, system: str | None) -> Style:
        if self.palette is not PALETTE:
            return Style(color=_hex(self.palette[top]), bgcolor=_hex(self.palette[bottom]))
        key = (top, bottom, system)
        style = self._styles.get(key)
        if style is None:
            style = Style(color=_hex(PALETTE[top]), bgcolor=_hex(PALETTE[bottom]))
            self._styles[key] = style
        return style

    def lines(self, color_system: str | None = "truecolor") -> list[list[Segment]]:
        """The canvas as rich segment lines (no newlines), for a console of that system."""
        px = self.pixels.astype(np.uint16)
        keys = px[0::2] * 256 + px[1::2]
        out: list[list[Segment]] = []
        for row in keys:
            cuts = np.flatnonzero(np.diff(row)) + 1
            bounds = [0, *cuts.tolist(), len(row)]
            line: list[Segment] = []
            for a, b in itertools.pairwise(bounds):
                k = int(row[a])
                top, bottom = k >> 8, k & 0xFF
                if top == bottom:
                    line.append(Segment(" " * (b - a), self._style(bottom, bottom, color_system)))
                else:
                    style = self._style(top, bottom, color_system)
                    line.append(Segment(UPPER_HALF * (b - a), style))
            out.append(line)
        return out

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        new_line = Segment.line()
        for line in self.lines(console.color_system):
            yield from line
            yield new_line

    def __rich_measure__(self, console: Console, options: ConsoleOptions) -> Measurement:
        return Measurement(self.width, self.width)


@dataclass
class Playback:
    """Where a playback stands: the simulated time, the speed, paused or not.

    `advance(real_seconds)` moves the clock; `handle_key(key)` applies one key press and
    returns False for quit. A step (".") moves a quarter second of simulated time times the
    speed, and only while paused.
    """

    end_time: float
    time: float = 0.0
    speed: float = 1.0
    paused: bool = False
    history: list[str] = field(default_factory=list)

    @property
    def finished(self) -> bool:
        return self.time >= self.end_time

    def advance(self, real_seconds: float) -> None:
        if not self.paused and real_seconds > 0:
            self.time = min(self.end_time, self.time + real_seconds * self.speed)

    def step(self) -> None:
        if self.paused:
            self.time = min(self.end_time, self.time + 0.25 * self.speed)

    def faster(self) -> None:
        bigger = [s for s in SPEEDS if s > self.speed + 1e-9]
        self.speed = bigger[0] if bigger else self.speed

    def slower(self) -> None:
        smaller = [s for s in SPEEDS if s < self.speed - 1e-9]
        self.speed = smaller[-1] if smaller else self.speed

    def restart(self) -> None:
        self.time = 0.0

    def handle_key(self, key: str) -> bool:
        """Apply one key: space, ".", "+", "-", "r"; False when the key means quit ("q")."""
        self.history.append(key)
        if key in ("q", "Q"):
            return False
        if key == " ":
            self.paused = not self.paused
        elif key == ".":
            self.step()
        elif key in ("+", "="):
            self.faster()
        elif key in ("-", "_"):
            self.slower()
        elif key in ("r", "R"):
            self.restart()
        return True


def _fmt_time(t: float | None) -> str:
    return "" if t is None else f"{t:.1f}"


@dataclass(frozen=True)
class RunInfo:
    """What the panel says about the run besides the picture."""

    planner: str = ""
    plan_seconds: float | None = None
    status: str = ""
    title: str = ""


class TerminalView:
    """Builds the screen of a playback at any terminal size.

    The rasterizer is rebuilt only when the canvas size changes (a resized terminal).
    """

    def __init__(
        self,
        scenario: Scenario,
        trajectory: Trajectory,
        *,
        results: Any = None,
        violations: Iterable[ViolationLike] = (),
        info: RunInfo | None = None,
        trails: bool = True,
    ) -> None:
        self.scenario = scenario
        self.trajectory = trajectory
        self.results = results
        self.violations = tuple(violations)
        self.info = info or RunInfo()
        self.trails = trails
        self._raster: Rasterizer | None = None
        self._raster_size: tuple[int, int] = (0, 0)

    def raster_for(self, columns: int, lines: int) -> Rasterizer:
        """The rasterizer whose frames fit `columns` x `lines` text cells."""
        size = (max(columns, 8), max(lines, 4))
        if self._raster is None or size != self._raster_size:
            scale = fit_scale(self.scenario, size[0], 2 * size[1])
            self._raster = Rasterizer(
                self.scenario,
                self.trajectory,
                scale=scale,
                results=self.results,
                violations=self.violations,
                show_clock=False,
                show_box=False,
                trails=self.trails,
            )
            self._raster_size = size
        return self._raster

    def canvas(self, t: float, columns: int, lines: int) -> HalfBlockCanvas:
        return HalfBlockCanvas(self.raster_for(columns, lines).frame(t))

    def panel(self, playback: Playback, raster: Rasterizer) -> Table:
        """The side panel: title, clock, planner, verdict, results so far, keys."""
        t = playback.time
        grid = Table.grid(padding=(0, 1))
        grid.add_column(no_wrap=True)
        title = self.info.title or self.scenario.title or self.scenario.source
        grid.add_row(Text(title, style="bold"))
        state = "finished" if playback.finished else ("paused" if playback.paused else "playing")
        grid.add_row(
            Text.assemble(
                ("t = ", "dim"),
                (f"{t:6.1f} s", "bold"),
                (f" / {self.trajectory.end_time:.1f} s", "dim"),
            )
        )
        grid.add_row(
            Text.assemble(
                (state, "yellow" if playback.paused else "green"),
                (f"  speed x{playback.speed:g}", ""),
            )
        )
        if self.info.planner:
            secs = "" if self.info.plan_seconds is None else f" ({self.info.plan_seconds:.2f} s)"
            status = f", {self.info.status}" if self.info.status else ""
            grid.add_row(Text(f"planner: {self.info.planner}{secs}{status}"))
        if self.violations:
            grid.add_row(Text(f"checker: {len(self.violations)} violation(s)", style="bold red"))
            for v in self.violations[:3]:
                grid.add_row(
                    Text(f"  {v.kind} {', '.join(v.subjects)} at {v.time:.1f} s", style="red")
                )
        else:
            grid.add_row(Text("checker: verified", style="green"))
        table = Table(
            "robot", "pri", "arrived", box=None, pad_edge=False, header_style="bold", expand=False
        )
        arrived_now = 0
        for i, a in enumerate(raster.arrivals):
            done = a.arrived is not None and a.arrived <= t
            arrived_now += done
            colour = _hex(PALETTE[robot_ink(i, SOLID)])
            table.add_row(
                Text(a.name, style=f"bold {colour}"),
                str(a.priority),
                _fmt_time(a.arrived) if done else Text("-", style="dim"),
            )
        grid.add_row(Text(f"arrived {arrived_now} of {len(raster.arrivals)}", style="dim"))
        grid.add_row(table)
        grid.add_row(Text("space pause  . step  +/- speed", style="dim"))
        grid.add_row(Text("r restart  q quit", style="dim"))
        return grid

    def screen(self, playback: Playback, width: int, height: int) -> Screen:
        """The whole screen for a terminal of `width` x `height` cells."""
        panel_w = min(PANEL_WIDTH, max(0, width // 3))
        columns = max(8, width - panel_w - 1)
        raster = self.raster_for(columns, max(4, height))
        canvas = HalfBlockCanvas(raster.frame(playback.time))
        return Screen(canvas, self.panel(playback, raster), panel_w, height)


class Screen:
    """Canvas on the left, panel on the right, cut to `height` lines."""

    def __init__(self, canvas: HalfBlockCanvas, panel: Table, panel_width: int, height: int):
        self.canvas = canvas
        self.panel = panel
        self.panel_width = panel_width
        self.height = height

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        left = self.canvas.lines(console.color_system)
        right: list[list[Segment]] = []
        if self.panel_width > 0:
            right = console.render_lines(
                self.panel, options.update(width=self.panel_width, height=None), pad=True
            )
        n = min(self.height, max(len(left), len(right)))
        blank_left = [Segment(" " * self.canvas.width)]
        blank_right = [Segment(" " * self.panel_width)]
        new_line = Segment.line()
        for i in range(n):
            yield from left[i] if i < len(left) else blank_left
            if self.panel_width > 0:
                yield Segment(" ")
                yield from right[i] if i < len(right) else blank_right
            yield new_line
