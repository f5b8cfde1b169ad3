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
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from rich.console import Console, ConsoleOptions, Group, RenderResult
from rich.measure import Measurement
from rich.segment import Segment
from rich.style import Style
from rich.text import Text

from robomove.errors import RobomoveError
from robomove.live import Cursor, LiveSession, parse_points, robot_under
from robomove.model import Point, Scenario
from robomove.render.raster import (
    DENSE_ROBOTS,
    PALETTE,
    SELECTED,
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
    ("a", "add robot: pick start, goal"),
    ("A", "add a robot typed as x,y x,y"),
    ("g", "add robot, random free places"),
    ("x", "remove robot under the cursor"),
    ("X", "remove a robot by id"),
    ("w / W", "add wall: pick / type 2 ends"),
    ("b / B", "add block: pick / type corners"),
    ("d", "remove a wall or block by name"),
    ("s", "save scenario with changes"),
    ("Esc", "cancel picking or typing"),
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

    def retarget(self, end_time: float, robots: Sequence[str]) -> None:
        """Go on with another run of the scenario: its end and its robots (the clock, speed
        and followed robot stay)."""
        self.end_time = end_time
        self.robots = tuple(robots)
        self._names = frozenset(self.robots)
        self.time = min(self.time, end_time)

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

    def panel(self, playback: Playback, *, height: int = 0, extra: Sequence[Text] = ()) -> Group:
        """The side panel: title, clock, planner, verdict, standing, followed robot, the
        `extra` lines (the live changes), keys.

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
        grid.extend([line.copy() for line in extra])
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
            Text("a/A/g add robot  x/X remove", style="dim"),
            Text("w/b wall/block  d remove  s save", style="dim"),
        ]

    def screen(
        self,
        playback: Playback,
        width: int,
        height: int,
        *,
        marks: Sequence[Mark] = (),
        extra: Sequence[Text] = (),
    ) -> Screen:
        """The whole screen for a terminal of `width` x `height` cells, with `marks` drawn
        over the canvas and `extra` lines in the panel."""
        panel_w = min(PANEL_WIDTH, max(0, width // 3))
        columns = max(8, width - panel_w - 1)
        pixels = self.frame(playback.time, columns, max(4, height), selected=playback.selected)
        if marks:
            self.draw_marks(pixels, marks, columns, max(4, height))
        canvas = HalfBlockCanvas(pixels)
        return Screen(canvas, self.panel(playback, height=height, extra=extra), panel_w, height)

    def draw_marks(self, pixels: Frame, marks: Sequence[Mark], columns: int, lines: int) -> None:
        """Draw `marks` (world coordinates) into `pixels`, a frame of this view at that size."""
        raster = self.raster_for(columns, lines)
        lay = raster.layout
        size = self.scenario.robot_size
        for m in marks:
            if m.kind == "square":
                a = m.a
                b = (m.a[0] + size, m.a[1] + size)
            else:
                a, b = m.a, m.b if m.b is not None else m.a
            c0, r0 = lay.to_px(*a)
            c1, r1 = lay.to_px(*b)
            if m.kind == "line":
                _draw_line(pixels, (c0, r0), (c1, r1), m.ink)
            elif m.kind == "point":
                _draw_rect(
                    pixels, round(c0) - 1, round(r0) - 1, round(c0) + 1, round(r0) + 1, m.ink
                )
            else:
                lo_c, hi_c = sorted((round(c0), round(c1)))
                lo_r, hi_r = sorted((round(r0), round(r1)))
                _draw_rect(pixels, lo_c, lo_r, max(lo_c, hi_c - 1), max(lo_r, hi_r - 1), m.ink)


@dataclass(frozen=True)
class Mark:
    """Something drawn over the canvas in world coordinates: a robot-sized ``square`` at `a`
    (its top-left corner), a ``point``, a ``line`` from `a` to `b` or a ``rect`` with
    opposite corners `a` and `b`; `ink` is a palette index."""

    kind: str
    a: Point
    b: Point | None = None
    ink: int = SELECTED


def _draw_rect(pixels: Frame, c0: int, r0: int, c1: int, r1: int, ink: int) -> None:
    """The outline of the pixel rectangle with corners (c0, r0) and (c1, r1), inclusive,
    clipped to the frame."""
    h, w = pixels.shape
    cs, ce = max(c0, 0), min(c1, w - 1)
    rs, re = max(r0, 0), min(r1, h - 1)
    if cs > ce or rs > re:
        return
    for r in (r0, r1):
        if 0 <= r < h:
            pixels[r, cs : ce + 1] = ink
    for c in (c0, c1):
        if 0 <= c < w:
            pixels[rs : re + 1, c] = ink


def _draw_line(pixels: Frame, p: tuple[float, float], q: tuple[float, float], ink: int) -> None:
    """A one-pixel line from `p` to `q` (columns, rows), clipped to the frame."""
    n = max(1, math.ceil(max(abs(q[0] - p[0]), abs(q[1] - p[1]))))
    cols = np.rint(np.linspace(p[0], q[0], n + 1)).astype(np.int64)
    rows = np.rint(np.linspace(p[1], q[1], n + 1)).astype(np.int64)
    h, w = pixels.shape
    ok = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    pixels[rows[ok], cols[ok]] = ink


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


# --------------------------------------------------------------------------- live changes

ARROWS: dict[str, tuple[int, int]] = {
    "up": (0, -1),
    "down": (0, 1),
    "left": (-1, 0),
    "right": (1, 0),
}
_ARROW_CODES = {"A": "up", "B": "down", "C": "right", "D": "left"}


def split_keys(text: str) -> list[str]:
    """The keys in what the terminal sent: an arrow's escape sequence (``ESC [ A`` or
    ``ESC O A``) is one key named "up", "down", "right" or "left"; other escape sequences
    are dropped; a lone Escape and every other character are one key each.

    >>> split_keys("a\\x1b[A\\x1bOD\\x1b[1;5C\\x1b")
    ['a', 'up', 'left', '\\x1b']
    """
    out: list[str] = []
    i = 0
    while i < len(text):
        lead = text[i : i + 2]
        if lead in ("\x1b[", "\x1bO") and i + 2 < len(text):
            code = text[i + 2]
            if code in _ARROW_CODES:
                out.append(_ARROW_CODES[code])
                i += 3
                continue
            j = i + 2
            while j < len(text) and not ("@" <= text[j] <= "~"):
                j += 1
            i = j + 1  # a sequence of another key: not one of ours
            continue
        out.append(text[i])
        i += 1
    return out


@dataclass(frozen=True)
class _Pick:
    what: str
    points: tuple[str, ...]


@dataclass(frozen=True)
class _Prompt:
    what: str
    form: str


PICKS: dict[str, _Pick] = {
    "a": _Pick("add robot", ("start", "goal")),
    "x": _Pick("remove robot", ("robot",)),
    "w": _Pick("add wall", ("one end", "the other end")),
    "b": _Pick("add block", ("one corner", "the opposite corner")),
}
PROMPTS: dict[str, _Prompt] = {
    "A": _Prompt("add robot", "x,y x,y"),
    "X": _Prompt("remove robot", "id"),
    "W": _Prompt("add wall", "x,y x,y"),
    "B": _Prompt("add block", "x,y x,y"),
    "d": _Prompt("remove wall or block", "name"),
}
MAX_TYPED = 80
PICKED = 6  # palette index of the points picked so far (TEXT: black)


class LiveEditor:
    """The keys that change the scenario while it plays, on top of `Playback.handle_key`.

    Lower-case keys pick points on the canvas with a cursor (arrows move it one grid step,
    Enter picks, Escape cancels; other keys such as space still reach the playback), upper
    case ones and "d" open a prompt line (Enter applies, Escape cancels), "g" adds a robot
    between random free places, "s" saves. Every change is asked of the `LiveSession` at the
    playback's current time. `handle_key` returns False for quit.
    """

    def __init__(self, session: LiveSession, playback: Playback, *, save_path: str) -> None:
        self.session = session
        self.playback = playback
        self.save_path = save_path
        self.cursor = Cursor.of(session.scenario)
        self.picking: str | None = None
        self.picked: list[Point] = []
        self.typing: str | None = None
        self.typed = ""
        self.note = ""
        self.shown_after: float | None = None  # key press to the first frame of the new plan

    # ----- keys

    def handle_key(self, key: str) -> bool:
        """Apply one key; False when it means quit."""
        if self.typing is not None:
            self._type(key)
            return True
        if self.picking is not None and self._pick(key):
            return True
        if self.playback.entering is not None or key not in (*PICKS, *PROMPTS, "g", "s"):
            return self.playback.handle_key(key)
        self.note = ""
        if key in PICKS:
            self.picking, self.picked = key, []
        elif key in PROMPTS:
            self.typing, self.typed = key, ""
        elif key == "g":
            self.session.add_random_robot(self.playback.time)
        else:
            self.save()
        return True

    def _pick(self, key: str) -> bool:
        """A key while picking; False when it is not the picking's (the playback's then)."""
        assert self.picking is not None
        if key in ARROWS:
            self.cursor.move(*ARROWS[key])
        elif key == ESCAPE:
            self.picking, self.picked = None, []
        elif key in ENTER:
            self.picked.append(self.cursor.point)
            if len(self.picked) == len(PICKS[self.picking].points):
                what, points = self.picking, self.picked
                self.picking, self.picked = None, []
                self._apply_pick(what, points)
        else:
            return False
        return True

    def _apply_pick(self, what: str, points: list[Point]) -> None:
        s, t = self.session, self.playback.time
        if what == "a":
            s.add_robot(points[0], points[1], t)
        elif what == "w":
            s.add_wall(points[0], points[1], t)
        elif what == "b":
            s.add_block(points[0], points[1], t)
        else:
            half = s.scenario.robot_size / 2
            name = robot_under(s.run, (points[0][0] + half, points[0][1] + half), t)
            if name is None:
                self.note = "no robot under the cursor"
            else:
                s.remove_robot(name, t)

    def _type(self, key: str) -> None:
        assert self.typing is not None
        if key in ENTER:
            what, typed = self.typing, self.typed.strip()
            self.typing, self.typed = None, ""
            if typed:
                self._apply_typed(what, typed)
        elif key == ESCAPE:
            self.typing, self.typed = None, ""
        elif key in BACKSPACE:
            self.typed = self.typed[:-1]
        elif len(key) == 1 and key.isprintable() and len(self.typed) < MAX_TYPED:
            self.typed += key

    def _apply_typed(self, what: str, typed: str) -> None:
        s, t = self.session, self.playback.time
        if what == "X":
            s.remove_robot(typed, t)
            return
        if what == "d":
            s.remove_obstacle(typed, t)
            return
        try:
            points = parse_points(typed)
        except RobomoveError as exc:
            self.note = str(exc)
            return
        if len(points) != 2:
            self.note = f"type two points as x,y x,y, not {typed!r}"
        elif what == "A":
            s.add_robot(points[0], points[1], t)
        elif what == "W":
            s.add_wall(points[0], points[1], t)
        else:
            s.add_block(points[0], points[1], t)

    def save(self) -> None:
        """Write the scenario with the accepted changes to `save_path`."""
        try:
            self.session.save(self.save_path)
        except (OSError, RobomoveError) as exc:
            self.note = f"cannot save {self.save_path}: {exc}"
            return
        self.note = f"saved {len(self.session.changes)} change(s) to {self.save_path}"

    # ----- what is shown

    def marks(self) -> list[Mark]:
        """The cursor and the points picked so far, to draw over the canvas."""
        if self.picking is None:
            return []
        robotish = self.picking in ("a", "x")
        here = self.cursor.point
        out = [
            Mark("square", p, ink=PICKED) if robotish else Mark("point", p, ink=PICKED)
            for p in self.picked
        ]
        if self.picked and self.picking == "w":
            out.append(Mark("line", self.picked[0], here, ink=PICKED))
        elif self.picked and self.picking == "b":
            out.append(Mark("rect", self.picked[0], here, ink=PICKED))
        out.append(Mark("square" if robotish else "point", here))
        return out

    def lines(self) -> list[Text]:
        """The panel's lines about the live changes."""
        from robomove.fmt import format_point

        s = self.session
        out: list[Text] = []
        if self.typing is not None:
            p = PROMPTS[self.typing]
            out.append(Text.assemble((f"{p.what} ({p.form}): ", "bold"), (self.typed + "_", "")))
        elif self.picking is not None:
            pick = PICKS[self.picking]
            which = pick.points[len(self.picked)]
            out.append(
                Text.assemble(
                    (f"{pick.what}: ", "bold"),
                    (f"{which} at {format_point(self.cursor.point)}", ""),
                )
            )
            out.append(Text("arrows move, Enter picks, Esc cancels", style="dim"))
        if s.pending is not None:
            waiting = f" (+{len(s.queued)} waiting)" if s.queued else ""
            took = time.perf_counter() - s.pending.change.asked_at
            out.append(Text(f"replanning {took:.1f} s{waiting}", style="bold yellow"))
            out += _wrapped(s.pending.change.line, "yellow")
        if s.refused:
            out += _wrapped(s.refused, "bold red", lines=5)
        if self.note:
            out += _wrapped(self.note, "yellow")
        applied = s.applied
        if applied is not None:
            out += _wrapped(applied.change.line, "bold")
            plan = "" if applied.plan_seconds is None else f" (plan {applied.plan_seconds:.2f} s)"
            out.append(Text(f"replanned in {applied.wall_seconds:.2f} s{plan}"))
            if self.shown_after is not None:
                out.append(Text(f"on screen after {self.shown_after:.2f} s", style="dim"))
            if applied.same_before:
                out.append(Text("plan before it unchanged", style="green"))
            else:
                out.append(Text("plan before it changed", style="bold red"))
            for name, was, now, status in applied.arrivals[:3]:
                old = "-" if was is None else f"{was:.1f}"
                new = f"{now:.1f}" if now is not None else status.replace("_", " ")
                out.append(
                    Text.assemble(("  robot ", "dim"), (name, "bold"), (f" {old} -> {new}", ""))
                )
            if len(applied.arrivals) > 3:
                out.append(Text(f"  and {len(applied.arrivals) - 3} more arrivals", style="dim"))
        if s.changes:
            out.append(Text(f"{len(s.changes)} change(s), s saves them", style="dim"))
        return out


def _wrapped(text: str, style: str, *, lines: int = 3, width: int = PANEL_WIDTH) -> list[Text]:
    """`text` broken into at most `lines` panel lines (the last one cut with an ellipsis)."""
    import textwrap

    parts = textwrap.wrap(text, width=width) or [""]
    if len(parts) > lines:
        parts = [*parts[: lines - 1], " ".join(parts[lines - 1 :])]
    return [Text(p, style=style) for p in parts]
