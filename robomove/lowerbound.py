"""The geometric lower bound on the sum of arrival times, in the project's own metric.

Each robot alone, among the walls, blocks and workspace boundary that stand for the whole run,
needs at least its shortest per-axis length ``max(|dx|, |dy|)`` summed over a path, divided by
its speed, to go from its start to its goal; a robot added by an event cannot enter before its
event time. The sum of those figures bounds every plan's sum of arrival times from below.

Shortest paths: the square's free positions form a closed region whose boundary bends only at
obstacle and workspace vertices offset by the square's corners (``v - (0, 0)``, ``v - (S, 0)``,
``v - (0, S)``, ``v - (S, S)``; of a block only the four corners of its copy grown by the
square, the other offsets lie inside it or on its edges). A shortest path under any norm can
be pulled taut onto a polyline that bends only at such vertices (the taut Euclidean path of a
homotopy class is shortest for every norm), so the exact length is the shortest path in the
visibility graph over those vertices, whose edges are the straight moves with a clean swept
square (robomove.anyangle.clearance). When the graph would have more than `MAX_VERTICES`
vertices the bound falls back to the straight per-axis distance ignoring obstacles (weaker,
still valid) and says so.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robomove import geometry
from robomove.anyangle.clearance import StaticWorld
from robomove.model import AddRobot, Block, Point, RemoveObstacle, RemoveRobot, Scenario, Wall

FloatArray = npt.NDArray[np.float64]

MAX_VERTICES = 700
"""Above this many candidate vertices the visibility graph is not built."""

_LINKS_KEPT = 4096

BOUND_KEYS = ("geometric_lower_bound", "lower_bound_method", "quality")
"""The keys `bound_stats` adds to a run's stats."""

__all__ = [
    "BOUND_KEYS",
    "MAX_VERTICES",
    "LowerBound",
    "VisibilityGraph",
    "bound_stats",
    "lower_bound",
]


@dataclass(frozen=True)
class LowerBound:
    """`value`: the bound in seconds (sum over the robots counted); `method`: ``visibility``
    (exact per robot) or ``straight-line`` (the fallback); `per_robot`: each counted robot's
    earliest possible arrival (inf: its goal cannot be reached at all)."""

    value: float
    method: str
    per_robot: dict[str, float]


def _linf(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.abs(a - b).max(axis=-1), dtype=np.float64)


class VisibilityGraph:
    """Shortest per-axis path lengths for one square among fixed walls and blocks."""

    def __init__(
        self,
        polygon: Sequence[Point],
        walls: Sequence[Wall],
        blocks: Sequence[Block],
        size: float,
        *,
        max_vertices: int = MAX_VERTICES,
    ) -> None:
        self.world = StaticWorld(polygon, walls, blocks, size)
        self.size = float(size)
        corners = [p for w in walls for p in w.points] + list(polygon)
        s = self.size
        offsets = np.array([[0.0, 0.0], [s, 0.0], [0.0, s], [s, s]])
        cand = (np.asarray(corners, dtype=np.float64).reshape(-1, 1, 2) - offsets).reshape(-1, 2)
        # a block's square-sized grown copy has just its four corners
        grown = [
            c
            for b in blocks
            for c in (
                (b.bounds[0] - s, b.bounds[1] - s),
                (b.bounds[2], b.bounds[1] - s),
                (b.bounds[0] - s, b.bounds[3]),
                (b.bounds[2], b.bounds[3]),
            )
        ]
        cand = np.unique(np.concatenate([cand, np.asarray(grown).reshape(-1, 2)]), axis=0)
        self.too_big = len(cand) > 4 * max_vertices
        if not self.too_big:
            cand = cand[self._free(cand)]
            self.too_big = len(cand) > max_vertices
        self.vertices: FloatArray = cand if not self.too_big else np.zeros((0, 2))
        self.next = np.zeros((0, 0), dtype=np.int64)
        self._link_cache: dict[tuple[float, float], FloatArray] = {}
        self.dist = self._all_pairs() if not self.too_big else np.zeros((0, 0))

    def _free(self, pts: FloatArray) -> npt.NDArray[np.bool_]:
        w = self.world
        ok = geometry.squares_in_polygon(pts, self.size, self._polygon_of(w))
        ok &= ~geometry.squares_meet_segments(pts, self.size, w.segments)
        if len(w.rects):
            ok &= ~geometry.squares_meet_rects(pts, self.size, w.rects)
        return np.asarray(ok, dtype=np.bool_)

    @staticmethod
    def _polygon_of(world: StaticWorld) -> list[Point]:
        return [(float(x), float(y)) for x, y in world.polygon]

    def _sees(self, src: FloatArray, dst: FloatArray) -> npt.NDArray[np.bool_]:
        """Clean straight moves src[i] -> dst[i], in chunks to bound memory."""
        out = np.zeros(len(src), dtype=np.bool_)
        for lo in range(0, len(src), 4096):
            out[lo : lo + 4096] = self.world.clear(src[lo : lo + 4096], dst[lo : lo + 4096])
        return out

    def _all_pairs(self) -> FloatArray:
        v = self.vertices
        n = len(v)
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        if n > 1:
            i, j = np.triu_indices(n, 1)
            ok = self._sees(v[i], v[j])
            w = _linf(v[i], v[j])
            dist[i[ok], j[ok]] = w[ok]
            dist[j[ok], i[ok]] = w[ok]
        # Floyd-Warshall; next[i, j] is the vertex after i on a shortest path to j
        nxt = np.tile(np.arange(n, dtype=np.int64), (n, 1))
        for k in range(n):
            via = dist[:, k : k + 1] + dist[k : k + 1, :]
            better = via < dist
            dist = np.where(better, via, dist)
            nxt = np.where(better, nxt[:, k : k + 1], nxt)
        self.next = nxt
        return dist

    def _links(self, p: FloatArray) -> FloatArray:
        """Per-axis length from p to each vertex it sees (inf where blocked), remembered for
        the last `_LINKS_KEPT` points asked about."""
        v = self.vertices
        if not len(v):
            return np.zeros(0)
        key = (float(p[0]), float(p[1]))
        hit = self._link_cache.get(key)
        if hit is not None:
            return hit
        ok = self._sees(np.broadcast_to(p, v.shape), v)
        out = np.where(ok, _linf(v, p), np.inf)
        if len(self._link_cache) >= _LINKS_KEPT:
            self._link_cache.clear()
        self._link_cache[key] = out
        return out

    def length(self, p: Point, q: Point) -> float:
        """The shortest per-axis length of a clean path from p to q (inf: none).

        >>> from robomove.model import Wall
        >>> box = [(0, 0), (200, 0), (200, 200), (0, 200)]
        >>> g = VisibilityGraph(box, [Wall(None, ((100, 0), (100, 150)))], [], 20)
        >>> g.length((0, 0), (180, 0))    # 150 down past the wall's end, 20 across, 150 up
        320.0
        >>> g.length((0, 180), (180, 180))  # straight along the bottom
        180.0
        """
        a = np.asarray(p, dtype=np.float64)
        b = np.asarray(q, dtype=np.float64)
        if bool(self.world.clear(a[None], b[None])[0]):
            return float(_linf(a, b))
        if self.too_big or not len(self.vertices):
            return math.inf
        la, lb = self._links(a), self._links(b)
        total = la[:, None] + self.dist + lb[None, :]
        return float(total.min())

    def route(self, p: Point, q: Point) -> list[Point] | None:
        """The corners of a shortest clean path from p to q, both ends included (None: none).

        >>> from robomove.model import Wall
        >>> box = [(0, 0), (200, 0), (200, 200), (0, 200)]
        >>> g = VisibilityGraph(box, [Wall(None, ((100, 0), (100, 150)))], [], 20)
        >>> g.route((0, 0), (180, 0))
        [(0.0, 0.0), (80.0, 150.0), (100.0, 150.0), (100.0, 130.0), (180.0, 0.0)]
        """
        a = np.asarray(p, dtype=np.float64)
        b = np.asarray(q, dtype=np.float64)
        if bool(self.world.clear(a[None], b[None])[0]):
            return [(float(a[0]), float(a[1])), (float(b[0]), float(b[1]))]
        if self.too_big or not len(self.vertices):
            return None
        la, lb = self._links(a), self._links(b)
        total = la[:, None] + self.dist + lb[None, :]
        best = int(np.argmin(total))
        i, j = divmod(best, total.shape[1])
        if not math.isfinite(float(total[i, j])):
            return None
        out = [(float(a[0]), float(a[1]))]
        while True:
            out.append((float(self.vertices[i, 0]), float(self.vertices[i, 1])))
            if i == j:
                break
            i = int(self.next[i, j])
        out.append((float(b[0]), float(b[1])))
        return [pt for k, pt in enumerate(out) if k == 0 or pt != out[k - 1]]


def _standing(scenario: Scenario) -> tuple[tuple[Wall, ...], tuple[Block, ...]]:
    """The top-level walls and blocks no event removes (they stand the whole run)."""
    removed = {e.action.name for e in scenario.events if isinstance(e.action, RemoveObstacle)}
    walls = tuple(w for w in scenario.walls if w.name is None or w.name not in removed)
    blocks = tuple(b for b in scenario.blocks if b.name is None or b.name not in removed)
    return walls, blocks


def lower_bound(scenario: Scenario, *, max_vertices: int = MAX_VERTICES) -> LowerBound:
    """The geometric lower bound of `scenario` (module docstring).

    Robots that an event removes are not counted (they need not arrive).

    >>> from robomove.dsl import parse
    >>> sc = parse('''workspace 200 x 200
    ... wall (100,0) -> (100,150)
    ... robot a (0,0) -> (180,0)
    ... robot b (0,180) -> (180,100) speed 10
    ... at 4 add robot c (0,100) -> (40,120)''')
    >>> lb = lower_bound(sc)
    >>> lb.method, lb.per_robot, lb.value
    ('visibility', {'a': 16.0, 'b': 18.0, 'c': 6.0}, 40.0)
    """
    walls, blocks = _standing(scenario)
    graph, lengths = _graph_of(
        tuple(scenario.workspace), walls, blocks, scenario.robot_size, max_vertices
    )
    method = "straight-line" if graph.too_big else "visibility"
    gone = {e.action.name for e in scenario.events if isinstance(e.action, RemoveRobot)}
    added = {e.action.robot.name for e in scenario.events if isinstance(e.action, AddRobot)}
    per: dict[str, float] = {}
    for r in scenario.all_robots():
        if r.name in gone:
            continue
        if graph.too_big:
            d = max(abs(r.goal[0] - r.start[0]), abs(r.goal[1] - r.start[1]))
        else:
            d = lengths.get((r.start, r.goal), math.nan)
            if math.isnan(d):
                d = lengths[(r.start, r.goal)] = graph.length(r.start, r.goal)
        entry = scenario.entry_time(r.name) if r.name in added else 0.0
        per[r.name] = entry + d / scenario.speed_of(r)
    return LowerBound(math.fsum(per.values()), method, per)


@lru_cache(maxsize=4)
def _graph_of(
    polygon: tuple[Point, ...],
    walls: tuple[Wall, ...],
    blocks: tuple[Block, ...],
    size: float,
    max_vertices: int,
) -> tuple[VisibilityGraph, dict[tuple[Point, Point], float]]:
    """The visibility graph of a world with the lengths asked of it so far: the runs of one
    floor (a scenario replanned as it plays) share them."""
    return VisibilityGraph(polygon, walls, blocks, size, max_vertices=max_vertices), {}


def bound_stats(scenario: Scenario, arrived: Mapping[str, float | None]) -> dict[str, float | str]:
    """The results' figures: ``geometric_lower_bound`` (seconds), ``lower_bound_method`` and,
    when every robot the bound counts arrived (`arrived`: arrival time per robot name),
    ``quality``: the sum of those robots' arrival times over the bound (1 is perfect).

    >>> from robomove.dsl import parse
    >>> sc = parse("workspace 100 x 100\\nrobot a (0,0) -> (60,20)")
    >>> bound_stats(sc, {"a": 4.5})
    {'geometric_lower_bound': 3.0, 'lower_bound_method': 'visibility', 'quality': 1.5}
    """
    lb = lower_bound(scenario)
    out: dict[str, float | str] = {
        "geometric_lower_bound": lb.value,
        "lower_bound_method": lb.method,
    }
    times = [arrived.get(name) for name in lb.per_robot]
    if lb.value > 0 and all(t is not None for t in times):
        out["quality"] = math.fsum(t for t in times if t is not None) / lb.value
    return out
