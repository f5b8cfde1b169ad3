"""Readers for the MovingAI grid benchmark (``.map`` and ``.scen``) and a writer for plans.

Formats as in the benchmark README: a ``.map`` is a header (``type``, ``height``, ``width``,
``map``) then ``height`` lines of ``width`` characters, row 0 on top, cells addressed (x, y) =
(column, row); ``.``, ``G`` and ``S`` are free, every other terrain character (``@``, ``O``,
``T``, ``W``) is blocked. A ``.scen`` starts with ``version 1`` and has one tab-separated line per
agent: bucket, map name, map width, map height, start x, start y, goal x, goal y, optimal
octile length. Malformed files raise `InputFormatError` with the file and line.

The solution writer produces the ``t:(x,y),(x,y),...`` text of Kei18's LaCAM/PIBT tools and
mapf-visualizer (one line per time step, agents in scenario order).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from robomove.errors import Diagnostic, InputFormatError, RobomoveError
from robomove.mapf.graph import GridGraph, IntArray

BoolArray = npt.NDArray[np.bool_]

FREE_TERRAIN = frozenset(".GS")
BLOCKED_TERRAIN = frozenset("@OTW")


@dataclass(frozen=True, eq=False)
class MovingAIMap:
    """A grid map: `free[y, x]` is True where a robot may stand."""

    name: str
    width: int
    height: int
    free: BoolArray

    def __repr__(self) -> str:
        return f"MovingAIMap(name={self.name!r}, width={self.width}, height={self.height})"


@dataclass(frozen=True)
class ScenAgent:
    """One line of a ``.scen`` file: start and goal as (x, y) = (column, row)."""

    bucket: int
    map_name: str
    map_width: int
    map_height: int
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


@dataclass(frozen=True)
class MovingAIScen:
    """A scenario file: its agents in file order (an instance of N agents uses the first N)."""

    name: str
    agents: tuple[ScenAgent, ...]


def _error(
    path: str,
    line_no: int,
    line: str,
    message: str,
    hint: str | None = None,
    *,
    span: tuple[int, int] | None = None,
) -> None:
    """Raise InputFormatError at `line`; `span` (1-based column, width) marks a part of it."""
    column, width = span if span is not None else (1, max(1, len(line)))
    raise InputFormatError(
        [Diagnostic(message, path, line_no, column, source_line=line, width=width, hint=hint)]
    )


def _field_span(raw: str, index: int) -> tuple[int, int]:
    """Column (1-based) and width of the `index`-th whitespace-separated field of `raw`."""
    pos = 0
    for k, text in enumerate(raw.split("\t") if "\t" in raw else raw.split()):
        pos = raw.index(text, pos)
        if k == index:
            stripped = text.strip()
            start = pos + (len(text) - len(text.lstrip()))
            return start + 1, max(1, len(stripped))
        pos += len(text)
    return 1, max(1, len(raw))


def _read_text(path: str | Path) -> tuple[str, list[str]]:
    name = str(path)
    from robomove.fileio import read_bytes  # refuses a file beyond the input limit unread

    try:
        text = read_bytes(path).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFormatError([Diagnostic(f"not a text file ({exc.reason})", name, 1, 1)]) from exc
    except OSError as exc:
        raise RobomoveError(f"cannot read {name}: {exc.strerror or exc}") from exc
    return name, text.splitlines()


def parse_map(text: str, *, name: str = "<map>") -> MovingAIMap:
    """Parse the text of a ``.map`` file (see the module docstring)."""
    return _parse_map_lines(name, text.splitlines())


def read_map(path: str | Path) -> MovingAIMap:
    """Read a ``.map`` file; InputFormatError (file, line) when it is malformed."""
    name, lines = _read_text(path)
    return _parse_map_lines(name, lines)


def _parse_map_lines(name: str, lines: list[str]) -> MovingAIMap:
    header: dict[str, str] = {}
    header_line: dict[str, int] = {}  # 1-based line of each header key, for messages
    i = 0
    while i < len(lines):
        raw = lines[i]
        line = raw.strip()
        i += 1
        if not line:
            continue
        if line == "map":
            break
        parts = line.split()
        key = parts[0]
        if key not in ("type", "height", "width") or len(parts) != 2:
            _error(
                name,
                i,
                raw,
                f"expected a header line 'type T', 'height H', 'width W' or 'map', found {line!r}",
            )
        if key in header:
            _error(name, i, raw, f"the header gives {key!r} twice")
        header[key] = parts[1]
        header_line[key] = i
    else:
        _error(name, max(1, len(lines)), lines[-1] if lines else "", "no 'map' line")
    dims: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in header:
            _error(name, i, lines[i - 1], f"the header has no '{key}' line before 'map'")
        try:
            value = int(header[key])
        except ValueError:
            value = -1
        if value <= 0:
            at = header_line[key]
            _error(
                name, at, lines[at - 1], f"{key} must be a positive integer, found {header[key]!r}"
            )
        dims[key] = value
    height, width = dims["height"], dims["width"]
    from robomove.limits import max_lattice_nodes  # a map is a lattice: the same limit

    if height * width > max_lattice_nodes():
        at = header_line["height"]
        _error(
            name,
            at,
            lines[at - 1],
            f"the map has {height * width:.2g} cells, more than the limit of "
            f"{max_lattice_nodes():.2g} (set ROBOMOVE_MAX_LATTICE_NODES to raise it)",
        )
    body = lines[i : i + height]
    if len(body) < height:
        _error(
            name,
            len(lines),
            lines[-1] if lines else "",
            f"expected {height} rows of the map, found {len(body)}",
        )
    for k, row in enumerate(body):
        row_no = i + k + 1
        if len(row) != width:
            _error(
                name, row_no, row, f"expected {width} characters in map row {k}, found {len(row)}"
            )
        bad = set(row) - FREE_TERRAIN - BLOCKED_TERRAIN
        if bad:
            ch = sorted(bad)[0]
            raise InputFormatError(
                [
                    Diagnostic(
                        f"unknown terrain character {ch!r} in map row {k}",
                        name,
                        row_no,
                        row.index(ch) + 1,
                        source_line=row,
                        hint="terrain is one of . G S (free) and @ O T W (blocked)",
                    )
                ]
            )
    for k in range(i + height, len(lines)):
        if lines[k].strip():
            _error(name, k + 1, lines[k], f"text after the {height} map rows")
    chars = np.array([list(r) for r in body], dtype="<U1").reshape(height, width)
    free = np.isin(chars, list(FREE_TERRAIN))
    return MovingAIMap(Path(name).stem, width, height, free)


def read_scen(path: str | Path) -> MovingAIScen:
    """Read a ``.scen`` file; InputFormatError (file, line) when it is malformed."""
    name, lines = _read_text(path)
    return _parse_scen_lines(name, lines)


def parse_scen(text: str, *, name: str = "<scen>") -> MovingAIScen:
    """Parse the text of a ``.scen`` file (see the module docstring)."""
    return _parse_scen_lines(name, text.splitlines())


# the integer fields of a .scen line (0-based index, name); field 2 is the map's file name
_INT_FIELDS = (
    (0, "bucket"),
    (2, "map width"),
    (3, "map height"),
    (4, "start x"),
    (5, "start y"),
    (6, "goal x"),
    (7, "goal y"),
)


def _parse_scen_lines(name: str, lines: list[str]) -> MovingAIScen:
    if not lines or lines[0].split() != ["version", "1"]:
        _error(
            name,
            1,
            lines[0] if lines else "",
            "expected 'version 1' on the first line",
            hint="this reader knows version 1 of the MovingAI scenario format",
        )
    agents: list[ScenAgent] = []
    for k, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        cols = raw.split("\t") if "\t" in raw else raw.split()
        cols = [c.strip() for c in cols]
        if len(cols) != 9:
            _error(name, k, raw, f"expected 9 tab-separated columns, found {len(cols)}")
        ints: list[int] = []
        for j, label in _INT_FIELDS:
            try:
                ints.append(int(cols[j]))
            except ValueError:
                _error(
                    name,
                    k,
                    raw,
                    f"field {j + 1} ({label}) must be an integer, got {cols[j]!r}",
                    span=_field_span(raw, j),
                )
        try:
            opt = float(cols[8])
        except ValueError:
            _error(
                name,
                k,
                raw,
                f"field 9 (optimal length) must be a number, got {cols[8]!r}",
                span=_field_span(raw, 8),
            )
        bucket, mw, mh, sx, sy, gx, gy = ints
        for label, (x, y) in (("start", (sx, sy)), ("goal", (gx, gy))):
            if not (0 <= x < mw and 0 <= y < mh):
                _error(name, k, raw, f"{label} ({x}, {y}) is outside the {mw} x {mh} map")
        agents.append(ScenAgent(bucket, cols[1], mw, mh, (sx, sy), (gx, gy), opt))
    return MovingAIScen(Path(name).stem, tuple(agents))


def map_to_graph(grid: MovingAIMap, *, standard_rules: bool = False) -> GridGraph:
    """The 4-connected grid graph of a map's free cells. By default robots are as large as a
    cell, so a robot may not follow another at a right angle (``right_angle_follow=False``);
    `standard_rules` allows it (robots at most half a cell: the standard MAPF rules)."""
    return GridGraph.from_free(grid.free, right_angle_follow=standard_rules)


def instance(
    grid: MovingAIMap,
    scen: MovingAIScen,
    agents: int | None = None,
    *,
    standard_rules: bool = False,
) -> tuple[GridGraph, IntArray, IntArray]:
    """(graph, starts, goals) of the first `agents` agents of `scen` on `grid` (node ids),
    under the strict rule or, with `standard_rules`, the standard MAPF rules (map_to_graph).

    RobomoveError when the scenario has too few agents, was made for another map size, or puts
    a start or goal on a blocked cell.
    """
    chosen = scen.agents if agents is None else scen.agents[:agents]
    if agents is not None and (agents < 0 or agents > len(scen.agents)):
        raise RobomoveError(
            f"{scen.name}: asked for {agents} agents but the file has {len(scen.agents)}"
        )
    graph = map_to_graph(grid, standard_rules=standard_rules)
    starts = np.empty(len(chosen), dtype=np.int64)
    goals = np.empty(len(chosen), dtype=np.int64)
    for i, a in enumerate(chosen):
        if (a.map_width, a.map_height) != (grid.width, grid.height):
            raise RobomoveError(
                f"{scen.name}: agent {i} is for a {a.map_width} x {a.map_height} map, "
                f"but {grid.name} is {grid.width} x {grid.height}"
            )
        for label, (x, y), out in (("start", a.start, starts), ("goal", a.goal, goals)):
            v = int(graph.index[y, x])
            if v < 0:
                raise RobomoveError(f"{scen.name}: agent {i}'s {label} ({x}, {y}) is blocked")
            out[i] = v
    return graph, starts, goals


def benchmark_instance(
    folder: str | Path,
    map_name: str,
    agents: int | None = None,
    *,
    scen_id: int = 1,
    standard_rules: bool = False,
) -> tuple[GridGraph, IntArray, IntArray]:
    """`instance` of ``MAP.map`` with ``MAP-random-I.scen`` from a benchmark folder (the
    MovingAI layout), as the bench scripts load their instances."""
    folder = Path(folder)
    grid = read_map(folder / f"{map_name}.map")
    scen = read_scen(folder / f"{map_name}-random-{scen_id}.scen")
    return instance(grid, scen, agents, standard_rules=standard_rules)


def format_solution(graph: GridGraph, paths: IntArray) -> str:
    """The ``t:(x,y),(x,y),...`` text of a plan (T+1, n) of node ids, one line per step."""
    cells = graph.cells[np.asarray(paths)]  # (T+1, n, 2) as (x, y)
    lines = []
    for t, row in enumerate(cells.tolist()):
        lines.append(f"{t}:" + "".join(f"({x},{y})," for x, y in row))
    return "\n".join(lines) + "\n"


def parse_solution(text: str, graph: GridGraph, *, name: str = "<solution>") -> IntArray:
    """Read the ``t:(x,y),...`` text back into a (T+1, n) array of node ids."""
    rows: list[list[int]] = []
    for k, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip():
            continue
        head, sep, rest = raw.partition(":")
        if not sep or not head.strip().isdigit() or int(head) != len(rows):
            _error(name, k, raw, f"expected '{len(rows)}:' at the start of the line")
        row: list[int] = []
        for item in rest.strip().rstrip(",").split("),"):
            item = item.strip().lstrip("(").rstrip(")")
            try:
                x, y = (int(s) for s in item.split(","))
            except ValueError:
                _error(name, k, raw, f"expected (x,y) pairs, found {item!r}")
            rows_, cols_ = graph.shape
            v = int(graph.index[y, x]) if 0 <= x < cols_ and 0 <= y < rows_ else -1
            if v < 0:
                _error(name, k, raw, f"({x},{y}) is not a free cell")
            row.append(v)
        if rows and len(row) != len(rows[0]):
            _error(name, k, raw, f"expected {len(rows[0])} positions, found {len(row)}")
        rows.append(row)
    return np.array(rows, dtype=np.int64).reshape(len(rows), -1)


def write_solution(path: str | Path, graph: GridGraph, paths: IntArray) -> None:
    """Write `format_solution` to `path` atomically."""
    from robomove.fileio import atomic_write_text

    atomic_write_text(Path(path), format_solution(graph, paths))
