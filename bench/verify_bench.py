"""How long the checker takes on 1,000 robots with 400 pieces each, moving on a lattice.

Each robot walks at random (steps of one cell at full speed, or waits) inside its own 3 x 3
block of lattice cells; blocks are separated by walls along their borders, so robots slide
along walls and along each other's edges (touching, which is clean) without colliding. A
second run adds a few deliberate collisions to time the reporting path; a third, off the
lattice, mixes piece durations from 0.05 s to 50 s.

Usage: python bench/verify_bench.py [--robots N] [--pieces K] [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robomove.model import Robot, Scenario, Wall
from robomove.trajectory import Track, Trajectory
from robomove.verify import verify

SIZE = 20.0
SPEED = 20.0
BLOCK = 3  # cells per side of each robot's private block


def build(n_robots: int, n_pieces: int, rng: np.random.Generator) -> tuple[Scenario, Trajectory]:
    """A lattice scenario and a collision-free trajectory for it."""
    side = int(np.ceil(np.sqrt(n_robots)))
    width = side * BLOCK * SIZE
    # a non-rectangular workspace: the square with a notch cut from its top-right corner
    ws = (
        (0.0, 0.0),
        (width - 2 * SIZE, 0.0),
        (width - 2 * SIZE, SIZE),
        (width, SIZE),
        (width, width),
        (0.0, width),
    )
    walls = []
    for k in range(1, side):
        v = k * BLOCK * SIZE
        walls.append(Wall(f"v{k}", ((v, SIZE), (v, width))))
        walls.append(Wall(f"h{k}", ((0.0, v), (width, v))))
    robots = []
    tracks = {}
    moves = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [0, 0]])
    for i in range(n_robots):
        bx, by = (i % side) * BLOCK, (i // side) * BLOCK
        cell = np.array([bx + 1, by + 1])
        t = 0.0
        times = [t]
        pts = [cell * SIZE]
        for _ in range(n_pieces):
            m = moves[rng.integers(len(moves))]
            nxt = cell + m
            if not (bx <= nxt[0] < bx + BLOCK and by <= nxt[1] < by + BLOCK) or (
                by == 0 and nxt[1] == 0
            ):
                nxt = cell
            dt = SIZE / SPEED if m.any() else float(rng.integers(1, 3))
            t += dt
            cell = nxt
            times.append(t)
            pts.append(cell * SIZE)
        name = str(i)
        start = (float(pts[0][0]), float(pts[0][1]))
        robots.append(Robot(name, start, (float(pts[-1][0]), float(pts[-1][1]))))
        tracks[name] = Track(name, np.array(times), np.array(pts, dtype=np.float64))
    end = max(float(tr.times[-1]) for tr in tracks.values())
    sc = Scenario(
        workspace=ws,
        walls=tuple(walls),
        robots=tuple(robots),
        robot_size_setting=SIZE,
        speed_setting=SPEED,
    )
    return sc, Trajectory(tracks, {}, end)


def build_mixed(
    n_robots: int, n_pieces: int, rng: np.random.Generator
) -> tuple[Scenario, Trajectory]:
    """Off-lattice random walks with piece durations from 0.05 s to 50 s (long waits among
    short steps): the case a single time bucket handles badly."""
    side = 3000.0
    robots, tracks = [], {}
    for i in range(n_robots):
        dt = rng.choice([0.05, 1.0, 50.0], size=n_pieces, p=[0.6, 0.35, 0.05])
        times = np.concatenate([[0.0], np.cumsum(dt)])
        xy = np.cumsum(rng.normal(0, 0.5, size=(n_pieces + 1, 2)), axis=0)
        xy = np.clip(xy + rng.uniform(0, side, 2), 0, side)
        name = str(i)
        robots.append(
            Robot(name, (float(xy[0, 0]), float(xy[0, 1])), (float(xy[-1, 0]), float(xy[-1, 1])))
        )
        tracks[name] = Track(name, times, xy)
    ws = ((0.0, 0.0), (side + SIZE, 0.0), (side + SIZE, side + SIZE), (0.0, side + SIZE))
    sc = Scenario(workspace=ws, robots=tuple(robots), robot_size_setting=SIZE, speed_setting=100.0)
    return sc, Trajectory(tracks, {}, max(float(t.times[-1]) for t in tracks.values()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=1000)
    parser.add_argument("--pieces", type=int, default=400)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    sc, tr = build(args.robots, args.pieces, rng)
    n_pieces = sum(len(t.times) - 1 for t in tr.tracks.values())
    print(f"{args.robots} robots, {n_pieces} pieces, {len(sc.walls)} walls")
    best = float("inf")
    found: list[object] = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        found = list(verify(sc, tr))
        best = min(best, time.perf_counter() - t0)
    print(f"clean run: {best:.3f} s (best of {args.repeat}), {len(found)} violations")
    # break it: shift a tenth of the robots by half a cell so they cross walls and neighbours
    broken = dict(tr.tracks)
    for name in list(broken)[::10]:
        old = broken[name]
        broken[name] = Track(name, old.times, old.xy + np.array([SIZE / 2, 0.0]))
    tr2 = Trajectory(broken, {}, tr.end_time)
    t0 = time.perf_counter()
    found = list(verify(sc, tr2))
    print(f"broken run: {time.perf_counter() - t0:.3f} s, {len(found)} violations")
    sc3, tr3 = build_mixed(args.robots, args.pieces, rng)
    t0 = time.perf_counter()
    found = list(verify(sc3, tr3))
    print(
        f"mixed durations (0.05 s to 50 s pieces, off-lattice): "
        f"{time.perf_counter() - t0:.3f} s, {len(found)} violations"
    )


if __name__ == "__main__":
    main()
