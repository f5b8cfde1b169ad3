"""The one rasterizer: palette-index frames of a run, drawn with numpy.

``Rasterizer(scenario, trajectory, results, scale=...)`` lays the picture out once and
precomputes the layers that never change (outside and floor of the workspace, its boundary,
walls and blocks that stand for the whole run, the red straight line from each start to its
goal, the start and goal squares). ``frame(t)`` copies that layer and draws only what moves:
walls whose presence changes with events, the trails of the paths actually taken, the
robots, the clock and the result box. The animation writers, the summary picture and the
terminal view all consume these frames, so they show the same thing.

Who arrived, when, and who was flagged comes from the run's `robomove.results.Results`
(through `robomove.render.summary.RunSummary`); the rasterizer never works it out again.

With more than `DENSE_ROBOTS` robots the picture thins itself out: the straight red lines
are drawn only for flagged robots (those that do not arrive, those a violation names),
trails are one pixel wide in a faint shade, start squares are left out (goals stay), and
the result box shows counts, the latest arrivals and the slowest robots instead of one line
per robot, so its height does not grow with the number of robots.

A frame is a ``uint8`` array of shape (height, width) holding indices into `PALETTE`.
World coordinates are pixels, y downward (see robomove.model); the frame maps them with
``col = margin + (x - x0) * scale`` and ``row = header + margin + (y - y0) * scale``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.errors import RobomoveError
from robomove.model import AddBlock, AddWall, Block, Point, RemoveObstacle, Scenario, Wall
from robomove.render.font import ADVANCE, GLYPH_H, draw_text, text_size
from robomove.render.summary import Arrival, RunSummary
from robomove.render.tracks import Positions
from robomove.results import Results
from robomove.trajectory import Interval, Track, Trajectory
from robomove.verify import Violation

Frame = npt.NDArray[np.uint8]
IndexArray = npt.NDArray[np.intp]

# Fixed palette entries.
OUTSIDE = 0
FLOOR = 1
BOUNDARY = 2
WALL = 3
BLOCK = 4
PATH_LINE = 5
TEXT = 6
PANEL = 7
PANEL_EDGE = 8
FLAGGED = 9
LABEL = 10
HEADER = 11
BLOCK_EDGE = 12
SELECTED = 13

# Per-robot colours: HUE_BASE + hue * SHADES + shade.
HUE_BASE = 16
SHADES = 5
SOLID, GOAL, TRAIL, TINT, FAINT = range(SHADES)

_FIXED: dict[int, tuple[int, int, int]] = {
    OUTSIDE: (58, 60, 66),
    FLOOR: (255, 255, 255),
    BOUNDARY: (16, 16, 16),
    WALL: (24, 38, 92),
    BLOCK: (128, 128, 136),
    PATH_LINE: (225, 30, 30),
    TEXT: (0, 0, 0),
    PANEL: (250, 248, 222),
    PANEL_EDGE: (70, 70, 70),
    FLAGGED: (255, 0, 0),
    LABEL: (254, 254, 254),
    HEADER: (222, 224, 230),
    BLOCK_EDGE: (60, 60, 66),
    SELECTED: (255, 176, 0),
}
# Distinct hues for robots; red is left out on purpose: it means "straight path" or "flagged".
_HUES: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (57, 59, 121),
    (0, 128, 128),
    (204, 160, 0),
    (160, 0, 160),
)
N_HUES = len(_HUES)
PALETTE_SIZE = 128
#: The index no frame ever draws: the animation writers mark unchanged pixels with it.
TRANSPARENT = PALETTE_SIZE - 1
#: The largest frame drawn, in pixels (GIF caps each side at 65535; memory caps the area).
MAX_FRAME_SIDE = 65535
MAX_FRAME_PIXELS = 40_000_000
#: Above this many robots the picture is thinned out (see the module docstring).
DENSE_ROBOTS = 30
#: The result box lists every robot when there are at most this many and the list fits.
FULL_LIST_MAX = 20
#: Lines of latest arrivals and of slowest robots in the compact result box (at most).
COMPACT_ROWS = 5
#: Robot names are cut to this many characters in the compact result box.
NAME_CHARS = 8
#: Robot squares smaller than this many pixels have neither border nor label (`_sprite`).
PLAIN_SIDE = 7
#: The default frame's longer side, in pixels (`default_scale`).
DEFAULT_LONGEST = 1000


def _mix(rgb: tuple[int, int, int], white: float) -> tuple[int, int, int]:
    r, g, b = rgb
    return (
        round(r + (255 - r) * white),
        round(g + (255 - g) * white),
        round(b + (255 - b) * white),
    )


def _build_palette() -> tuple[tuple[int, int, int], ...]:
    # Unused entries get distinct near-black greys: every entry is unique, so a GIF encoder
    # that maps colours back to indices finds each index again.
    entries = [(i // 2 + 1, i // 2 + 1, i // 2 + 1 + i % 2) for i in range(PALETTE_SIZE)]
    for index, rgb in _FIXED.items():
        entries[index] = rgb
    for hue, rgb in enumerate(_HUES):
        base = HUE_BASE + hue * SHADES
        entries[base + SOLID] = rgb
        entries[base + GOAL] = _mix(rgb, 0.35)
        entries[base + TRAIL] = _mix(rgb, 0.15)
        entries[base + TINT] = _mix(rgb, 0.78)
        entries[base + FAINT] = _mix(rgb, 0.6)
    return tuple(entries)


PALETTE: tuple[tuple[int, int, int], ...] = _build_palette()
PALETTE_ARRAY: npt.NDArray[np.uint8] = np.array(PALETTE, dtype=np.uint8)


def palette_bytes() -> bytes:
    """The palette as the flat R, G, B byte string Pillow's ``putpalette`` takes."""
    return PALETTE_ARRAY.tobytes()


def robot_ink(index: int, shade: int) -> int:
    """Palette index of the robot numbered `index` (declaration order) in a given shade."""
    return HUE_BASE + (index % N_HUES) * SHADES + shade


def to_rgb(frame: Frame) -> npt.NDArray[np.uint8]:
    """An (H, W, 3) RGB image of a palette-index frame (for PNG files and tests)."""
    out: npt.NDArray[np.uint8] = PALETTE_ARRAY[frame]
    return out


@dataclass(frozen=True)
class BoxLine:
    """One line of the result box: its text and its ink (TEXT, or FLAGGED for trouble)."""

    text: str
    ink: int = TEXT


def _present(intervals: Sequence[Interval], t: float) -> bool:
    return any(a <= t and (b is None or t < b) for a, b in intervals)


def _polygon_mask(
    poly: Sequence[Point], xs: npt.NDArray[np.float64], ys: npt.NDArray[np.float64]
) -> npt.NDArray[np.bool_]:
    """Even-odd point-in-polygon test of the grid of points xs (columns) by ys (rows)."""
    gx = xs[None, :]
    gy = ys[:, None]
    inside = np.zeros((len(ys), len(xs)), dtype=np.bool_)
    n = len(poly)
    for i in range(n):
        (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
        if ay == by:
            continue
        crosses = (ay > gy) != (by > gy)
        x_cross = ax + (gy - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (gx < x_cross)
    return inside


def _plain_size(scenario: Scenario, scale: float) -> tuple[int, int, int]:
    """(margin, width, height) in pixels of the workspace area at `scale`."""
    x0, y0, x1, y1 = scenario.bounds()
    margin = max(2, round(4 * scale))
    return margin, math.ceil((x1 - x0) * scale) + 1, math.ceil((y1 - y0) * scale) + 1


def fit_scale(scenario: Scenario, width: int, height: int) -> float:
    """The largest scale at which a frame without clock and result box fits width x height.

    >>> from robomove.model import Scenario
    >>> s = fit_scale(Scenario(workspace=((0, 0), (640, 0), (640, 480), (0, 480))), 120, 80)
    >>> round(s, 3)
    0.156
    """
    x0, y0, x1, y1 = scenario.bounds()
    w, h = max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)
    scale = max(1e-3, min((width - 5) / w, (height - 5) / h))
    for _ in range(200):
        margin, ww, wh = _plain_size(scenario, scale)
        if ww + 2 * margin <= width and wh + 2 * margin <= height:
            break
        scale *= 0.98
    return scale


def text_scale(scale: float) -> int:
    """The whole-pixel size of the font at picture `scale` (1 below 2/3, 2 up to 4/3, ...).

    >>> text_scale(0.5), text_scale(0.75), text_scale(1.0), text_scale(2.0)
    (1, 2, 2, 3)
    """
    return max(1, math.ceil(scale * 1.5 - 1e-9))


@dataclass(frozen=True)
class Layout:
    """Where everything goes in the frame; computed once by the Rasterizer."""

    scale: float
    x0: float
    y0: float
    margin: int
    header: int
    width: int
    height: int
    text_scale: int
    box: tuple[int, int, int, int] | None  # (x, y, w, h) of the result box
    box_rows: int = 0  # latest/slowest rows of a compact box; 0 for the full list
    compact: bool = False

    def to_px(self, x: float, y: float) -> tuple[float, float]:
        """Frame (column, row) of world point (x, y), unrounded."""
        return (
            self.margin + (x - self.x0) * self.scale,
            self.header + self.margin + (y - self.y0) * self.scale,
        )


@dataclass(frozen=True)
class _BoxFormat:
    """Column widths (name, priority, time) of the result box's robot lines."""

    name: int
    priority: int
    time: int

    def row(self, a: Arrival, *, shown: bool = True) -> BoxLine:
        when = "-" if a.arrived is None or not shown else f"{a.arrived:.1f}"
        name = a.name[: self.name]
        text = f"{name:>{self.name}} {a.priority:>{self.priority}} {when:>{self.time}}"
        return BoxLine(text, FLAGGED if a.flagged else TEXT)

    @property
    def chars(self) -> int:
        return self.name + 1 + self.priority + 1 + self.time


def _box_format(summary: RunSummary, name_chars: int | None) -> _BoxFormat:
    arrivals = summary.arrivals
    nw = max([1, *(len(a.name) for a in arrivals)])
    if name_chars is not None:
        nw = min(nw, name_chars)
    pw = max([1, *(len(str(a.priority)) for a in arrivals)])
    tw = max([1, *(len(f"{a.arrived:.1f}") for a in arrivals if a.arrived is not None)])
    return _BoxFormat(nw, pw, tw)


def compact_lines(
    summary: RunSummary, t: float, rows: int, fmt: _BoxFormat | None = None
) -> list[BoxLine]:
    """The compact result box at time `t`: four counts, then `rows` latest arrivals and
    `rows` slowest robots; always ``6 + 2 * rows`` lines, whatever the number of robots.
    `fmt` is the column widths (computed from `summary` when not given)."""
    fmt = fmt or _box_format(summary, NAME_CHARS)
    st = summary.standing(t)
    final = t >= summary.end_time
    lines = [
        BoxLine(f"ARRIVED {st.arrived}/{st.total}"),
        BoxLine(f"MOVING {st.moving}"),
        BoxLine(f"WAITING {st.waiting}"),
        BoxLine(f"NOT ARRIVED {st.not_arrived}", FLAGGED if final and st.not_arrived else TEXT),
        BoxLine("LATEST"),
    ]
    latest = [fmt.row(a) for a in summary.latest(t, rows)]
    lines += latest + [BoxLine("")] * (rows - len(latest))
    lines.append(BoxLine("SLOWEST"))
    slow = [
        fmt.row(a, shown=a.arrived is not None and a.arrived <= t) for a in summary.slowest(rows)
    ]
    lines += slow + [BoxLine("")] * (rows - len(slow))
    return lines


def full_lines(summary: RunSummary, t: float, fmt: _BoxFormat | None = None) -> list[BoxLine]:
    """The full result box at time `t`: a header, then robots in order of arrival; at the
    end of the run the robots that did not arrive follow in red."""
    fmt = fmt or _box_format(summary, None)
    lines = [BoxLine(f"{'R':>{fmt.name}} {'P':>{fmt.priority}} {'T':>{fmt.time}}")]
    lines += [fmt.row(a) for a in summary.arrived_until(t)]
    if t >= summary.end_time:
        lines += [fmt.row(a) for a in summary.arrivals if a.flagged]
    return lines


def _box_size(lines: int, chars: int, ts: int) -> tuple[int, int]:
    """(width, height) in pixels of a result box of `lines` lines of `chars` characters."""
    pad = 2 * ts
    return (
        chars * ADVANCE * ts - ts + 2 * pad,
        lines * (GLYPH_H + 2) * ts + 2 * pad - 2 * ts,
    )


def make_layout(
    scenario: Scenario,
    summary: RunSummary,
    scale: float,
    *,
    show_clock: bool = True,
    show_box: bool = True,
) -> Layout:
    """Lay out a frame at `scale`: header strip for the clock, the workspace, the result box
    in a corner of the picture that is outside the workspace, else in a strip to its right.

    The full list is used when there are at most `FULL_LIST_MAX` robots and it fits beside
    the workspace; otherwise the compact box, with as many latest/slowest rows (up to
    `COMPACT_ROWS`) as fit the workspace's height.
    """
    x0, y0, _, _ = scenario.bounds()
    ts = text_scale(scale)
    margin, ww, wh = _plain_size(scenario, scale)
    header = (GLYPH_H + 4) * ts if show_clock else 0
    width, height = ww + 2 * margin, header + wh + 2 * margin
    n = summary.total
    if not show_box or n == 0:
        return Layout(scale, x0, y0, margin, header, width, height, ts, None)
    full_fmt = _box_format(summary, None)
    bw, bh = _box_size(n + 1, full_fmt.chars, ts)
    rows, compact = 0, n > FULL_LIST_MAX or bh > wh
    if compact:
        fmt = _box_format(summary, NAME_CHARS)
        chars = max(fmt.chars, len(f"NOT ARRIVED {n}"), len(f"ARRIVED {n}/{n}"))
        rows = COMPACT_ROWS
        while rows > 0 and _box_size(6 + 2 * rows, chars, ts)[1] > wh:
            rows -= 1
        bw, bh = _box_size(6 + 2 * rows, chars, ts)
    bx, by = margin + ww - bw, header + margin + wh - bh
    if (
        bx < margin
        or by < header + margin
        or _box_covers_floor(scenario, scale, x0, y0, margin, header, (bx, by, bw, bh))
    ):
        # The corner is part of the workspace: give the box a strip of its own.
        width += bw + margin
        height = max(height, header + bh + 2 * margin)
        bx, by = width - margin - bw, height - margin - bh
    return Layout(scale, x0, y0, margin, header, width, height, ts, (bx, by, bw, bh), rows, compact)


def _box_covers_floor(
    scenario: Scenario,
    scale: float,
    x0: float,
    y0: float,
    margin: int,
    header: int,
    box: tuple[int, int, int, int],
) -> bool:
    bx, by, bw, bh = box
    cols = x0 + (np.arange(bx, bx + bw, dtype=np.float64) + 0.5 - margin) / scale
    rows = y0 + (np.arange(by, by + bh, dtype=np.float64) + 0.5 - margin - header) / scale
    return bool(_polygon_mask(scenario.workspace, cols, rows).any())


def default_scale(
    scenario: Scenario,
    summary: RunSummary,
    *,
    longest: int = DEFAULT_LONGEST,
    show_clock: bool = True,
    show_box: bool = True,
) -> float:
    """The scale of a frame whose longer side is at most `longest` pixels, and at most 1.

    >>> from robomove.model import Scenario
    >>> from robomove.results import Results
    >>> from robomove.trajectory import Trajectory
    >>> sc = Scenario(workspace=((0, 0), (4000, 0), (4000, 100), (0, 100)))
    >>> s = RunSummary(sc, Trajectory(), Results("", None, "", "solved", (), (), 0.0))
    >>> round(default_scale(sc, s), 3), default_scale(sc, s, longest=10**6)
    (0.245, 1.0)
    """
    x0, y0, x1, y1 = scenario.bounds()
    scale = min(1.0, longest / max(x1 - x0, y1 - y0, 1e-9))
    for _ in range(200):
        lay = make_layout(scenario, summary, scale, show_clock=show_clock, show_box=show_box)
        if max(lay.width, lay.height) <= longest:
            break
        scale *= 0.98
    return scale


class Rasterizer:
    """Draws frames of one run at one scale; build it once, call `frame(t)` many times.

    `results` are the run's results: they feed the result box, and the checker's
    violations in them flag robots: each subject robot is drawn red for `flag_seconds` from
    the violation's time, and a red cross stays where it happened; robots that never arrive
    turn red at the end of the run. `scale` None picks `default_scale`. `show_clock` and
    `show_box` switch the clock strip and the result box (the terminal view shows both in
    its panel). `dense` forces the thinned-out picture on or off (default: more than
    `DENSE_ROBOTS` robots).
    """

    def __init__(
        self,
        scenario: Scenario,
        trajectory: Trajectory,
        results: Results,
        *,
        scale: float | None = 1.0,
        show_clock: bool = True,
        show_box: bool = True,
        trails: bool = True,
        flag_seconds: float = 1.5,
        dense: bool | None = None,
    ) -> None:
        self.scenario = scenario
        self.trajectory = trajectory
        self.results = results
        self.run_summary = RunSummary(scenario, trajectory, results)
        if scale is None:
            scale = default_scale(
                scenario, self.run_summary, show_clock=show_clock, show_box=show_box
            )
        if not (scale > 0 and math.isfinite(scale)):
            raise ValueError(f"scale must be a positive number, not {scale!r}")
        self.trails = trails
        self.flag_seconds = flag_seconds
        self.robots = scenario.all_robots()
        self.dense = len(self.robots) > DENSE_ROBOTS if dense is None else dense
        self._index = {r.name: i for i, r in enumerate(self.robots)}
        self.violations: tuple[Violation, ...] = tuple(results.violations)
        self._named = {s for v in self.violations for s in v.subjects}
        self._failed = {a.name for a in self.run_summary.arrivals if a.flagged}
        self.layout = make_layout(
            scenario, self.run_summary, scale, show_clock=show_clock, show_box=show_box
        )
        self._check_size(scale)
        self._box_fmt = _box_format(self.run_summary, NAME_CHARS if self.layout.compact else None)
        self._floor = np.zeros((self.layout.height, self.layout.width), dtype=np.bool_)
        self._line_w = max(1, round(2 * scale))
        self._variable: list[tuple[Sequence[Interval], IndexArray, IndexArray, int, int]] = []
        self._side_px = max(1, round(scenario.robot_size * scale))
        self._sprites: dict[tuple[int, int | None, str, int], Frame] = {}
        self._tracks = self.run_summary.tracks
        self._solid_inks = np.array(
            [robot_ink(i, SOLID) for i in range(len(self.robots))], dtype=np.uint8
        )
        self.static = self._static_layer()
        self.static.setflags(write=False)
        self._trail_t, self._trail_flat, self._trail_ink = self._all_trails()
        self._layer = self.static.copy()  # the static layer plus trails up to _layer_k
        self._layer_k = 0
        self._path_cache: dict[str, IndexArray] = {}

    @property
    def arrivals(self) -> tuple[Arrival, ...]:
        """Every robot's arrival, in declaration order (from the results)."""
        return self.run_summary.arrivals

    # -- layout -----------------------------------------------------------------------------

    def _check_size(self, scale: float) -> None:
        """Refuse frames too large to allocate or encode, before any memory is taken."""
        w, h = self.layout.width, self.layout.height
        if w * h <= MAX_FRAME_PIXELS and max(w, h) <= MAX_FRAME_SIDE:
            return
        fit = scale * min(math.sqrt(MAX_FRAME_PIXELS / (w * h)), MAX_FRAME_SIDE / max(w, h))
        raise RobomoveError(
            f"a frame at scale {scale:g} would be {w} x {h} pixels, too large to draw; "
            f"use a scale of at most {math.floor(fit * 100) / 100:g}"
        )

    # -- primitives -------------------------------------------------------------------------

    def _clip_rect(self, c0: int, r0: int, c1: int, r1: int) -> tuple[int, int, int, int]:
        h, w = self.layout.height, self.layout.width
        return (max(c0, 0), max(r0, 0), min(c1, w), min(r1, h))

    def _square_px(self, x: float, y: float, side: float) -> tuple[int, int, int, int]:
        """Pixel rectangle (c0, r0, c1, r1), end exclusive, of the square at world (x, y)."""
        lay = self.layout
        cx, cy = lay.to_px(x, y)
        c0, r0 = round(cx), round(cy)
        c1 = c0 + max(1, round(side * lay.scale))
        r1 = r0 + max(1, round(side * lay.scale))
        return (c0, r0, c1, r1)

    def _line_index(self, p: Point, q: Point, thickness: int) -> IndexArray:
        """Flat indices of the pixels of a thick line between two world points."""
        lay = self.layout
        (pc, pr), (qc, qr) = lay.to_px(*p), lay.to_px(*q)
        # Two samples per pixel of length: floor() of samples exactly 1 px apart can skip one.
        n = max(2, 2 * math.ceil(max(abs(qc - pc), abs(qr - pr))) + 1)
        s = np.linspace(0.0, 1.0, n)
        cols = np.floor(pc + (qc - pc) * s).astype(np.intp)
        rows = np.floor(pr + (qr - pr) * s).astype(np.intp)
        return self._thicken(cols, rows, thickness)

    def _thicken(self, cols: IndexArray, rows: IndexArray, thickness: int) -> IndexArray:
        """Flat indices of a `thickness`-wide square brush at each (col, row), clipped."""
        return self._brush(cols, rows, thickness)[0]

    def _brush(
        self, cols: IndexArray, rows: IndexArray, thickness: int
    ) -> tuple[IndexArray, IndexArray]:
        """(flat pixel indices, index of the sample each pixel came from), in sample order."""
        lo = -(thickness // 2)
        offs = np.arange(lo, lo + thickness, dtype=np.intp)
        n = len(cols)
        cc = np.broadcast_to(cols[:, None, None] + offs[None, None, :], (n, thickness, thickness))
        rr = np.broadcast_to(rows[:, None, None] + offs[None, :, None], (n, thickness, thickness))
        cc, rr = cc.reshape(-1), rr.reshape(-1)
        sample = np.repeat(np.arange(n, dtype=np.intp), thickness * thickness)
        h, w = self.layout.height, self.layout.width
        ok = (cc >= 0) & (cc < w) & (rr >= 0) & (rr < h)
        flat: IndexArray = rr[ok] * w + cc[ok]
        return flat, sample[ok]

    def _sprite(self, fill: int, edge: int | None, label: str, label_ink: int) -> Frame:
        """A robot-sized square: `fill`, a one-pixel `edge` when the square is 8 px or more,
        `label` centred in the largest font size that fits (left out when none does)."""
        key = (fill, edge, label, label_ink)
        cached = self._sprites.get(key)
        if cached is not None:
            return cached
        side = self._side_px
        sprite = np.full((side, side), fill, dtype=np.uint8)
        if edge is not None and side >= 8:  # on tiny squares a border would drown the fill
            sprite[0, :] = sprite[-1, :] = sprite[:, 0] = sprite[:, -1] = edge
        top = 1 if self.dense else self.layout.text_scale
        for ts in range(top, 0, -1) if label else ():
            tw, th = text_size(label, ts)
            if tw <= side - 2 and th <= side - 2:
                draw_text(sprite, label, (side - tw) // 2, (side - th + 1) // 2, label_ink, ts)
                break
        sprite.setflags(write=False)
        self._sprites[key] = sprite
        return sprite

    def _blit(self, canvas: Frame, x: float, y: float, sprite: Frame) -> None:
        """Copy `sprite` with its top-left corner at world (x, y), clipped to the frame."""
        cx, cy = self.layout.to_px(x, y)
        c0, r0 = round(cx), round(cy)
        h, w = sprite.shape
        k0, q0, k1, q1 = self._clip_rect(c0, r0, c0 + w, r0 + h)
        if k0 < k1 and q0 < q1:
            canvas[q0:q1, k0:k1] = sprite[q0 - r0 : q1 - r0, k0 - c0 : k1 - c0]

    def _draw_square(
        self,
        canvas: Frame,
        x: float,
        y: float,
        fill: int,
        edge: int | None,
        label: str,
        label_ink: int,
    ) -> None:
        self._blit(canvas, x, y, self._sprite(fill, edge, label, label_ink))

    # -- static layer -----------------------------------------------------------------------

    def _static_layer(self) -> Frame:
        lay, sc = self.layout, self.scenario
        canvas = np.full((lay.height, lay.width), OUTSIDE, dtype=np.uint8)
        if lay.header:
            canvas[: lay.header, :] = HEADER
        cols = lay.x0 + (np.arange(lay.width, dtype=np.float64) + 0.5 - lay.margin) / lay.scale
        rows = (
            lay.y0
            + (np.arange(lay.height, dtype=np.float64) + 0.5 - lay.margin - lay.header) / lay.scale
        )
        self._floor = _polygon_mask(sc.workspace, cols, rows)
        if lay.header:
            self._floor[: lay.header, :] = False
        canvas[self._floor] = FLOOR
        ws = sc.workspace
        for i in range(len(ws)):
            canvas.flat[self._line_index(ws[i], ws[(i + 1) % len(ws)], self._line_w)] = BOUNDARY
        half = sc.robot_size / 2
        thin = 1 if self.dense else max(1, round(self.layout.scale))
        for robot in self.robots:
            if self.dense and robot.name not in self._failed | self._named:
                continue  # many robots: only the flagged ones keep their straight line
            p = (robot.start[0] + half, robot.start[1] + half)
            q = (robot.goal[0] + half, robot.goal[1] + half)
            canvas.flat[self._line_index(p, q, thin)] = PATH_LINE
        # Start and goal squares go on a scratch layer too, so that frames can lay them back
        # over the trails that pass under them (their numbers stay readable).
        scratch = np.full_like(canvas, 255)
        for i, robot in enumerate(self.robots):
            if self.dense:
                break  # many robots: the trails show where each started
            self._draw_square(
                scratch,
                *robot.start,
                robot_ink(i, TINT),
                robot_ink(i, GOAL),
                robot.name,
                robot_ink(i, GOAL),
            )
        for i, robot in enumerate(self.robots):
            self._draw_square(
                scratch, *robot.goal, robot_ink(i, GOAL), robot_ink(i, SOLID), robot.name, TEXT
            )
        self._marker_idx = np.flatnonzero(scratch != 255).astype(np.intp)
        self._marker_ink = scratch.reshape(-1)[self._marker_idx]
        canvas.flat[self._marker_idx] = self._marker_ink
        variable = self._presence_intervals()
        blocks: list[tuple[str | None, Block]] = [(b.name, b) for b in sc.blocks]
        walls: list[tuple[str | None, Wall]] = [(w.name, w) for w in sc.walls]
        for i, e in enumerate(sc.events):
            if isinstance(e.action, AddBlock):
                blocks.append((e.action.block.name or f"@{i}", e.action.block))
            elif isinstance(e.action, AddWall):
                walls.append((e.action.wall.name or f"@{i}", e.action.wall))
        for key, block in blocks:
            (bx0, by0, bx1, by1) = block.bounds
            c0, r0 = (round(v) for v in lay.to_px(bx0, by0))
            c1, r1 = (round(v) for v in lay.to_px(bx1, by1))
            k0, q0, k1, q1 = self._clip_rect(c0, r0, max(c1, c0 + 1), max(r1, r0 + 1))
            rr, cc = np.mgrid[q0:q1, k0:k1]
            inner = (rr * lay.width + cc).reshape(-1).astype(np.intp)
            edge_mask = (rr == q0) | (rr == q1 - 1) | (cc == k0) | (cc == k1 - 1)
            edge = (rr[edge_mask] * lay.width + cc[edge_mask]).astype(np.intp)
            if key is not None and key in variable:
                self._variable.append((variable[key], inner, edge, BLOCK, BLOCK_EDGE))
            else:
                canvas.flat[inner] = BLOCK
                canvas.flat[edge] = BLOCK_EDGE
        empty = np.zeros(0, dtype=np.intp)
        for key, wall in walls:
            idx = np.concatenate(
                [empty] + [self._line_index(a, b, self._line_w) for a, b in wall.segments()]
            )
            if key is not None and key in variable:
                self._variable.append((variable[key], idx, empty, WALL, WALL))
            else:
                canvas.flat[idx] = WALL
        return canvas

    def _presence_intervals(self) -> dict[str, list[Interval]]:
        """When each event-touched wall or block stands: the trajectory's word, else the events'.

        Keys follow robomove.simulate.obstacle_key: the name, or ``@<event index>`` for an
        unnamed wall or block added by an event. Obstacles missing here stand all along.
        """
        sc = self.scenario
        out: dict[str, list[Interval]] = {k: list(v) for k, v in self.trajectory.obstacles.items()}
        since: dict[str, float] = {}
        derived: dict[str, list[Interval]] = {}
        for name in [w.name for w in sc.walls] + [b.name for b in sc.blocks]:
            if name is not None:
                since[name] = 0.0
        for i, e in enumerate(sc.events):
            act = e.action
            if isinstance(act, (AddWall, AddBlock)):
                item = act.wall if isinstance(act, AddWall) else act.block
                key = item.name if item.name is not None else f"@{i}"
                since[key] = e.time
                derived.setdefault(key, [])
            elif isinstance(act, RemoveObstacle) and act.name in since:
                derived.setdefault(act.name, []).append((since.pop(act.name), e.time))
        for name, start in since.items():
            if name in derived:
                derived[name].append((start, None))
        for name, spans in derived.items():
            out.setdefault(name, spans)
        return out

    def _trail_samples(self, name: str) -> tuple[npt.NDArray[np.float64], IndexArray]:
        """Sample times and flat pixel indices of the robot's centre path, half a pixel apart."""
        track = self.trajectory.tracks.get(name)
        empty_t = np.zeros(0, dtype=np.float64)
        if track is None or not len(track.times) or not self.trails:
            return empty_t, np.zeros(0, dtype=np.intp)
        lay = self.layout
        half = self.scenario.robot_size / 2
        cols = lay.margin + (track.xy[:, 0] + half - lay.x0) * lay.scale
        rows = lay.header + lay.margin + (track.xy[:, 1] + half - lay.y0) * lay.scale
        if len(track.times) == 1:
            cols, rows = np.concatenate([cols, cols]), np.concatenate([rows, rows])
            track = Track(track.name, np.concatenate([track.times, track.times]), track.xy[[0, 0]])
        seg_len = np.hypot(np.diff(cols), np.diff(rows))
        counts = np.maximum(1, np.ceil(2 * seg_len).astype(np.intp))  # two samples per px
        total = int(counts.sum()) + 1
        piece = np.repeat(np.arange(len(counts), dtype=np.intp), counts)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        frac = (np.arange(total - 1, dtype=np.float64) - np.repeat(starts, counts)) / np.repeat(
            counts, counts
        )
        t = track.times
        ts = np.concatenate([t[piece] + (t[piece + 1] - t[piece]) * frac, t[-1:]])
        cs = np.concatenate([cols[piece] + (cols[piece + 1] - cols[piece]) * frac, cols[-1:]])
        rs = np.concatenate([rows[piece] + (rows[piece + 1] - rows[piece]) * frac, rows[-1:]])
        thickness = 1 if self.dense else max(1, round(self.layout.scale))
        flat, sample = self._brush(
            np.floor(cs).astype(np.intp), np.floor(rs).astype(np.intp), thickness
        )
        times = ts[sample]
        # Samples are half a pixel apart: drop each that repeats the pixel just before it
        # (it would only redraw that pixel later), which halves the arrays.
        keep = np.ones(len(flat), dtype=np.bool_)
        keep[1:] = flat[1:] != flat[:-1]
        return times[keep], flat[keep]

    def path_index(self, name: str) -> IndexArray:
        """Flat pixel indices of the whole path robot `name` takes (empty when it has none)."""
        cached = self._path_cache.get(name)
        if cached is not None:
            return cached
        track = self.trajectory.tracks.get(name)
        out = np.zeros(0, dtype=np.intp)
        if track is not None and len(track.times):
            half = self.scenario.robot_size / 2
            pts = [(float(x) + half, float(y) + half) for x, y in track.xy]
            width = max(1, round(self.layout.scale * 2))
            pieces = [self._line_index(p, q, width) for p, q in itertools.pairwise(pts)]
            out = np.unique(np.concatenate([self._line_index(pts[0], pts[0], width), *pieces]))
        self._path_cache[name] = out
        return out

    def _all_trails(self) -> tuple[npt.NDArray[np.float64], IndexArray, Frame]:
        """Every robot's trail samples merged in time order: (times, flat indices, inks)."""
        shade = FAINT if self.dense else TRAIL
        times, flats, inks = [], [], []
        for i, robot in enumerate(self.robots):
            t, flat = self._trail_samples(robot.name)
            times.append(t)
            flats.append(flat)
            inks.append(np.full(len(t), robot_ink(i, shade), dtype=np.uint8))
        if not times:
            return np.zeros(0), np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.uint8)
        t_all = np.concatenate(times)
        order = np.argsort(t_all, kind="stable")
        return t_all[order], np.concatenate(flats)[order], np.concatenate(inks)[order]

    def _trail_layer(self, t: float) -> Frame:
        """The static layer with every trail drawn up to time `t`.

        Kept between calls and extended forward, so successive frames of a playback only
        draw the trail pixels added since the previous one; going back in time rebuilds it.
        """
        k = int(np.searchsorted(self._trail_t, t, side="right"))
        if k < self._layer_k:
            np.copyto(self._layer, self.static)
            self._layer_k = 0
        if k > self._layer_k:
            span = slice(self._layer_k, k)
            self._layer.flat[self._trail_flat[span]] = self._trail_ink[span]
            self._layer_k = k
        return self._layer

    # -- frames -----------------------------------------------------------------------------

    def flagged(self, t: float) -> set[str]:
        """Names of the robots drawn red at time `t`: those a violation names, for
        `flag_seconds` from its time, and at the end of the run those that did not arrive."""
        out: set[str] = set()
        for v in self.violations:
            if v.time <= t < v.time + self.flag_seconds:
                out.update(v.subjects)
        if t >= self.trajectory.end_time:
            out |= self._failed
        return out

    def frame(self, t: float, out: Frame | None = None, *, selected: str | None = None) -> Frame:
        """The picture at simulated time `t` (into `out` when given, to reuse a buffer).

        `selected` names a robot to follow: its whole path and its square are drawn in the
        highlight colour, over everything else.
        """
        layer = self._trail_layer(t)
        if out is None:
            canvas = layer.copy()
        else:
            np.copyto(out, layer)
            canvas = out
        for intervals, inner, edge, ink, edge_ink in self._variable:
            if _present(intervals, t):
                canvas.flat[inner] = ink
                if len(edge):
                    canvas.flat[edge] = edge_ink
        if self.trails and len(self._marker_idx):
            canvas.flat[self._marker_idx] = self._marker_ink
        if selected is not None and selected in self._index:
            canvas.flat[self.path_index(selected)] = SELECTED
        self._draw_crosses(canvas, t)
        flagged = self.flagged(t) if self.violations or self._failed else set()
        pos = self._tracks.at(t)
        if self._side_px < PLAIN_SIDE:
            self._draw_plain_squares(canvas, pos, flagged, selected)
        else:
            for i in np.flatnonzero(pos.present).tolist():
                name = self.robots[i].name
                fill = FLAGGED if name in flagged else robot_ink(i, SOLID)
                if name == selected:
                    fill = SELECTED
                sprite = self._sprite(fill, TEXT, name, LABEL)
                self._blit(canvas, float(pos.x[i]), float(pos.y[i]), sprite)
        if self.layout.header:
            self._draw_clock(canvas, t)
        if self.layout.box is not None:
            self._draw_box(canvas, t)
        return canvas

    def _draw_plain_squares(
        self, canvas: Frame, pos: Positions, flagged: set[str], selected: str | None
    ) -> None:
        """Every present robot as a plain filled square, all at once (squares too small for
        a border or a label: the same pixels `_blit` of their sprites would give)."""
        idx = np.flatnonzero(pos.present)
        if not len(idx):
            return
        fills = self._solid_inks[idx].copy()
        for k, i in enumerate(idx.tolist()):
            name = self.robots[i].name
            if name == selected:
                fills[k] = SELECTED
            elif name in flagged:
                fills[k] = FLAGGED
        lay = self.layout
        c0 = np.rint(lay.margin + (pos.x[idx] - lay.x0) * lay.scale).astype(np.intp)
        r0 = np.rint(lay.header + lay.margin + (pos.y[idx] - lay.y0) * lay.scale).astype(np.intp)
        h, w = canvas.shape
        for dr in range(self._side_px):
            for dc in range(self._side_px):
                rr, cc = r0 + dr, c0 + dc
                ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
                canvas[rr[ok], cc[ok]] = fills[ok]

    def _draw_crosses(self, canvas: Frame, t: float) -> None:
        arm = max(2, round(self.scenario.robot_size * self.layout.scale / 3))
        for v in self.violations:
            if v.time > t:
                continue
            c, r = self.layout.to_px(float(v.where[0]), float(v.where[1]))
            for dc, dr in ((1, 1), (1, -1)):
                cols = np.round(c + dc * np.arange(-arm, arm + 1)).astype(np.intp)
                rows = np.round(r + dr * np.arange(-arm, arm + 1)).astype(np.intp)
                canvas.flat[self._thicken(cols, rows, max(1, round(self.layout.scale)))] = FLAGGED

    def _draw_clock(self, canvas: Frame, t: float) -> None:
        ts = self.layout.text_scale
        draw_text(canvas, f"t = {t:.1f} s", self.layout.margin, 2 * ts, TEXT, ts)

    def box_rows(self, t: float) -> list[BoxLine]:
        """The result box's lines at time `t` (full list or compact, as laid out)."""
        if self.layout.compact:
            return compact_lines(self.run_summary, t, self.layout.box_rows, self._box_fmt)
        return full_lines(self.run_summary, t, self._box_fmt)

    def box_lines(self, t: float) -> list[str]:
        """The result box's text at time `t`."""
        return [line.text for line in self.box_rows(t)]

    def _draw_box(self, canvas: Frame, t: float) -> None:
        assert self.layout.box is not None
        bx, by, bw, bh = self.layout.box
        ts = self.layout.text_scale
        canvas[by : by + bh, bx : bx + bw] = PANEL
        canvas[by, bx : bx + bw] = PANEL_EDGE
        canvas[by + bh - 1, bx : bx + bw] = PANEL_EDGE
        canvas[by : by + bh, bx] = PANEL_EDGE
        canvas[by : by + bh, bx + bw - 1] = PANEL_EDGE
        for n, line in enumerate(self.box_rows(t)):
            y = by + 2 * ts + n * (GLYPH_H + 2) * ts
            if y + GLYPH_H * ts > by + bh:
                break  # the full list at the end of a run with failures: what fits
            draw_text(canvas, line.text, bx + 2 * ts, y, line.ink, ts)

    def summary(self) -> Frame:
        """The final picture: every trail, start, goal and the result box."""
        return self.frame(self.trajectory.end_time)
