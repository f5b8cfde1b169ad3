"""Square, segment, rectangle and polygon predicates with stated boundary semantics.

A robot is an axis-aligned square of side ``size`` whose position ``p`` is its top-left
corner: it covers the closed square [p.x, p.x+size] x [p.y, p.y+size]. Throughout, touching is
allowed and only overlap with positive area (or a wall entering the open interior) counts:

- two robots may share an edge or a corner;
- a wall segment may lie along a robot's edge or touch a corner, but not pass through the
  open interior of the square;
- a block (solid rectangle) may share an edge with a robot but not overlap it with area;
- a robot is inside the workspace when its closed square lies in the closed polygon, so a robot
  may stand with an edge on the workspace boundary.

Moving versions take a square translating linearly from ``p0`` to ``p1`` over one unit of
time; their answer concerns every instant of [0, 1]. The swept region of a translating square
is the convex hull of its two end squares (a hexagon at most); its open interior is exactly the
union of the open squares along the way, which the segment and rectangle tests use.

The segment tests are separating-axis tests built from products and differences only, so for
integer (or dyadic) coordinates of moderate size they are exact: touching is never rounded
into overlap. The checker (robomove.verify) deliberately re-derives its own math instead of
importing this module, so one bug cannot pass both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

Point = tuple[float, float]
Rect = tuple[float, float, float, float]
FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "Point",
    "Rect",
    "moving_squares_overlap",
    "polygon_is_simple",
    "polygon_signed_area",
    "square_in_polygon",
    "square_meets_rect",
    "square_meets_segment",
    "square_overlaps_square",
    "squares_in_polygon",
    "squares_meet_rects",
    "squares_meet_segments",
    "swept_square_in_polygon",
    "swept_square_meets_rect",
    "swept_square_meets_segment",
]


# --------------------------------------------------------------------------- static predicates


def square_overlaps_square(a: Point, b: Point, size: float) -> bool:
    """Whether the squares at `a` and `b` (both of side `size`) overlap with positive area.

    Sharing an edge or a corner is not an overlap.

    >>> square_overlaps_square((0, 0), (10, 0), 20)
    True
    >>> square_overlaps_square((0, 0), (20, 0), 20)   # edge to edge
    False
    >>> square_overlaps_square((0, 0), (20, 20), 20)  # corner to corner
    False
    """
    return abs(a[0] - b[0]) < size and abs(a[1] - b[1]) < size


def _seg_axis_separated(
    dx: float, dy: float, ex: float, ey: float, size: float, ux: float, uy: float
) -> bool:
    """Whether a closed square and a closed segment are weakly separated along ``(ux, uy)``.

    The square is at (dx, dy) relative to the segment's first end; the segment runs from the
    origin to (ex, ey). Weakly separated means their projections overlap in at most one point.
    """
    if ux == 0 and uy == 0:
        return False  # not an axis
    sq = ux * dx + uy * dy
    sq_lo = sq + min(0.0, ux) * size + min(0.0, uy) * size
    sq_hi = sq + max(0.0, ux) * size + max(0.0, uy) * size
    se = ux * ex + uy * ey
    seg_lo, seg_hi = min(0.0, se), max(0.0, se)
    return seg_hi <= sq_lo or sq_hi <= seg_lo


def square_meets_segment(p: Point, size: float, a: Point, b: Point) -> bool:
    """Whether the segment from `a` to `b` meets the OPEN interior of the square at `p`.

    A wall lying along the square's edge or touching a corner does not meet it; a degenerate
    segment (a point) meets it only when the point is strictly inside.

    >>> square_meets_segment((0, 0), 20, (10, -5), (10, 25))   # straight through
    True
    >>> square_meets_segment((0, 0), 20, (0, -5), (0, 25))     # along the left edge
    False
    >>> square_meets_segment((0, 0), 20, (20, 0), (40, -20))   # touches a corner
    False
    >>> square_meets_segment((0, 0), 20, (-10, 10), (0, 10))   # ends on the edge
    False
    >>> square_meets_segment((0, 0), 20, (-10, 10), (1, 10))   # pokes 1 px in
    True
    """
    dx, dy = p[0] - a[0], p[1] - a[1]
    ex, ey = b[0] - a[0], b[1] - a[1]
    for ux, uy in ((1.0, 0.0), (0.0, 1.0), (-ey, ex)):
        if _seg_axis_separated(dx, dy, ex, ey, size, ux, uy):
            return False
    return True


def square_meets_rect(p: Point, size: float, rect: Rect) -> bool:
    """Whether the square at `p` and the rectangle (x0, y0, x1, y1) overlap with positive area.

    Sharing an edge or corner is not an overlap; a degenerate rectangle never overlaps.

    >>> square_meets_rect((0, 0), 20, (10, 10, 50, 50))
    True
    >>> square_meets_rect((0, 0), 20, (20, 0, 50, 50))   # edge to edge
    False
    >>> square_meets_rect((0, 0), 20, (5, 5, 5, 15))     # zero width
    False
    """
    x0, y0, x1, y1 = rect
    w = min(p[0] + size, x1) - max(p[0], x0)
    h = min(p[1] + size, y1) - max(p[1], y0)
    return w > 0 and h > 0


def _point_strictly_in_polygon(x: float, y: float, polygon: Sequence[Point]) -> bool:
    """Crossing-number test; only meaningful for a point not on the boundary."""
    inside = False
    n = len(polygon)
    for i in range(n):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            cross = (x2 - x1) * (y - y1) - (x - x1) * (y2 - y1)
            if (cross > 0) == (y2 > y1):
                inside = not inside
    return inside


def _polygon_edges(polygon: Sequence[Point]) -> list[tuple[Point, Point]]:
    n = len(polygon)
    return [(polygon[i], polygon[(i + 1) % n]) for i in range(n)]


def square_in_polygon(p: Point, size: float, polygon: Sequence[Point]) -> bool:
    """Whether the closed square at `p` lies within the closed simple `polygon`.

    The square may touch the boundary (stand with an edge on it). Why this test is exact: if no
    edge meets the square's open interior, that connected interior lies wholly inside or
    wholly outside the polygon, and its centre decides which.

    >>> L = [(0, 0), (100, 0), (100, 40), (40, 40), (40, 100), (0, 100)]
    >>> square_in_polygon((0, 0), 20, L)      # in the corner, edges on the boundary
    True
    >>> square_in_polygon((20, 20), 20, L)    # corner touching the inner vertex
    True
    >>> square_in_polygon((30, 30), 20, L)    # across the inner corner
    False
    >>> square_in_polygon((60, 60), 20, L)    # in the cut-out part
    False
    """
    for a, b in _polygon_edges(polygon):
        if square_meets_segment(p, size, a, b):
            return False
    return _point_strictly_in_polygon(p[0] + size / 2, p[1] + size / 2, polygon)


def polygon_signed_area(polygon: Sequence[Point]) -> float:
    """The shoelace area: positive when the vertices run counter-clockwise in the usual y-up
    frame, which is clockwise on screen (y down).

    >>> polygon_signed_area([(0, 0), (10, 0), (10, 10), (0, 10)])
    100.0
    >>> polygon_signed_area([(0, 0), (0, 10), (10, 10), (10, 0)])
    -100.0
    """
    total = 0.0
    n = len(polygon)
    for i in range(n):
        x1, y1 = polygon[i]
        x2, y2 = polygon[(i + 1) % n]
        total += x1 * y2 - x2 * y1
    return total / 2


def _orient(a: Point, b: Point, c: Point) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a: Point, b: Point, c: Point) -> bool:
    """Whether c, known collinear with a-b, lies on the closed segment a-b."""
    return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])


def _segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether closed segments a-b and c-d share at least one point."""
    o1, o2 = _orient(a, b, c), _orient(a, b, d)
    o3, o4 = _orient(c, d, a), _orient(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return (
        (o1 == 0 and _on_segment(a, b, c))
        or (o2 == 0 and _on_segment(a, b, d))
        or (o3 == 0 and _on_segment(c, d, a))
        or (o4 == 0 and _on_segment(c, d, b))
    )


def polygon_is_simple(polygon: Sequence[Point]) -> bool:
    """Whether the closed polyline through `polygon` is a simple polygon.

    Simple means: at least three vertices, non-zero area, no repeated vertex, consecutive edges
    meet only at their shared vertex (no folding back) and other edges do not meet at all.

    >>> polygon_is_simple([(0, 0), (10, 0), (10, 10), (0, 10)])
    True
    >>> polygon_is_simple([(0, 0), (10, 10), (10, 0), (0, 10)])   # a bow tie
    False
    >>> polygon_is_simple([(0, 0), (10, 0), (20, 0)])              # no area
    False
    """
    n = len(polygon)
    if n < 3 or len(set(polygon)) != n or polygon_signed_area(polygon) == 0:
        return False
    edges = _polygon_edges(polygon)
    for i in range(n):
        a, b = edges[i]
        for j in range(i + 1, n):
            c, d = edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):
                # adjacent: shared vertex only; collinear and folding back is an overlap
                shared, other_i, other_j = (b, a, d) if j == i + 1 else (a, b, c)
                if _orient(other_i, shared, other_j) == 0 and (
                    _on_segment(shared, other_i, other_j) or _on_segment(shared, other_j, other_i)
                ):
                    return False
                continue
            if _segments_intersect(a, b, c, d):
                return False
    return True


# --------------------------------------------------------------------------- moving predicates


def moving_squares_overlap(
    p0: Point, p1: Point, q0: Point, q1: Point, size: float
) -> tuple[float, float] | None:
    """When two squares moving linearly over [0, 1] (p0 to p1, q0 to q1) overlap with area.

    Returns ``(t_in, t_out)`` with ``0 <= t_in < t_out <= 1``: the squares overlap at every
    instant strictly between them (and at an end of [0, 1] if they already overlap there), or
    None when they never overlap. Passing edge to edge, or corner to corner, is no overlap.

    >>> moving_squares_overlap((0, 0), (40, 0), (40, 0), (0, 0), 20)   # head on
    (0.25, 0.75)
    >>> moving_squares_overlap((0, 0), (40, 0), (0, 20), (40, 20), 20) is None  # side by side
    True
    >>> moving_squares_overlap((0, 0), (20, 20), (20, 0), (0, 20), 20) # cross at the middle
    (0.0, 1.0)
    """
    lo, hi = 0.0, 1.0
    for k in range(2):
        r0 = q0[k] - p0[k]
        v = (q1[k] - q0[k]) - (p1[k] - p0[k])
        if v == 0:
            if not abs(r0) < size:
                return None
            continue
        t1, t2 = (-size - r0) / v, (size - r0) / v
        if t1 > t2:
            t1, t2 = t2, t1
        lo, hi = max(lo, t1), min(hi, t2)
    if lo < hi:
        return (lo, hi)
    return None


def _hull_axis_separated(
    d0x: float,
    d0y: float,
    d1x: float,
    d1y: float,
    size: float,
    seg: Sequence[Point],
    ux: float,
    uy: float,
) -> bool:
    """Weak separation along (ux, uy) of the hull of squares at d0, d1 and the points `seg`."""
    if ux == 0 and uy == 0:
        return False
    c0, c1 = ux * d0x + uy * d0y, ux * d1x + uy * d1y
    lo = min(c0, c1) + min(0.0, ux) * size + min(0.0, uy) * size
    hi = max(c0, c1) + max(0.0, ux) * size + max(0.0, uy) * size
    proj = [ux * x + uy * y for x, y in seg]
    return max(proj) <= lo or hi <= min(proj)


def swept_square_meets_segment(p0: Point, p1: Point, size: float, a: Point, b: Point) -> bool:
    """Whether a square moving linearly from `p0` to `p1` ever has the segment a-b in its OPEN
    interior. Sliding along a wall, or brushing its end with an edge or corner, is clean.

    >>> swept_square_meets_segment((0, 0), (40, 0), 20, (30, -10), (30, 30))  # runs through
    True
    >>> swept_square_meets_segment((0, 0), (40, 0), 20, (0, 20), (60, 20))    # slides along
    False
    >>> swept_square_meets_segment((0, 0), (40, 40), 20, (20, 40), (40, 20))  # thin diagonal
    True
    >>> swept_square_meets_segment((0, 0), (20, 0), 20, (40, 0), (40, 20))    # stops at it
    False
    """
    # work relative to a so that integer inputs stay exact
    d0x, d0y = p0[0] - a[0], p0[1] - a[1]
    d1x, d1y = p1[0] - a[0], p1[1] - a[1]
    seg = ((0.0, 0.0), (b[0] - a[0], b[1] - a[1]))
    mx, my = p1[0] - p0[0], p1[1] - p0[1]
    ex, ey = seg[1]
    for ux, uy in ((1.0, 0.0), (0.0, 1.0), (-my, mx), (-ey, ex)):
        if _hull_axis_separated(d0x, d0y, d1x, d1y, size, seg, ux, uy):
            return False
    return True


def swept_square_meets_rect(p0: Point, p1: Point, size: float, rect: Rect) -> bool:
    """Whether a square moving linearly from `p0` to `p1` ever overlaps the rectangle
    (x0, y0, x1, y1) with positive area. Sliding along its edge is clean; a degenerate
    rectangle never overlaps.

    >>> swept_square_meets_rect((0, 0), (60, 0), 20, (30, 0, 40, 20))   # passes through
    True
    >>> swept_square_meets_rect((0, 0), (60, 0), 20, (30, 20, 40, 40))  # slides along
    False
    >>> swept_square_meets_rect((0, 0), (40, 40), 20, (30, 0, 40, 10))  # grazes its corner
    False
    >>> swept_square_meets_rect((0, 0), (40, 40), 20, (25, 0, 40, 15))  # clips its corner
    True
    """
    x0, y0, x1, y1 = rect
    if not (x0 < x1 and y0 < y1):
        return False
    d0x, d0y = p0[0] - x0, p0[1] - y0
    d1x, d1y = p1[0] - x0, p1[1] - y0
    corners = ((0.0, 0.0), (x1 - x0, 0.0), (0.0, y1 - y0), (x1 - x0, y1 - y0))
    mx, my = p1[0] - p0[0], p1[1] - p0[1]
    for ux, uy in ((1.0, 0.0), (0.0, 1.0), (-my, mx)):
        if _hull_axis_separated(d0x, d0y, d1x, d1y, size, corners, ux, uy):
            return False
    return True


def swept_square_in_polygon(p0: Point, p1: Point, size: float, polygon: Sequence[Point]) -> bool:
    """Whether a square moving linearly from `p0` to `p1` stays within the closed simple
    `polygon` at every instant (touching the boundary is allowed).

    The swept region is convex; it lies in the polygon iff no edge meets its open interior and
    the start square's centre is inside.

    >>> L = [(0, 0), (100, 0), (100, 40), (40, 40), (40, 100), (0, 100)]
    >>> swept_square_in_polygon((0, 0), (80, 0), 20, L)     # along the top arm
    True
    >>> swept_square_in_polygon((0, 80), (80, 0), 20, L)    # cuts the inner corner
    False
    >>> swept_square_in_polygon((0, 80), (20, 0), 20, L)    # up the left arm
    True
    """
    for a, b in _polygon_edges(polygon):
        if swept_square_meets_segment(p0, p1, size, a, b):
            return False
    return _point_strictly_in_polygon(p0[0] + size / 2, p0[1] + size / 2, polygon)


# --------------------------------------------------------------------------- vectorised


def _as_points(points: npt.ArrayLike) -> FloatArray:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


def _squares_meet_one_segment(
    px: FloatArray, py: FloatArray, size: float, a: Point, b: Point
) -> BoolArray:
    """Vectorised square_meets_segment for one segment over many squares."""
    dx, dy = px - a[0], py - a[1]
    ex, ey = b[0] - a[0], b[1] - a[1]
    meets = np.ones(px.shape, dtype=np.bool_)
    for ux, uy in ((1.0, 0.0), (0.0, 1.0), (-ey, ex)):
        if ux == 0 and uy == 0:
            continue
        sq = ux * dx + uy * dy
        sq_lo = sq + (min(0.0, ux) + min(0.0, uy)) * size
        sq_hi = sq + (max(0.0, ux) + max(0.0, uy)) * size
        se = ux * ex + uy * ey
        meets &= ~((max(0.0, se) <= sq_lo) | (sq_hi <= min(0.0, se)))
    return meets


def squares_meet_segments(points: npt.ArrayLike, size: float, segments: npt.ArrayLike) -> BoolArray:
    """For each square (rows of `points`, shape (n, 2)): whether any segment (rows
    (ax, ay, bx, by) of `segments`, shape (m, 4)) meets its open interior. Same semantics as
    square_meets_segment.

    >>> squares_meet_segments([[0, 0], [20, 0], [40, 0]], 20, [[30, -5, 30, 25]]).tolist()
    [False, True, False]
    """
    pts = _as_points(points)
    segs = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    out = np.zeros(len(pts), dtype=np.bool_)
    px, py = pts[:, 0], pts[:, 1]
    for ax, ay, bx, by in segs.tolist():
        out |= _squares_meet_one_segment(px, py, size, (ax, ay), (bx, by))
    return out


def squares_meet_rects(points: npt.ArrayLike, size: float, rects: npt.ArrayLike) -> BoolArray:
    """For each square (rows of `points`): whether it overlaps any rectangle (rows
    (x0, y0, x1, y1) of `rects`) with positive area. Same semantics as square_meets_rect.

    >>> squares_meet_rects([[0, 0], [20, 0], [25, 0]], 20, [[40, 0, 60, 20]]).tolist()
    [False, False, True]
    """
    pts = _as_points(points)
    rs = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    out = np.zeros(len(pts), dtype=np.bool_)
    px, py = pts[:, 0], pts[:, 1]
    for x0, y0, x1, y1 in rs.tolist():
        w = np.minimum(px + size, x1) - np.maximum(px, x0)
        h = np.minimum(py + size, y1) - np.maximum(py, y0)
        out |= (w > 0) & (h > 0)
    return out


def squares_in_polygon(points: npt.ArrayLike, size: float, polygon: Sequence[Point]) -> BoolArray:
    """For each square (rows of `points`): whether its closed square lies within the closed
    simple `polygon`. Same semantics as square_in_polygon.

    >>> L = [(0, 0), (100, 0), (100, 40), (40, 40), (40, 100), (0, 100)]
    >>> squares_in_polygon([[0, 0], [20, 20], [30, 30], [60, 60], [80, 20]], 20, L).tolist()
    [True, True, False, False, True]
    """
    pts = _as_points(points)
    px, py = pts[:, 0], pts[:, 1]
    cx, cy = px + size / 2, py + size / 2
    blocked = np.zeros(len(pts), dtype=np.bool_)
    inside = np.zeros(len(pts), dtype=np.bool_)
    for a, b in _polygon_edges(polygon):
        blocked |= _squares_meet_one_segment(px, py, size, a, b)
        (x1, y1), (x2, y2) = a, b
        crosses = (y1 > cy) != (y2 > cy)
        cross = (x2 - x1) * (cy - y1) - (cx - x1) * (y2 - y1)
        inside ^= crosses & ((cross > 0) == (y2 > y1))
    return inside & ~blocked
