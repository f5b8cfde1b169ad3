"""The 8-connected lattice: the 4-connected moves of a `GridGraph` plus diagonal ones.

Under the per-axis speed rule a diagonal step (one pitch along each axis) takes as long as a
straight one, so on an open floor a diagonal path is up to half as long in steps. A diagonal
move from u to v = u + (dc, dr) passes between the two side cells a = u + (dc, 0) and
b = u + (0, dr). It is a move of the octile graph when the four straight moves round that 2 x 2
block (u-a, a-v, u-b, b-v) are moves of the 4-connected graph and the caller's `clear` test
(the exact swept square, when the pitch exceeds the robot size) passes. When the pitch equals
the robot size that is exact enough: the four squares of the block cover the block, so the
square swept along the diagonal lies in their union, and the straight sweeps cover the seams
between them (docs/planners.md, "Diagonal moves").

Direction codes (dcol, drow), screen coordinates (S is +y): E, W, S, N as in
robomove.mapf.graph, then SE, NW, SW, NE; ``d ^ 1`` is the reverse of d, and `WAIT` (8) is a
wait. ``neighbors[v, d]`` is where the move of direction d leads, -1 where there is none.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robomove.mapf.graph import GridGraph, IntArray

__all__ = ["OCTILE", "WAIT", "octile_graph"]

OCTILE: tuple[tuple[int, int], ...] = (
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (-1, -1),
    (-1, 1),
    (1, -1),
    (0, 0),
)
"""(dcol, drow) of each direction code, the wait `WAIT` last."""
WAIT = 8

# the straight directions that make up each diagonal: (horizontal, vertical)
_PARTS = {4: (0, 2), 5: (1, 3), 6: (1, 2), 7: (0, 3)}


def octile_graph(graph: GridGraph, *, clear: Callable[[int, int], bool] | None = None) -> GridGraph:
    """`graph` with the diagonal moves added: a `GridGraph` whose `neighbors` has 8 columns
    (directions as in the module docstring), the same nodes, cells and index.

    A diagonal u -> v is added when both routes round the block (horizontal then vertical,
    and vertical then horizontal) are moves of `graph` and ``clear(u, v)`` (if given) holds.

    >>> g = GridGraph.from_free(np.ones((2, 2), dtype=bool))
    >>> o = octile_graph(g)
    >>> o.neighbors[0].tolist()  # node 0 at (0, 0): E, S and SE
    [1, -1, 2, -1, 3, -1, -1, -1]
    >>> free = np.array([[True, True], [False, True]])  # (0, 1) is taken: no diagonal 0 -> 2
    >>> octile_graph(GridGraph.from_free(free)).neighbors[0].tolist()
    [1, -1, -1, -1, -1, -1, -1, -1]
    >>> octile_graph(g, clear=lambda u, v: False).neighbors[0].tolist()
    [1, -1, 2, -1, -1, -1, -1, -1]
    """
    nbr4 = graph.neighbors
    n = graph.num_nodes
    out: IntArray = np.full((n, 8), -1, dtype=np.int64)
    out[:, :4] = nbr4
    for d, (h, v) in _PARTS.items():
        a, b = nbr4[:, h], nbr4[:, v]
        ok = (a >= 0) & (b >= 0)
        w1 = np.where(ok, nbr4[np.maximum(a, 0), v], -1)
        w2 = np.where(ok, nbr4[np.maximum(b, 0), h], -1)
        ok &= (w1 >= 0) & (w1 == w2)
        cand = np.flatnonzero(ok)
        if clear is not None:
            keep = [clear(int(u), int(w1[u])) for u in cand.tolist()]
            cand = cand[np.asarray(keep, dtype=bool)]
        out[cand, d] = w1[cand]
    return GridGraph(graph.index, graph.cells, out, graph.right_angle_follow)
