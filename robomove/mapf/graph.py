"""The discrete world: a 4-connected grid graph, plans on it and a solver's result.

Nodes are lattice positions where a robot's square fits; ``neighbors[v, d]`` is the node one
pitch away in direction ``d`` (E, W, S, N; screen coordinates, S is +y) when that move is clear,
else -1. A move is encoded by its direction, a wait by STAY. Plans are arrays of node ids, one
row per time step (row 0 the starts). The rule between two robots' moves is
robomove.mapf.conflict's; the graph carries which variant holds (`right_angle_follow`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Literal, TypeVar

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
_Built = TypeVar("_Built")

E, W, S, N = 0, 1, 2, 3
STAY = 4  # the direction code of a wait
DIRECTIONS: tuple[tuple[int, int], ...] = ((1, 0), (-1, 0), (0, 1), (0, -1))  # (dcol, drow)
MapfStatus = Literal["solved", "infeasible", "timeout", "incomplete"]
# per-node set-up (tables, Python lists for the searches) runs over at most this many nodes
# between looks at the clock: a few milliseconds of work
NODE_CHUNK = 1 << 16


class GraphTimeout(Exception):
    """The deadline passed while a per-node structure of a graph was built (the planners turn
    it into status ``timeout``). Its text names the phase and is the answer's message."""

    def __init__(self, doing: str, nodes: int) -> None:
        super().__init__(
            f"the time limit ran out while {doing} for {nodes:,} lattice positions; "
            "hint: give more time (--time-limit), or make `grid` larger"
        )
        self.doing, self.nodes = doing, nodes


def node_chunks(n: int, *, deadline: float | None, doing: str) -> Iterator[slice]:
    """Slices covering ``range(n)`` in pieces of `NODE_CHUNK`; between two pieces, raises
    GraphTimeout(`doing`, n) once `deadline` (a time.monotonic() value; None: never) has passed.
    The first piece is never refused: a graph of one piece is set up whatever the time.

    >>> [(s.start, s.stop) for s in node_chunks(NODE_CHUNK + 1, deadline=None, doing="x")]
    [(0, 65536), (65536, 65537)]
    >>> [(s.start, s.stop) for s in node_chunks(3, deadline=0.0, doing="x")]  # one piece
    [(0, 3)]
    >>> try:
    ...     list(node_chunks(NODE_CHUNK + 1, deadline=0.0, doing="the table was set up"))
    ... except GraphTimeout as exc:
    ...     print(exc.doing, exc.nodes)
    the table was set up 65537
    """
    for lo in range(0, n, NODE_CHUNK):
        if lo and deadline is not None and time.monotonic() > deadline:
            raise GraphTimeout(doing, n)
        yield slice(lo, min(n, lo + NODE_CHUNK))


def node_rows(table: IntArray, *, deadline: float | None, doing: str) -> list[list[int]]:
    """``table.tolist()`` for a (V, k) per-node table, built piece by piece (`node_chunks`)."""
    out: list[list[int]] = []
    for part in node_chunks(len(table), deadline=deadline, doing=doing):
        out.extend(table[part].tolist())
    return out


@dataclass(eq=False)
class GridGraph:
    """A grid graph over a (rows, cols) lattice.

    `index[r, c]` is the node id of cell (c, r) or -1; `cells[v]` is (col, row) of node v;
    `neighbors[v, d]` as in the module docstring. `right_angle_follow` says whether a robot
    may enter a node that another robot leaves at a right angle in the same step (the rule of
    robomove.mapf.conflict).
    """

    index: IntArray
    cells: IntArray
    neighbors: IntArray
    right_angle_follow: bool = False
    _cache: dict[str, object] = field(default_factory=dict, repr=False)

    @property
    def num_nodes(self) -> int:
        return len(self.cells)

    def cached(self, key: str, kind: type[_Built], build: Callable[[], _Built]) -> _Built:
        """The structure derived from the graph under `key`, built by `build` the first time
        (or when what is stored there is no `kind`) and kept on the graph: the graph does not
        change, so neither does what is derived from it.

        >>> g = GridGraph.from_free(np.ones((1, 2), dtype=bool))
        >>> g.cached("rows", list, g.neighbors.tolist)
        [[1, -1, -1, -1], [-1, 0, -1, -1]]
        >>> g.cached("rows", list, lambda: [])  # kept: not built again
        [[1, -1, -1, -1], [-1, 0, -1, -1]]
        """
        found = self._cache.get(key)
        if isinstance(found, kind):
            return found
        built = build()
        self._cache[key] = built
        return built

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.index.shape
        return (int(rows), int(cols))

    @classmethod
    def from_free(
        cls,
        free: BoolArray,
        *,
        blocked_moves: BoolArray | None = None,
        right_angle_follow: bool = False,
        deadline: float | None = None,
    ) -> GridGraph:
        """Build from a (rows, cols) array of free cells, 4-connected.

        `blocked_moves`, if given, is (rows, cols, 4): True where the move out of that cell in
        that direction is not clear even though both cells are free (a thin wall between them).
        With `deadline`, GraphTimeout once it has passed (looked at every `NODE_CHUNK` nodes).
        """
        free = np.asarray(free, dtype=bool)
        rows, cols = free.shape
        index = np.full((rows, cols), -1, dtype=np.int64)
        rr, cc = np.nonzero(free)
        n = len(rr)
        doing = "the moves between them were listed"
        for part in node_chunks(n, deadline=deadline, doing=doing):
            index[rr[part], cc[part]] = np.arange(part.start, part.stop)
        cells = np.stack([cc, rr], axis=1).astype(np.int64)
        neighbors = np.full((n, 4), -1, dtype=np.int64)
        for part in node_chunks(n, deadline=deadline, doing=doing):
            r, c = rr[part], cc[part]
            for d, (dc, dr) in enumerate(DIRECTIONS):
                nc, nr = c + dc, r + dr
                inside = (nc >= 0) & (nc < cols) & (nr >= 0) & (nr < rows)
                target = np.full(len(r), -1, dtype=np.int64)
                target[inside] = index[nr[inside], nc[inside]]
                if blocked_moves is not None:
                    target[blocked_moves[r, c, d]] = -1
                neighbors[part, d] = target
        return cls(index, cells, neighbors, right_angle_follow)


def move_direction(graph: GridGraph, u: int, v: int) -> int:
    """The direction index of the move u -> v, or -1 for a wait (u == v) or a non-neighbour."""
    if u == v:
        return -1
    hits = np.nonzero(graph.neighbors[u] == v)[0]
    return int(hits[0]) if len(hits) else -1


@dataclass
class MapfResult:
    """The outcome of a discrete solver. `paths` is (T+1, n) node ids, row 0 the starts and,
    when solved, the last row the goals. `failed` lists agents a decoupled solver could not plan.
    """

    status: MapfStatus
    paths: IntArray | None
    failed: tuple[int, ...] = ()
    message: str = ""
    stats: dict[str, float | int | str] = field(default_factory=dict)


def arrivals(paths: IntArray, goals: IntArray) -> IntArray:
    """Per agent of a plan (T+1, n), the step of its final arrival at its goal: one past the
    last step it is away from it, 0 when it never is. Their sum is the plan's sum of costs."""
    away = np.asarray(paths) != np.asarray(goals)[None, :]
    last_away = len(away) - 1 - np.argmax(away[::-1], axis=0)
    return np.where(away.any(axis=0), last_away + 1, 0)
