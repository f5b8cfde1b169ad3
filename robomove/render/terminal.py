"""Terminal playback: half-block canvas, side panel and the playback state.

Everything here is a pure function of (scenario, trajectory, playback state, size): it builds
rich renderables and never reads the keyboard or writes to the terminal (robomove.cli.view
does that). `HalfBlockCanvas` shows a palette-index frame with two pixels per character
cell: the upper-half block "▀" with the upper pixel as foreground colour and the lower one
as background. `TerminalView.screen(...)` lays the canvas and the panel (clock, planner,
checker verdict, the robots' standing, keys) side by side. The panel lists every robot when
they fit; otherwise it summarises them the way the result box of the pictures does
(robomove.render.summary): counts, the latest arrivals, the slowest robots. One robot can be
followed: its path and square are highlighted in the canvas and its line in the panel.
Titles and names are rich `Text` objects, never markup, so scenario text shows as written.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from rich.console import Console, ConsoleOptions, Group, RenderResult
from rich.measure import Measurement
from rich.segment import Segment
from rich.style import Style
from rich.text import Text

from robomove.model import Scenario
from robomove.render.raster import (
    DENSE_ROBOTS,
    PALETTE,
    SOLID,
    Frame,
    Rasterizer,
    fit_scale,
    robot_ink,
)
from robomove.render.summary import Arrival, RunSummary, moving_at
from robomove.results import Results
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


class _Lines:
    """The panel's lines as they are added (each a `Text`, cut at the panel's width)."""

    def __init__(self) -> None:
        self.rows: list[Text] = []

    def add_row(self, line: Text) -> None:
        line.no_wrap = True
        line.overflow = "ellipsis"
        self.rows.append(line)

    def extend(self, lines: Sequence[Text]) -> None:
        for line in lines:
            self.add_row(line)


KEYS: tuple[tuple[str, str], ...] = (
    ("space", "pause / resume"),
    (".", "one step while paused"),
    ("+ / -", "faster / slower"),
    ("r", "restart"),
    ("n / p", "follow the next / previous robot"),
    ("f", "type a robot id, Enter to follow"),
    ("c", "stop following"),
    ("?", "show / hide these keys"),
    ("q", "quit"),
)
ENTER = ("\r", "\n")
ESCAPE = "\x1b"
BACKSPACE = ("\x7f", "\b")
MAX_ID_CHARS = 40


@dataclass
class Playback:
    """Where a playback stands: the simulated time, the speed, paused or not, who is followed.

    `advance(real_seconds)` moves the clock; `handle_key(key)` applies one key press (see
    `KEYS`) and returns False for quit. A step (".") moves a quarter second of simulated time
    times the speed, and only while paused. `robots` are the names "n" and "p" cycle
    through; after "f" the keys typed form a robot id until Enter (follow it, when there is
    such a robot) or Escape (cancel). Nothing here grows with the length of a playback.
    """

    end_time: float
    time: float = 0.0
    speed: float = 1.0
    paused: bool = False
    robots: tuple[str, ...] = ()
    selected: str | None = None
    entering: str | None = None  # the id typed so far after "f"; None when not typing
    message: str = ""
    show_keys: bool = False
    _names: frozenset[str] = field(default=frozenset(), repr=False)

    def __post_init__(self) -> None:
        self._names = frozenset(self.robots)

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

    def cycle(self, step: int) -> None:
        """Follow the robot `step` places after (before, when negative) the one followed."""
        if not self.robots:
            return
        if self.selected in self._names:
            k = (self.robots.index(self.selected) + step) % len(self.robots)
        else:
            k = 0 if step > 0 else len(self.robots) - 1
        self.selected = self.robots[k]

    def _type(self, key: str) -> None:
        typed = self.entering or ""
        if key in ENTER:
            self.entering = None
            if typed in self._names:
                self.selected, self.message = typed, ""
            elif typed:
                self.message = f"no robot {typed}"
        elif key == ESCAPE:
            self.entering = None
        elif key in BACKSPACE:
            self.entering = typed[:-1]
        elif key.isprintable() and len(typed) < MAX_ID_CHARS:
            self.entering = typed + key

    def handle_key(self, key: str) -> bool:
        """Apply one key (see `KEYS`); False when the key means quit ("q")."""
        if self.entering is not None:
            self._type(key)
            return True
        self.message = ""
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
        elif key == "n":
            self.cycle(1)
        elif key == "p":
            self.cycle(-1)
        elif key == "f":
            self.entering = ""
        elif key in ("c", ESCAPE):
            self.selected = None
        elif key == "?":
            self.show_keys = not self.show_keys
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


#: Lines of latest arrivals and of slowest robots in the summarised panel (at most).
PANEL_ROWS = 5


class TerminalView:
    """Builds the screen of a playback at any terminal size.

    The rasterizer is rebuilt only when the canvas size changes (a resized terminal); frames
    are drawn into one reused buffer.
    """

    def __init__(
        self,
        scenario: Scenario,
        trajectory: Trajectory,
        results: Results,
        *,
        info: RunInfo | None = None,
        trails: bool = True,
    ) -> None:
        self.scenario = scenario
        self.trajectory = trajectory
        self.results = results
        self.violations = tuple(results.violations)
        self.summary = RunSummary(scenario, trajectory, results)
        # one name and priority width for every list, so their columns line up
        names = [len(a.name) for a in self.summary.arrivals]
        self._widths = (
            min(max([len("slowest"), *names]), PANEL_WIDTH - 16),
            max([3, *(len(str(a.priority)) for a in self.summary.arrivals)]),
        )
        self.info = info or RunInfo()
        self.trails = trails
        self._raster: Rasterizer | None = None
        self._raster_size: tuple[int, int] = (0, 0)
        self._buffer: Frame | None = None

    def playback(self, *, speed: float = 1.0) -> Playback:
        """A playback of this run from the start (its robots in declaration order)."""
        names = tuple(a.name for a in self.summary.arrivals)
        return Playback(end_time=self.trajectory.end_time, speed=speed, robots=names)

    def raster_for(self, columns: int, lines: int) -> Rasterizer:
        """The rasterizer whose frames fit `columns` x `lines` text cells."""
        size = (max(columns, 8), max(lines, 4))
        if self._raster is None or size != self._raster_size:
            scale = fit_scale(self.scenario, size[0], 2 * size[1])
            # A cell is too coarse for many trails (they turn into colour noise): with many
            # robots only the followed robot's path is drawn.
            few = self.summary.total <= DENSE_ROBOTS
            self._raster = Rasterizer(
                self.scenario,
                self.trajectory,
                self.results,
                scale=scale,
                show_clock=False,
                show_box=False,
                trails=self.trails and few,
            )
            self._raster_size = size
            self._buffer = np.empty_like(self._raster.static)
        return self._raster

    def frame(self, t: float, columns: int, lines: int, *, selected: str | None = None) -> Frame:
        """The canvas's pixels at time `t` (a reused buffer: copy it to keep it)."""
        raster = self.raster_for(columns, lines)
        assert self._buffer is not None
        return raster.frame(t, self._buffer, selected=selected)

    def canvas(self, t: float, columns: int, lines: int) -> HalfBlockCanvas:
        return HalfBlockCanvas(self.frame(t, columns, lines))

    def _robot_text(self, a: Arrival, *, width: int = 0) -> Text:
        """The robot's name in its colour, cut or padded to `width` characters (0: as is)."""
        colour = _hex(PALETTE[robot_ink(a.index, SOLID)])
        name = a.name if not width else f"{a.name[:width]:<{width}}"
        return Text(name, style=f"bold {colour}")

    def _robot_lines(
        self, rows: Sequence[Arrival], t: float, selected: str | None, *, title: str = ""
    ) -> list[Text]:
        """A header and one line per robot: name, priority, arrival (so far), in columns."""
        nw, pw = self._widths
        out = [Text(f"{title or 'robot':<{nw}} {'pri':>{pw}} arrived", style="bold")]
        finished = t >= self.trajectory.end_time
        for a in rows:
            done = a.arrived is not None and a.arrived <= t
            if a.flagged and finished:
                when = Text("not arrived", style="bold red")
            elif done:
                when = Text(_fmt_time(a.arrived))
            else:
                when = Text("-", style="dim")
            line = Text.assemble(self._robot_text(a, width=nw), (f" {a.priority:>{pw}} ", ""), when)
            if a.name == selected:
                line.stylize("reverse")
            out.append(line)
        return out

    def _followed(self, playback: Playback) -> Text | None:
        a = self.summary.find(playback.selected) if playback.selected is not None else None
        if a is None:
            return None
        t = playback.time
        if a.arrived is not None and a.arrived <= t:
            state = Text(f"arrived at {a.arrived:.1f} s", style="green")
        else:
            track = self.trajectory.tracks.get(a.name)
            moving = None if track is None else moving_at(track, t)
            word = "absent" if moving is None else ("moving" if moving else "waiting")
            state = Text(word, style="red" if a.flagged and playback.finished else "")
        return Text.assemble(("following ", "bold"), self._robot_text(a), (" ", ""), state)

    def panel(self, playback: Playback, *, height: int = 0) -> Group:
        """The side panel: title, clock, planner, verdict, standing, followed robot, keys.

        `height` (0: unbounded) is the number of lines available: every robot is listed when
        the list fits in it, otherwise the counts, latest arrivals and slowest robots.
        """
        t = playback.time
        grid = _Lines()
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
        st = self.summary.standing(t)
        grid.add_row(Text(f"arrived {st.arrived} of {st.total}", style="bold"))
        grid.add_row(Text(f"moving {st.moving}  waiting {st.waiting}", style="dim"))
        if playback.finished and st.not_arrived:
            grid.add_row(Text(f"not arrived {st.not_arrived}", style="bold red"))
        followed = self._followed(playback)
        if followed is not None:
            grid.add_row(followed)
        if playback.entering is not None:
            grid.add_row(Text.assemble(("follow robot: ", "bold"), (playback.entering + "_", "")))
        elif playback.message:
            grid.add_row(Text(playback.message, style="yellow"))
        keys = self._keys(playback)
        used = len(grid.rows) + len(keys)
        room = (height - used) if height > 0 else self.summary.total + 1
        if self.summary.total + 1 <= room:
            rows = list(self.summary.arrivals)
            grid.extend(self._robot_lines(rows, t, playback.selected))
        else:
            k = max(0, min(PANEL_ROWS, (room - 2) // 2))
            if k:
                latest = self.summary.latest(t, k)
                grid.extend(self._robot_lines(latest, t, playback.selected, title="latest"))
                slow = self.summary.slowest(k)
                grid.extend(self._robot_lines(slow, t, playback.selected, title="slowest"))
        grid.extend(keys)
        return Group(*grid.rows)

    def _keys(self, playback: Playback) -> list[Text]:
        if playback.show_keys:
            return [Text.assemble((f"{k:>5} ", "bold"), (what, "dim")) for k, what in KEYS]
        return [
            Text("space pause  . step  +/- speed", style="dim"),
            Text("n/p/f follow  ? keys  q quit", style="dim"),
        ]

    def screen(self, playback: Playback, width: int, height: int) -> Screen:
        """The whole screen for a terminal of `width` x `height` cells."""
        panel_w = min(PANEL_WIDTH, max(0, width // 3))
        columns = max(8, width - panel_w - 1)
        pixels = self.frame(playback.time, columns, max(4, height), selected=playback.selected)
        canvas = HalfBlockCanvas(pixels)
        return Screen(canvas, self.panel(playback, height=height), panel_w, height)


class Screen:
    """Canvas on the left, panel on the right, cut to `height` lines."""

    def __init__(self, canvas: HalfBlockCanvas, panel: Group, panel_width: int, height: int):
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
