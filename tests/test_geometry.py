"""Geometry predicates against exact rational oracles built a different way (clipping).

The oracles work in Fractions on integer inputs: the window (a square, or the convex hull of
a moving square's two end positions) clips a segment (Cyrus-Beck) or a polygon
(Sutherland-Hodgman), and the answer is read from the clipped part's midpoint or area.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove import geometry as g

Q = tuple[F, F]

coord = st.integers(-30, 70)
pt = st.tuples(coord, coord)
size = st.integers(1, 30)


def _cross(o: Q, a: Q, b: Q) -> F:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def hull(points: list[Q]) -> list[Q]:
    """Convex hull, counter-clockwise in the y-up sense (monotone chain), collinear dropped."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower: list[Q] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Q] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def square_corners(p: tuple[int, int], s: int) -> list[Q]:
    return [(F(p[0] + dx), F(p[1] + dy)) for dx in (0, s) for dy in (0, s)]


def window(p0: tuple[int, int], p1: tuple[int, int], s: int) -> list[Q]:
    return hull(square_corners(p0, s) + square_corners(p1, s))


def strictly_inside(win: list[Q], q: Q) -> bool:
    n = len(win)
    return all(_cross(win[i], win[(i + 1) % n], q) > 0 for i in range(n))


def clip_segment(win: list[Q], a: Q, b: Q) -> tuple[Q, Q] | None:
    """Cyrus-Beck: the part of segment a-b inside the closed convex window."""
    lo, hi = F(0), F(1)
    n = len(win)
    d = (b[0] - a[0], b[1] - a[1])
    for i in range(n):
        e0, e1 = win[i], win[(i + 1) % n]
        # inside: cross(e0, e1, x) >= 0 ; f(t) = f0 + t * df
        f0 = _cross(e0, e1, a)
        df = (e1[0] - e0[0]) * d[1] - (e1[1] - e0[1]) * d[0]
        if df == 0:
            if f0 < 0:
                return None
        elif df > 0:
            lo = max(lo, -f0 / df)
        else:
            hi = min(hi, -f0 / df)
    if lo > hi:
        return None
    return ((a[0] + lo * d[0], a[1] + lo * d[1]), (a[0] + hi * d[0], a[1] + hi * d[1]))


def oracle_segment_meets(win: list[Q], a: Q, b: Q) -> bool:
    part = clip_segment(win, a, b)
    if part is None:
        return False
    mid = ((part[0][0] + part[1][0]) / 2, (part[0][1] + part[1][1]) / 2)
    return strictly_inside(win, mid)


def clip_polygon(poly: list[Q], win: list[Q]) -> list[Q]:
    """Sutherland-Hodgman: `poly` clipped to the convex window (area is exact)."""
    out = poly
    n = len(win)
    for i in range(n):
        e0, e1 = win[i], win[(i + 1) % n]
        inp, out = out, []
        if not inp:
            break
        for j in range(len(inp)):
            cur, prev = inp[j], inp[j - 1]
            fc, fp = _cross(e0, e1, cur), _cross(e0, e1, prev)
            if fc >= 0:
                if fp < 0:
                    t = fp / (fp - fc)
                    out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
                out.append(cur)
            elif fp >= 0:
                t = fp / (fp - fc)
                out.append((prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1])))
    return out


def area(poly: list[Q]) -> F:
    n = len(poly)
    return (
        abs(
            sum(
                (
                    poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1]
                    for i in range(n)
                ),
                F(0),
            )
        )
        / 2
    )


def fq(p: tuple[int, int]) -> Q:
    return (F(p[0]), F(p[1]))


# ------------------------------------------------------------------ static


@given(pt, size, pt, pt)
def test_square_meets_segment_matches_oracle(p, s, a, b) -> None:
    win = window(p, p, s)
    assert g.square_meets_segment(p, s, a, b) == oracle_segment_meets(win, fq(a), fq(b))


@given(pt, pt, size, pt, pt)
def test_swept_square_meets_segment_matches_oracle(p0, p1, s, a, b) -> None:
    win = window(p0, p1, s)
    assert g.swept_square_meets_segment(p0, p1, s, a, b) == oracle_segment_meets(win, fq(a), fq(b))


@given(pt, pt, size, pt, st.integers(0, 30), st.integers(0, 30))
def test_swept_square_meets_rect_matches_oracle(p0, p1, s, c, w, h) -> None:
    rect = (c[0], c[1], c[0] + w, c[1] + h)
    win = window(p0, p1, s)
    poly = [fq(c), fq((c[0] + w, c[1])), fq((c[0] + w, c[1] + h)), fq((c[0], c[1] + h))]
    expected = area(clip_polygon(poly, win)) > 0
    assert g.swept_square_meets_rect(p0, p1, s, rect) == expected
    if p0 == p1:
        assert g.square_meets_rect(p0, s, rect) == expected


@given(pt, pt, size)
def test_square_overlaps_square_is_positive_area(a, b, s) -> None:
    w = min(a[0], b[0]) + s - max(a[0], b[0])
    h = min(a[1], b[1]) + s - max(a[1], b[1])
    assert g.square_overlaps_square(a, b, s) == (w > 0 and h > 0)


# An L, a U (with a notch the size of a square) and a zig-zag: non-convex workspaces.
POLYGONS: list[list[tuple[int, int]]] = [
    [(0, 0), (100, 0), (100, 40), (40, 40), (40, 100), (0, 100)],
    [(0, 0), (20, 0), (20, 20), (40, 20), (40, 0), (60, 0), (60, 60), (0, 60)],
    [(0, 0), (30, 10), (60, 0), (70, 50), (35, 35), (0, 60)],
]


@given(st.sampled_from(POLYGONS), pt, pt, st.integers(1, 25))
def test_in_polygon_matches_area_oracle(poly, p0, p1, s) -> None:
    pq = [fq(v) for v in poly]
    win = window(p0, p1, s)
    expected = area(clip_polygon(pq, win)) == area(win)
    assert g.swept_square_in_polygon(p0, p1, s, poly) == expected
    win0 = window(p0, p0, s)
    static = area(clip_polygon(pq, win0)) == area(win0)
    assert g.square_in_polygon(p0, s, poly) == static
    assert bool(g.squares_in_polygon([p0], s, poly)[0]) == static


def test_square_in_notch_is_outside() -> None:
    # all four corners lie on the boundary, yet the square fills the notch outside the U
    u = POLYGONS[1]
    assert not g.square_in_polygon((20, 0), 20, u)
    assert g.square_in_polygon((0, 0), 20, u)


@given(pt, pt, pt, pt, size)
def test_moving_squares_overlap_interval(p0, p1, q0, q1, s) -> None:
    span = g.moving_squares_overlap(p0, p1, q0, q1, s)

    def at(t: float) -> bool:
        a = (p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1]))
        b = (q0[0] + t * (q1[0] - q0[0]), q0[1] + t * (q1[1] - q0[1]))
        return g.square_overlaps_square(a, b, s)

    ts = np.linspace(0, 1, 401)
    hits = [t for t in ts if at(float(t))]
    if span is None:
        assert not hits
    else:
        lo, hi = span
        assert 0 <= lo < hi <= 1
        assert at((lo + hi) / 2)
        for t in hits:
            assert lo - 1e-9 <= t <= hi + 1e-9


@given(st.lists(pt, min_size=1, max_size=30), size, st.lists(st.tuples(pt, pt), max_size=5))
@settings(max_examples=50)
def test_vectorised_match_scalar(points, s, segs) -> None:
    arr = np.array(points, dtype=float)
    seg_arr = np.array([[a[0], a[1], b[0], b[1]] for a, b in segs], dtype=float).reshape(-1, 4)
    got = g.squares_meet_segments(arr, s, seg_arr)
    want = [any(g.square_meets_segment(p, s, a, b) for a, b in segs) for p in points]
    assert got.tolist() == want
    rects = [(min(a[0], b[0]), min(a[1], b[1]), max(a[0], b[0]), max(a[1], b[1])) for a, b in segs]
    got_r = g.squares_meet_rects(arr, s, np.array(rects, dtype=float).reshape(-1, 4))
    assert got_r.tolist() == [any(g.square_meets_rect(p, s, r) for r in rects) for p in points]
    for poly in POLYGONS:
        got_p = g.squares_in_polygon(arr, s, poly)
        assert got_p.tolist() == [g.square_in_polygon(p, s, poly) for p in points]


def test_polygon_helpers() -> None:
    assert g.polygon_is_simple(POLYGONS[0])
    assert g.polygon_is_simple(POLYGONS[2])
    assert not g.polygon_is_simple([(0, 0), (10, 0), (10, 10), (10, 0), (0, 10)])  # repeat
    assert not g.polygon_is_simple([(0, 0), (20, 0), (10, 0), (10, 10)])  # folds back
    assert not g.polygon_is_simple([(0, 0), (10, 0), (10, 10), (5, 0), (0, 10)])  # touches
    assert g.polygon_signed_area(POLYGONS[0]) == 100 * 40 + 40 * 60
