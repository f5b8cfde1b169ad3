"""MovingAI maps as robomove scenarios: a grid of cells becomes a rectangle with solid blocks.

One map cell is one robot: a cell (x, y) is the square [x S, (x+1) S] x [y S, (y+1) S] with
S = `robot_size` pixels, and a robot standing on that cell has its top-left corner at
(x S, y S). The workspace is the map's rectangle; the blocked cells are merged into few
axis-aligned blocks so the .rmv file stays small and the geometry stays cheap. With the
default lattice pitch (``grid`` = robot_size) the lattice of the scenario is exactly the set
of free cells, 4-connected, so a plan on the scenario is a plan on the MovingAI instance.

A cell may also be larger than the robot (`cell`, which becomes the pitch ``grid``): the lattice
is the same, and with cells at least twice the robot's side a robot may follow another around a
corner, which makes the conflict rules those of standard MAPF (vertex and swap conflicts only).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from robomove.benchmark import movingai
from robomove.errors import RobomoveError
from robomove.limits import MAX_NUMBER
from robomove.model import DEFAULT_ROBOT_SIZE, Block, Robot, Scenario
from robomove.validate import MIN_ROBOT_SIZE

BoolArray = npt.NDArray[np.bool_]
Cell = tuple[int, int]
Rect = tuple[int, int, int, int]  # (col, row, width, height) in cells


def merge_rectangles(blocked: BoolArray) -> list[Rect]:
    """Partition the True cells of a (rows, cols) array into few axis-aligned rectangles.

    Three cheap partitions are made and the one with the fewest rectangles is kept: a greedy
    one (scanning cells in row-major order, each cell not yet covered starts the larger of
    "grow right, then down" and "grow down, then right"), and the maximal runs of each row
    (or of each column) stacked with identical runs of the next rows. Rectangles never overlap
    and together cover exactly the True cells; there are never more of them than maximal
    runs in the rows. Not minimal in general, but on MovingAI maps a few times fewer
    rectangles than there are blocked runs.

    >>> merge_rectangles(np.array([[1, 1, 0], [1, 1, 0], [0, 0, 1]], dtype=bool))
    [(0, 0, 2, 2), (2, 2, 1, 1)]
    """
    cells = np.asarray(blocked, dtype=bool)
    if cells.ndim != 2:
        raise ValueError("merge_rectangles expects a 2-d array")
    candidates = [
        _greedy_rectangles(cells),
        _stacked_runs(cells),
        [(c, r, w, h) for r, c, h, w in _stacked_runs(cells.T)],
    ]
    return min(candidates, key=len)


def _greedy_rectangles(cells: BoolArray) -> list[Rect]:
    todo = cells.copy()
    cols = todo.shape[1]
    rects: list[Rect] = []
    for flat in np.flatnonzero(todo):
        r, c = divmod(int(flat), cols)
        if not todo[r, c]:
            continue
        # Right first: the run along the row, then rows below while the whole run is free.
        w1 = _run_length(todo[r, c:])
        h1 = _run_length(np.all(todo[r:, c : c + w1], axis=1))
        # Down first: the run down the column, then columns right while the whole run is free.
        h2 = _run_length(todo[r:, c])
        w2 = _run_length(np.all(todo[r : r + h2, c:], axis=0))
        w, h = (w1, h1) if w1 * h1 >= w2 * h2 else (w2, h2)
        todo[r : r + h, c : c + w] = False
        rects.append((c, r, w, h))
    return rects


def _stacked_runs(cells: BoolArray) -> list[Rect]:
    """Each row's maximal runs; a run equal to one in the row above extends its rectangle."""
    rects: list[Rect] = []
    open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> index in rects
    for r in range(cells.shape[0]):
        padded = np.concatenate(([False], cells[r], [False]))
        edges = np.flatnonzero(padded[1:] != padded[:-1])
        runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
        still: dict[tuple[int, int], int] = {}
        for c0, c1 in runs:
            k = open_runs.get((c0, c1))
            if k is None:
                rects.append((c0, r, c1 - c0, 1))
                k = len(rects) - 1
            else:
                c, r0, w, h = rects[k]
                rects[k] = (c, r0, w, h + 1)
            still[(c0, c1)] = k
        open_runs = still
    return rects


def _run_length(line: BoolArray) -> int:
    """How many leading entries of a 1-d boolean array are True."""
    stops = np.flatnonzero(~line)
    return int(stops[0]) if len(stops) else len(line)


def rectangles_mask(rects: Sequence[Rect], shape: tuple[int, int]) -> BoolArray:
    """The cells covered by `rects` (the inverse of `merge_rectangles`, for checking)."""
    out = np.zeros(shape, dtype=bool)
    for c, r, w, h in rects:
        out[r : r + h, c : c + w] = True
    return out


def grid_to_scenario(
    free: BoolArray,
    agents: Sequence[tuple[Cell, Cell]] = (),
    *,
    robot_size: float = DEFAULT_ROBOT_SIZE,
    cell: float | None = None,
    title: str | None = None,
) -> Scenario:
    """A scenario for a grid of free cells (rows, cols) and agents given as (start, goal) cells.

    Cells are (x, y) = (column, row) as in MovingAI files, squares of side `cell` pixels
    (default: the robot size, so a robot fills its cell); a larger cell becomes the lattice
    pitch (``grid``) and a robot stands in its cell's top-left corner. With ``cell >= 2 *
    robot_size`` right-angle following is geometrically safe: the standard MAPF rules. Agents
    become robots named ``0 .. N-1`` in the given order. Raises RobomoveError when an agent's
    start or goal is outside the map or on a blocked cell, or when two agents share a start or
    a goal.
    """
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2 or free.size == 0:
        raise RobomoveError("a map needs at least one row and one column")
    if not robot_size > 0:
        raise RobomoveError(f"robot size must be positive, got {robot_size}")
    if cell is not None and not cell >= robot_size:
        raise RobomoveError(f"a cell ({cell}) must be at least as large as a robot ({robot_size})")
    rows, cols = free.shape
    s = float(robot_size if cell is None else cell)
    # the scenario language's limits (robomove.validate, robomove.limits)
    if robot_size < MIN_ROBOT_SIZE or max(rows, cols) * s > MAX_NUMBER:
        raise RobomoveError(
            f"a robot size of {robot_size:g} px gives a {cols * s:g} x {rows * s:g} workspace: "
            f"robots are at least {MIN_ROBOT_SIZE:g} px and the workspace at most "
            f"{MAX_NUMBER:g} px"
        )
    blocks = tuple(
        Block(None, (c * s, r * s), (w * s, h * s)) for c, r, w, h in merge_rectangles(~free)
    )
    robots: list[Robot] = []
    seen: dict[str, dict[Cell, int]] = {"start": {}, "goal": {}}
    for i, (start, goal) in enumerate(agents):
        for role, (x, y) in (("start", start), ("goal", goal)):
            if not (0 <= x < cols and 0 <= y < rows):
                raise RobomoveError(
                    f"agent {i}: {role} ({x}, {y}) is outside the {cols} x {rows} map"
                )
            if not free[y, x]:
                raise RobomoveError(f"agent {i}: {role} ({x}, {y}) is on a blocked cell")
            other = seen[role].setdefault((x, y), i)
            if other != i:
                raise RobomoveError(f"agents {other} and {i} have the same {role} ({x}, {y})")
        robots.append(Robot(str(i), (start[0] * s, start[1] * s), (goal[0] * s, goal[1] * s)))
    w_px, h_px = cols * s, rows * s
    return Scenario(
        workspace=((0.0, 0.0), (w_px, 0.0), (w_px, h_px), (0.0, h_px)),
        blocks=blocks,
        robots=tuple(robots),
        title=title,
        workspace_size=(w_px, h_px),
        robot_size_setting=float(robot_size),
        grid_setting=None if cell is None or cell == robot_size else s,
        motion_setting="grid",  # like for like with the MovingAI figures: 4-connected moves
    )


def scenario_cells(scenario: Scenario) -> list[tuple[Cell, Cell]]:
    """The (start, goal) cells of an imported scenario's robots, in robot order."""
    s = scenario.grid
    out: list[tuple[Cell, Cell]] = []
    for rb in scenario.robots:
        out.append(
            (
                (round(rb.start[0] / s), round(rb.start[1] / s)),
                (round(rb.goal[0] / s), round(rb.goal[1] / s)),
            )
        )
    return out


def scenario_free(scenario: Scenario) -> BoolArray:
    """The free-cell grid (rows, cols) of an imported scenario: the inverse of the blocks.

    Cells have side ``grid`` (the lattice pitch, by default the robot size) and start at the
    workspace's top-left corner; a cell is blocked when a block covers it.
    """
    s = scenario.grid
    x0, y0, x1, y1 = scenario.bounds()
    cols, rows = round((x1 - x0) / s), round((y1 - y0) / s)
    free = np.ones((rows, cols), dtype=bool)
    for b in scenario.blocks:
        bx0, by0, bx1, by1 = b.bounds
        free[
            round((by0 - y0) / s) : round((by1 - y0) / s),
            round((bx0 - x0) / s) : round((bx1 - x0) / s),
        ] = False
    return free


def import_movingai(
    map_path: str | Path,
    scen_path: str | Path | None = None,
    *,
    agents: int | None = None,
    robot_size: float = DEFAULT_ROBOT_SIZE,
    cell: float | None = None,
) -> Scenario:
    """Read a MovingAI .map (and optionally a .scen) and build the scenario.

    With a .scen, the first `agents` agents (all of them when None) become robots ``0..N-1``.
    Raises InputFormatError for malformed files and RobomoveError when the .scen has fewer
    agents than asked for or was made for a map of another size.
    """
    grid = movingai.read_map(map_path)
    scen = movingai.read_scen(scen_path) if scen_path is not None else None
    return movingai_to_scenario(grid, scen, agents=agents, robot_size=robot_size, cell=cell)


def movingai_to_scenario(
    grid: movingai.MovingAIMap,
    scen: movingai.MovingAIScen | None = None,
    *,
    agents: int | None = None,
    robot_size: float = DEFAULT_ROBOT_SIZE,
    cell: float | None = None,
) -> Scenario:
    """The scenario of a map read by movingai and, optionally, its scen's first agents."""
    title = grid.name
    pairs: list[tuple[Cell, Cell]] = []
    if scen is not None:
        chosen = scen.agents
        if agents is not None:
            if agents < 0:
                raise RobomoveError(f"the number of agents must not be negative, got {agents}")
            if agents > len(chosen):
                raise RobomoveError(
                    f"{scen.name}: asked for {agents} agents but the file has {len(chosen)}"
                )
            chosen = chosen[:agents]
        for i, a in enumerate(chosen):
            if (a.map_width, a.map_height) != (grid.width, grid.height):
                raise RobomoveError(
                    f"{scen.name}: agent {i} is for a {a.map_width} x {a.map_height} map, "
                    f"but {grid.name} is {grid.width} x {grid.height}"
                )
            pairs.append((a.start, a.goal))
        title = f"{grid.name}, {scen.name}, {len(pairs)} agents"
    elif agents:
        raise RobomoveError("a number of agents needs a scenario file")
    if cell is not None and cell != robot_size:
        title += f", robots {robot_size / cell:g} of a cell"
    try:
        return grid_to_scenario(grid.free, pairs, robot_size=robot_size, cell=cell, title=title)
    except RobomoveError as exc:
        if scen is None:
            raise
        # Say which file the agent numbers refer to (agent i is the scen's (i+1)-th entry).
        raise RobomoveError(f"{scen.name}: {exc} (on {grid.name})") from None
