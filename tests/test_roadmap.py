"""The lattice against the geometry: nodes, moves, the conflict rules, legs and anchoring."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove import geometry
from robomove.errors import PlanningError
from robomove.mapf.graph import DIRECTIONS
from robomove.model import Block, Scenario, Wall
from robomove.planners.roadmap import build_lattice, right_angle_follow_is_safe

coord = st.integers(-2, 26).map(lambda k: k * 5.0)  # multiples of 5 px: touching is exact


@st.composite
def worlds(draw: st.DrawFn) -> tuple[Scenario, list[Wall], list[Block]]:
    """A rectilinear workspace (rectangle or L), blocks and walls at any multiple of 5 px
    (oblique walls too), a robot size and a pitch >= size."""
    size = draw(st.sampled_from([10.0, 15.0, 20.0]))
    pitch = size * draw(st.sampled_from([1.0, 1.0, 1.5, 2.0]))
    w = draw(st.integers(4, 24)) * 5.0
    h = draw(st.integers(4, 24)) * 5.0
    if draw(st.booleans()):
        poly: tuple[tuple[float, float], ...] = ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h))
    else:
        cx = draw(st.integers(1, int(w / 5) - 1)) * 5.0
        cy = draw(st.integers(1, int(h / 5) - 1)) * 5.0
        poly = ((0.0, 0.0), (w, 0.0), (w, cy), (cx, cy), (cx, h), (0.0, h))
    blocks = []
    for k in range(draw(st.integers(0, 4))):
        x, y = draw(coord), draw(coord)
        bw, bh = draw(st.integers(1, 6)) * 5.0, draw(st.integers(1, 6)) * 5.0
        blocks.append(Block(f"b{k}", (x, y), (bw, bh)))
    walls = []
    for k in range(draw(st.integers(0, 4))):
        a = (draw(coord), draw(coord))
        kind = draw(st.sampled_from(["h", "v", "any"]))
        if kind == "h":
            b = (a[0] + draw(st.integers(1, 8)) * 5.0, a[1])
        elif kind == "v":
            b = (a[0], a[1] + draw(st.integers(1, 8)) * 5.0)
        else:
            b = (draw(coord), draw(coord))
            if b == a:
                b = (a[0] + 5.0, a[1] + 5.0)
        walls.append(Wall(f"w{k}", (a, b)))
    sc = Scenario(workspace=poly, robot_size_setting=size, grid_setting=pitch)
    return sc, walls, blocks


def _square_free(
    sc: Scenario, walls: list[Wall], blocks: list[Block], p: tuple[float, float]
) -> bool:
    s = sc.robot_size
    if not geometry.square_in_polygon(p, s, sc.workspace):
        return False
    if any(geometry.square_meets_rect(p, s, b.bounds) for b in blocks):
        return False
    return not any(
        geometry.square_meets_segment(p, s, a, b) for w in walls for a, b in w.segments()
    )


def _move_clear(
    sc: Scenario,
    walls: list[Wall],
    blocks: list[Block],
    p: tuple[float, float],
    q: tuple[float, float],
) -> bool:
    s = sc.robot_size
    if not geometry.swept_square_in_polygon(p, q, s, sc.workspace):
        return False
    if any(geometry.swept_square_meets_rect(p, q, s, b.bounds) for b in blocks):
        return False
    return not any(
        geometry.swept_square_meets_segment(p, q, s, a, b) for w in walls for a, b in w.segments()
    )


@pytest.mark.slow
@settings(max_examples=60)
@given(worlds())
def test_nodes_and_moves_agree_with_the_scalar_geometry(
    world: tuple[Scenario, list[Wall], list[Block]],
) -> None:
    sc, walls, blocks = world
    lat = build_lattice(sc, walls, blocks)
    g = sc.grid
    graph = lat.graph
    x0, y0, x1, y1 = sc.bounds()
    for kx in range(int(x0 // g) - 1, int(x1 // g) + 2):
        for ky in range(int(y0 // g) - 1, int(y1 // g) + 2):
            p = (kx * g, ky * g)
            v = lat.node_of_cell(kx, ky)
            assert (v >= 0) == _square_free(sc, walls, blocks, p), p
            if v < 0:
                continue
            assert lat.position(v) == p
            for d, (dc, dr) in enumerate(DIRECTIONS):
                q = ((kx + dc) * g, (ky + dr) * g)
                w = lat.node_of_cell(kx + dc, ky + dr)
                expected = w >= 0 and _move_clear(sc, walls, blocks, p, q)
                assert (int(graph.neighbors[v, d]) >= 0) == expected, (p, q)
                if expected:
                    assert int(graph.neighbors[v, d]) == w
    assert graph.right_angle_follow == (sc.grid >= 2 * sc.robot_size)


@given(st.floats(1.0, 50.0), st.floats(1.0, 4.0))
def test_right_angle_following_overlaps_exactly_when_pitch_below_twice_the_size(
    size: float, ratio: float
) -> None:
    pitch = size * ratio
    # leader leaves v=(0,0) eastward; follower enters v from the north, both over one step
    hit = geometry.moving_squares_overlap((0, 0), (pitch, 0), (0, -pitch), (0, 0), size)
    assert (hit is None) == right_angle_follow_is_safe(pitch, size)
    if hit is not None:  # the overlap is the interval ((p - s)/p, s/p), around the middle
        assert hit[0] == pytest.approx((pitch - size) / pitch)
        assert hit[1] == pytest.approx(size / pitch)


@given(st.floats(1.0, 50.0), st.floats(1.0, 4.0))
def test_same_direction_following_never_overlaps(size: float, ratio: float) -> None:
    pitch = size * ratio
    assert geometry.moving_squares_overlap((0, 0), (pitch, 0), (-pitch, 0), (0, 0), size) is None
    # and a swap always does
    assert geometry.moving_squares_overlap((0, 0), (pitch, 0), (pitch, 0), (0, 0), size)


edge = st.tuples(st.integers(-3, 3), st.integers(-3, 3), st.integers(-1, 3))  # (x, y, dir or wait)


@given(edge, edge, st.floats(0, 1), st.floats(0, 1), st.sampled_from([1.0, 1.3, 2.0]))
def test_robots_on_node_disjoint_edges_never_overlap(
    a: tuple[int, int, int], b: tuple[int, int, int], fa: float, fb: float, ratio: float
) -> None:
    """Whatever their timing: two robots each somewhere on a lattice edge (or on a node) whose
    edges share no node are at least a pitch apart, so squares of size <= pitch never overlap."""
    size = 20.0
    pitch = size * ratio

    def nodes(e: tuple[int, int, int]) -> list[tuple[int, int]]:
        x, y, d = e
        if d < 0:
            return [(x, y)]
        dx, dy = DIRECTIONS[d]
        return [(x, y), (x + dx, y + dy)]

    na, nb = nodes(a), nodes(b)
    if set(na) & set(nb):
        return  # they share a node: that is what the conflict rules are about

    def at(ns: list[tuple[int, int]], f: float) -> tuple[float, float]:
        (x0, y0), (x1, y1) = ns[0], ns[-1]
        return ((x0 + f * (x1 - x0)) * pitch, (y0 + f * (y1 - y0)) * pitch)

    assert not geometry.square_overlaps_square(at(na, fa), at(nb, fb), size)


def test_thin_walls_cut_moves_but_not_nodes() -> None:
    sc = Scenario(workspace=((0, 0), (100, 0), (100, 40), (0, 40)))
    lat = build_lattice(sc, [Wall("w", ((40, 0), (40, 20)))], [])
    a, b = lat.node_at((20, 0)), lat.node_at((40, 0))
    assert a >= 0 and b >= 0
    assert b not in lat.graph.neighbors[a].tolist()
    c = lat.node_at((20, 20))
    assert lat.node_at((40, 20)) in lat.graph.neighbors[c].tolist()


def test_lattice_is_cached_per_obstacle_set() -> None:
    sc = Scenario(workspace=((0, 0), (100, 0), (100, 40), (0, 40)))
    blocks = [Block("b", (40, 0), (20, 20))]
    one = build_lattice(sc, [], blocks)
    assert build_lattice(sc, [], list(blocks)) is one
    assert build_lattice(sc, [], []) is not one


@pytest.mark.slow
def test_large_map_with_thousands_of_blocks() -> None:
    rng = np.random.default_rng(0)
    side = 20.0
    blocks = [
        Block(
            None,
            (float(rng.integers(0, 256)) * side, float(rng.integers(0, 257)) * side),
            (side * int(rng.integers(1, 4)), side),
        )
        for _ in range(3000)
    ]
    sc = Scenario(workspace=((0, 0), (256 * side, 0), (256 * side, 257 * side), (0, 257 * side)))
    lat = build_lattice(sc, [], blocks)
    assert lat.graph.shape == (257, 256)
    # spot-check against the scalar geometry
    for v in rng.integers(0, lat.graph.num_nodes, 200).tolist():
        p = lat.position(v)
        assert not any(geometry.square_meets_rect(p, side, b.bounds) for b in blocks)


def test_anchor_joins_off_lattice_points_by_a_clear_leg() -> None:
    sc = Scenario(workspace=((0, 0), (200, 0), (200, 200), (0, 200)))
    # a wall that cuts the node at (40, 20), and a chip that only a diagonal leg sweeps
    walls = [Wall("v", ((40, 30), (60, 30))), Wall("chip", ((62, 5), (66, 7)))]
    lat = build_lattice(sc, walls, [])
    assert lat.position(lat.anchor("r", (49, 49), "start")) == (40.0, 40.0)
    assert lat.position(lat.anchor("r", (50, 50), "start")) == (60.0, 60.0)  # halves round up
    assert lat.position(lat.anchor("r", (40, 40), "start")) == (40.0, 40.0)
    with pytest.raises(PlanningError, match=r"robot r: its start \(45, 10\).*not free.*`grid`"):
        lat.anchor("r", (45, 10), "start")
    assert lat.node_at((40, 0)) >= 0 and not lat.leg_clear((49, 9), (40, 0))
    with pytest.raises(PlanningError, match=r"robot q: the straight leg from its goal \(49, 9\)"):
        lat.anchor("q", (49, 9), "goal")  # to (40, 0): both ends clear, the leg is not
