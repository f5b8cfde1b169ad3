"""The conflict rule of the 8-connected lattice, derived from the geometry of one step.

Robots step together: every move of a step (straight, diagonal, or a wait) takes the same
time d, since the speed rule bounds each axis separately and a diagonal step is one pitch p
along each axis. Over a step robot a moves from A to A + p * da and robot b from B to
B + p * db, both linearly in t in [0, 1]. Their relative position is
r(t) = (B - A) + t p (db - da), and their squares (side s) overlap with positive area exactly
when ||r(t)||_inf < s for some t. With the offset o = (B - A) / p and w = db - da (integer
vectors) that is

    min over t in [0, 1] of max(|o_x + t w_x|, |o_y + t w_y|)  <  s / p,

`steps_overlap`. The function under the min is convex and piecewise linear, so its minimum
lies at t = 0, t = 1, or where a component is zero or the two components are equal in size;
the test is done there in exact rational arithmetic. Touching (= s / p) is allowed, as the
checker (robomove.verify) allows it. The classic cases fall out of it (doctests below):
two diagonals crossing through one 2 x 2 block collide, a diagonal passing a robot that
stands on a side cell collides unless p >= 2 s, a robot following another in the same
direction (straight or diagonal) never collides, a swap always does.

The broad phase is the footprint (`footprint`): the lattice tiles (the p x p cell whose
top-left corner is a position) that the swept square can reach. A wait covers its tile, a
straight move its two tiles, a diagonal the 2 x 2 block (its two ends and the two side cells).
Since s <= p, the square swept over a step stays in the union of its footprint's tiles, and
two open overlapping regions share an interior point of some tile, so two steps can only
collide when their footprints share a tile; the exact test above decides those.
`conflict_table` tabulates the rule for every offset within two tiles (farther robots cannot
meet: each axis of r changes by at most 2 p over a step, and 3 - 2 >= s / p).
"""

from __future__ import annotations

import functools
from fractions import Fraction

import numpy as np

from robomove.mapf.graph import GridGraph, IntArray
from robomove.mapf.octile import OCTILE, WAIT

__all__ = [
    "REACH",
    "collide",
    "conflict_table",
    "footprint",
    "plan_collisions",
    "ratio_of",
    "steps_overlap",
]

REACH = 2
"""Offsets (in tiles, per axis) up to which two steps can collide."""
_SPAN = 2 * REACH + 1


def steps_overlap(o: tuple[int, int], da: int, db: int, ratio: Fraction) -> bool:
    """Whether robot a (at the origin, moving in direction `da`) and robot b (at offset `o` in
    tiles, moving in direction `db`) overlap during one synchronous step; `ratio` is s / p.

    Directions are robomove.mapf.octile's codes (8 is a wait).

    >>> from robomove.mapf.octile import WAIT
    >>> E, W, S, N, SE, NW, SW, NE = range(8)
    >>> one, half = Fraction(1), Fraction(1, 2)
    >>> steps_overlap((1, 0), SE, SW, one)  # two diagonals crossing in one block
    True
    >>> steps_overlap((1, 0), SE, WAIT, one)  # a diagonal past a robot on a side cell
    True
    >>> steps_overlap((1, 0), SE, WAIT, half)  # ... but not when p = 2 s: they touch at t = 1/2
    False
    >>> steps_overlap((1, 0), SE, E, one)  # a diagonal and a straight move apart: they touch
    False
    >>> steps_overlap((1, 1), SE, SE, one)  # following along a diagonal
    False
    >>> steps_overlap((1, 0), E, E, one), steps_overlap((1, 0), E, S, one)  # a train; a right angle
    (False, True)
    >>> steps_overlap((1, 0), E, S, half)  # right-angle following is safe when p >= 2 s
    False
    >>> steps_overlap((1, 0), E, W, one)  # a swap
    True
    >>> steps_overlap((2, 0), E, W, one), steps_overlap((1, 0), E, WAIT, one)  # into one node
    (True, True)
    >>> steps_overlap((2, 0), E, WAIT, one)  # up to a robot that stays: they touch
    False
    >>> steps_overlap((2, 0), E, W, half)  # head-on into one node collides at any pitch
    True
    >>> steps_overlap((1, 1), E, S, one)  # corners touching all along: apart
    False
    >>> steps_overlap((1, 1), WAIT, NW, one)  # b enters a's node diagonally while a stays
    True
    >>> steps_overlap((2, 2), SE, NW, one)  # diagonals head-on into one node
    True
    """
    ox, oy = o
    ax, ay = OCTILE[da]
    bx, by = OCTILE[db]
    wx, wy = bx - ax, by - ay
    times = {Fraction(0), Fraction(1)}
    if wx:
        times.add(Fraction(-ox, wx))
    if wy:
        times.add(Fraction(-oy, wy))
    if wx != wy:  # o_x + t w_x = o_y + t w_y
        times.add(Fraction(oy - ox, wx - wy))
    if wx != -wy:  # o_x + t w_x = -(o_y + t w_y)
        times.add(Fraction(-ox - oy, wx + wy))
    least = min(max(abs(ox + t * wx), abs(oy + t * wy)) for t in times if 0 <= t <= 1)
    return least < ratio


def ratio_of(size: float, pitch: float) -> Fraction:
    """s / p as an exact fraction of the two floats (the rule needs p >= s).

    >>> ratio_of(20.0, 40.0), ratio_of(12.5, 12.5)
    (Fraction(1, 2), Fraction(1, 1))
    """
    if not 0 < size <= pitch:
        raise ValueError(f"the octile rule needs 0 < robot size <= pitch, got {size}, {pitch}")
    return Fraction(size) / Fraction(pitch)


@functools.cache
def conflict_table(ratio: Fraction) -> tuple[bool, ...]:
    """`steps_overlap` for every offset within `REACH` tiles and every pair of directions:
    entry ``((ox + REACH) * _SPAN + oy + REACH) * 81 + da * 9 + db``, read by `collide`.

    >>> t = conflict_table(Fraction(1))
    >>> len(t), collide(t, 1, 0, 4, 6), collide(t, 1, 1, 4, 4)
    (2025, True, False)
    """
    out: list[bool] = []
    for ox in range(-REACH, REACH + 1):
        for oy in range(-REACH, REACH + 1):
            for da in range(9):
                for db in range(9):
                    out.append(steps_overlap((ox, oy), da, db, ratio))
    return tuple(out)


def collide(table: tuple[bool, ...], ox: int, oy: int, da: int, db: int) -> bool:
    """The tabulated rule: False for offsets beyond `REACH` (they cannot collide)."""
    if abs(ox) > REACH or abs(oy) > REACH:
        return False
    return table[((ox + REACH) * _SPAN + oy + REACH) * 81 + da * 9 + db]


def footprint(col: int, row: int, d: int) -> tuple[tuple[int, int], ...]:
    """The tiles (col, row) that a step from tile (col, row) in direction `d` can reach.

    >>> footprint(3, 4, 8), footprint(3, 4, 0), footprint(3, 4, 7)
    (((3, 4),), ((3, 4), (4, 4)), ((3, 4), (4, 3), (4, 4), (3, 3)))
    """
    dc, dr = OCTILE[d]
    if dc and dr:
        return ((col, row), (col + dc, row + dr), (col + dc, row), (col, row + dr))
    if dc or dr:
        return ((col, row), (col + dc, row + dr))
    return ((col, row),)


def plan_collisions(graph: GridGraph, paths: IntArray, ratio: Fraction) -> list[str]:
    """Every broken rule of an octile plan (T+1, n): steps that are no move of `graph`, and
    pairs of robots whose steps overlap by `steps_overlap` (all pairs, every step: for tests).

    >>> from robomove.mapf.octile import octile_graph
    >>> g = octile_graph(GridGraph.from_free(np.ones((2, 2), dtype=bool)))
    >>> plan_collisions(g, np.array([[0, 1], [3, 2]]), Fraction(1))  # two crossing diagonals
    ['step 0: agents 0 and 1 collide']
    >>> plan_collisions(g, np.array([[0, 3], [1, 3]]), Fraction(1))
    []
    """
    paths = np.asarray(paths, dtype=np.int64)
    nbr = graph.neighbors
    cells = graph.cells.tolist()
    out: list[str] = []
    for t in range(len(paths) - 1):
        dirs: list[int] = []
        for i, (u, v) in enumerate(zip(paths[t].tolist(), paths[t + 1].tolist(), strict=True)):
            hits = np.flatnonzero(nbr[u] == v)
            if u != v and not len(hits):
                out.append(f"step {t}: agent {i}: {u} -> {v} is no move of the graph")
            dirs.append(WAIT if u == v or not len(hits) else int(hits[0]))
        row = paths[t].tolist()
        for i in range(len(row)):
            for j in range(i + 1, len(row)):
                o = (cells[row[j]][0] - cells[row[i]][0], cells[row[j]][1] - cells[row[i]][1])
                if max(abs(o[0]), abs(o[1])) <= REACH and steps_overlap(o, dirs[i], dirs[j], ratio):
                    out.append(f"step {t}: agents {i} and {j} collide")
    return out
