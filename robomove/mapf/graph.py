"""The discrete world of the lattice planners: a 4-connected grid graph and its conflict rules.

Nodes are lattice positions where a robot's square fits; ``neighbors[v, d]`` is the node one
pitch away in direction ``d`` (E, W, S, N; screen coordinates, S is +y) when that move is clear,
else -1. Plans are arrays of node ids, one row per time step (row 0 the starts).

Conflict rules for robots that all step at once (derived in docs/planners.md): with pitch p and
robot side s (p >= s), two robots only interact through shared nodes, and a step is valid when
- no two robots end at one node (vertex conflict);
- no two robots swap nodes (edge conflict);
- a robot entering a node that another robot is leaving moves in the same direction as it,
  unless p >= 2 s (at right angles the squares overlap halfway through the step when p < 2 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

E, W, S, N = 0, 1, 2, 3
DIRECTIONS: tuple[tuple[int, int], ...] = ((1, 0), (-1, 0), (0, 1), (0, -1))  # (dcol, drow)
MapfStatus = Literal["solved", "infeasible", "timeout", "incomplete"]


@dataclass(eq=False)
class GridGraph:
    """A grid graph over a (rows, cols) lattice.

    `index[r, c]` is the node id of cell (c, r) or -1; `cells[v]` is (col, row) of node v;
    `neighbors[v, d]` as in the module docstring. `right_angle_follow` says whether a robot
    may enter a node that another robot leaves at a right angle in the same step.
    """

    index: IntArray
    cells: IntArray
    neighbors: IntArray
    right_angle_follow: bool = False
    _cache: dict[str, object] = field(default_factory=dict, repr=False)

    @property
    def num_nodes(self) -> int:
        return len(self.cells)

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
    ) -> GridGraph:
        """Build from a (rows, cols) array of free cells, 4-connected.

        `blocked_moves`, if given, is (rows, cols, 4): True where the move out of that cell in
        that direction is not clear even though both cells are free (a thin wall between them).
        """
        free = np.asarray(free, dtype=bool)
        rows, cols = free.shape
        index = np.full((rows, cols), -1, dtype=np.int64)
        rr, cc = np.nonzero(free)
        index[rr, cc] = np.arange(len(rr))
        cells = np.stack([cc, rr], axis=1).astype(np.int64)
        neighbors = np.full((len(rr), 4), -1, dtype=np.int64)
        for d, (dc, dr) in enumerate(DIRECTIONS):
            nc, nr = cc + dc, rr + dr
            inside = (nc >= 0) & (nc < cols) & (nr >= 0) & (nr < rows)
            target = np.full(len(rr), -1, dtype=np.int64)
            target[inside] = index[nr[inside], nc[inside]]
            if blocked_moves is not None:
                target[blocked_moves[rr, cc, d]] = -1
            neighbors[:, d] = target
        return cls(index, cells, neighbors, right_angle_follow)


def move_direction(graph: GridGraph, u: int, v: int) -> int:
    """The direction index of the move u -> v, or -1 for a wait (u == v) or a non-neighbour."""
    if u == v:
        return -1
    hits = np.nonzero(graph.neighbors[u] == v)[0]
    return int(hits[0]) if len(hits) else -1


def step_violations(graph: GridGraph, prev: IntArray, nxt: IntArray) -> list[str]:
    """Every broken rule of one synchronous step ``prev -> nxt`` (empty when valid)."""
    prev = np.asarray(prev)
    nxt = np.asarray(nxt)
    out: list[str] = []
    n = len(prev)
    for i in range(n):
        u, v = int(prev[i]), int(nxt[i])
        if u != v and move_direction(graph, u, v) < 0:
            out.append(f"agent {i}: {u} -> {v} is not a move of the graph")
    uniq, counts = np.unique(nxt, return_counts=True)
    for v in uniq[counts > 1]:
        out.append(f"vertex conflict at node {int(v)}: agents {np.nonzero(nxt == v)[0].tolist()}")
    where_prev = {int(u): i for i, u in enumerate(prev)}
    for i in range(n):
        u, v = int(prev[i]), int(nxt[i])
        if u == v:
            continue
        j = where_prev.get(v)
        if j is None or j == i:
            continue
        if int(nxt[j]) == v:
            continue  # j stays: already a vertex conflict
        if int(nxt[j]) == u:
            out.append(f"swap between agents {i} and {j}")
            continue
        if not graph.right_angle_follow and move_direction(graph, u, v) != move_direction(
            graph, v, int(nxt[j])
        ):
            out.append(f"agent {i} follows agent {j} at a right angle into node {v}")
    return out


def plan_violations(graph: GridGraph, paths: IntArray) -> list[str]:
    """Every broken rule of a whole plan (T+1, n): each step checked with `step_violations`."""
    out: list[str] = []
    for t in range(len(paths) - 1):
        out.extend(f"step {t}: {m}" for m in step_violations(graph, paths[t], paths[t + 1]))
    return out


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


def fast_plan_violations(graph: GridGraph, paths: IntArray) -> list[str]:
    """The same list as `plan_violations`, found with numpy one step at a time.

    Each step is screened with array operations (moves of the graph, vertex conflicts, swaps
    and right-angle following); only the steps that fail the screen are explained by
    `step_violations`, so the messages are exactly those of `plan_violations`. Use it for big
    plans (a thousand agents over hundreds of steps).
    """
    paths = np.asarray(paths, dtype=np.int64)
    if paths.ndim != 2:
        return [f"a plan is a (T+1, n) array, got shape {paths.shape}"]
    steps, n = paths.shape
    if steps < 2 or n == 0:
        return []
    nbr = graph.neighbors
    n_nodes = graph.num_nodes
    if np.any((paths < 0) | (paths >= n_nodes)):
        bad = np.argwhere((paths < 0) | (paths >= n_nodes))[0]
        return [
            f"step {int(bad[0])}: agent {int(bad[1])} is at {int(paths[tuple(bad)])}, "
            "not a node of the graph"
        ]
    occ = np.full(n_nodes, -1, dtype=np.int64)
    agents = np.arange(n)
    out: list[str] = []
    for t in range(steps - 1):
        prev, nxt = paths[t], paths[t + 1]
        moved = prev != nxt
        match = nbr[prev] == nxt[:, None]
        direction = np.where(moved, np.argmax(match, axis=1), -1)
        bad = bool(np.any(moved & ~match.any(axis=1)))
        if not bad:
            bad = len(np.unique(nxt)) != n
        if not bad:
            occ[prev] = agents
            j = occ[nxt]
            occ[prev] = -1
            follow = moved & (j >= 0) & (j != agents)
            if np.any(follow):
                jj = j[follow]
                dj = direction[jj]
                di = direction[follow]
                swap = nxt[jj] == prev[follow]
                if graph.right_angle_follow:
                    bad = bool(np.any(swap | (dj < 0)))
                else:
                    bad = bool(np.any(swap | (dj != di)))
        if bad:
            out.extend(f"step {t}: {m}" for m in step_violations(graph, prev, nxt))
    return out


def arrivals(paths: IntArray, goals: IntArray) -> IntArray:
    """Per agent of a plan (T+1, n), the step of its final arrival at its goal: one past the
    last step it is away from it, 0 when it never is. Their sum is the plan's sum of costs."""
    away = np.asarray(paths) != np.asarray(goals)[None, :]
    last_away = len(away) - 1 - np.argmax(away[::-1], axis=0)
    return np.where(away.any(axis=0), last_away + 1, 0)
