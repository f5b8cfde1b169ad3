"""How the views hold up with many robots: GIF, WebP and APNG reports and terminal playback.

Builds its own warehouse floor: 1200 x 800 px with 40 shelf blocks (8 columns of 5) and N
robots on free cells of the 20 px lattice, starts and goals drawn with a seeded numpy
Generator. Plans it like ``robomove run FLOOR.rmv --refine 0`` (the default planner, no
refinement), then for each size prints the frames, the seconds to render and encode (CPU and
wall), the peak resident memory of a child process that does only that, the file size of
each animation format, and the terminal playback's frame-build rate at 160 x 50 cells.

Run: ``.venv/bin/python bench/views_bench.py [--sizes 30 100 300 1000] [--formats gif apng
webp]``; ``--floor-only N`` prints the floor of N robots as a .rmv file instead.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

FLOOR_W, FLOOR_H = 1200, 800
STEP = 20
SHELF_COLS, SHELF_ROWS = 8, 5
SHELF_W, SHELF_H = 40, 100


def shelves() -> list[tuple[int, int]]:
    """Top-left corners of the 40 shelf blocks: 8 columns of 5, aisles between them."""
    pitch_x, pitch_y = FLOOR_W // SHELF_COLS, FLOOR_H // SHELF_ROWS
    return [
        (
            (c * pitch_x + (pitch_x - SHELF_W) // 2) // STEP * STEP,
            (r * pitch_y + (pitch_y - SHELF_H) // 2) // STEP * STEP,
        )
        for c in range(SHELF_COLS)
        for r in range(SHELF_ROWS)
    ]


def free_cells() -> list[tuple[int, int]]:
    """Top-left corners of the lattice cells a robot may stand on (clear of every shelf)."""
    blocked = set()
    for x, y in shelves():
        for cx in range(x // STEP, (x + SHELF_W) // STEP):
            for cy in range(y // STEP, (y + SHELF_H) // STEP):
                blocked.add((cx, cy))
    return [
        (cx * STEP, cy * STEP)
        for cx in range(FLOOR_W // STEP)
        for cy in range(FLOOR_H // STEP)
        if (cx, cy) not in blocked
    ]


def floor_text(n_robots: int, seed: int = 0) -> str:
    """The .rmv text of the floor with `n_robots` robots (distinct starts, distinct goals)."""
    rng = np.random.default_rng(seed)
    cells = free_cells()
    starts = rng.choice(len(cells), size=n_robots, replace=False)
    goals = rng.choice(len(cells), size=n_robots, replace=False)
    lines = [
        f'title "Warehouse floor, {n_robots} robots"',
        f"workspace {FLOOR_W} x {FLOOR_H}",
        "robot_size 20",
        "speed 20",
        "",
    ]
    for k, (x, y) in enumerate(shelves()):
        lines.append(f"block shelf{k} ({x},{y}) {SHELF_W} x {SHELF_H}")
    lines.append("")
    for i in range(n_robots):
        (sx, sy), (gx, gy) = cells[int(starts[i])], cells[int(goals[i])]
        lines.append(f"robot {i} ({sx},{sy}) -> ({gx},{gy})")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- planning


def plan(n_robots: int, folder: Path, *, time_limit: float) -> tuple[Path, Path, str]:
    """Write the floor of `n_robots` and plan it like ``robomove run FLOOR --refine 0``.

    Returns the scenario file, the trajectory file and a line describing the plan.
    """
    from robomove import dsl
    from robomove.planners import get_planner
    from robomove.results import compute_results
    from robomove.simulate import simulate
    from robomove.verify import verify

    rmv = folder / f"floor{n_robots}.rmv"
    rmv.write_text(floor_text(n_robots))
    scenario = dsl.parse(rmv.read_text(), file=str(rmv))
    c0, w0 = time.process_time(), time.perf_counter()
    outcome = simulate(
        scenario,
        get_planner(scenario.planner, refine=0.0),
        time_limit=time_limit,
        rng=np.random.default_rng(0),
    )
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    results = compute_results(
        scenario, outcome.trajectory, violations=verify(scenario, outcome.trajectory)
    )
    traj = folder / f"floor{n_robots}.json"
    traj.write_text(outcome.trajectory.dumps())
    arrived = sum(r.arrived is not None for r in results.robots)
    line = (
        f"planned with {outcome.planner} (refine 0): {outcome.status}, {arrived}/{n_robots} "
        f"arrived, makespan {results.makespan or 0:.1f} s, "
        f"{'verified' if results.verified else f'{len(results.violations)} violation(s)'}; "
        f"{cpu:.1f} s CPU, {wall:.1f} s wall"
    )
    return rmv, traj, line


# --------------------------------------------------------------------------- measuring


def _load(rmv: Path, traj: Path) -> tuple[Any, Any, Any]:
    from robomove import dsl
    from robomove.results import compute_results
    from robomove.trajectory import Trajectory

    scenario = dsl.parse(rmv.read_text(), file=str(rmv))
    trajectory = Trajectory.loads(traj.read_text())
    return scenario, trajectory, compute_results(scenario, trajectory, violations=[])


def child_animation(kind: str, rmv: Path, traj: Path, out: Path) -> dict[str, Any]:
    """Render and encode one animation with default options; CPU, wall, peak RSS, size."""
    from robomove.render.gif import write_animation

    scenario, trajectory, results = _load(rmv, traj)
    c0, w0 = time.process_time(), time.perf_counter()
    info = write_animation(scenario, trajectory, results, out, format=kind)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return {
        "frames": info.frames,
        "size": f"{info.width} x {info.height}",
        "cpu": cpu,
        "wall": wall,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "mb": info.bytes / 1e6,
    }


def child_play(rmv: Path, traj: Path, frames: int) -> dict[str, Any]:
    """Build `frames` playback screens of 160 x 50 cells (canvas and panel) into a console,
    sweeping the whole run while following one robot; frames per second, CPU and wall."""
    from rich.console import Console

    from robomove.render.terminal import RunInfo, TerminalView

    scenario, trajectory, results = _load(rmv, traj)
    view = TerminalView(scenario, trajectory, results, info=RunInfo("hybrid", 1.0, "solved"))
    playback = view.playback()
    playback.selected = view.summary.arrivals[len(view.summary.arrivals) // 2].name
    sink = io.StringIO()
    console = Console(
        file=sink, width=160, height=50, color_system="truecolor", force_terminal=True
    )
    console.print(view.screen(playback, 160, 50))  # the first screen builds the rasterizer
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    c0, w0 = time.process_time(), time.perf_counter()
    for k in range(frames):
        playback.time = trajectory.end_time * k / frames
        sink.seek(0)
        sink.truncate()
        console.print(view.screen(playback, 160, 50))
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return {
        "fps": frames / wall,
        "cpu": cpu,
        "wall": wall,
        "rss_before": rss_before,
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def in_child(*args: str) -> dict[str, Any]:
    """Run this script's `--child` mode in a fresh process (its own peak RSS)."""
    done = subprocess.run(
        [sys.executable, __file__, "--child", *args], capture_output=True, text=True, check=False
    )
    if done.returncode:
        raise SystemExit(f"child {args} failed:\n{done.stderr}")
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    parser.add_argument("--formats", nargs="*", default=["gif", "apng", "webp"])
    parser.add_argument("--play-frames", type=int, default=200)
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--floor-only", type=int, metavar="N", help="print the floor's .rmv")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.floor_only is not None:
        print(floor_text(args.floor_only), end="")
        return
    if args.child:
        what, *rest = args.child
        if what == "play":
            print(json.dumps(child_play(Path(rest[0]), Path(rest[1]), int(rest[2]))))
        else:
            print(json.dumps(child_animation(what, Path(rest[0]), Path(rest[1]), Path(rest[2]))))
        return
    one, five, _ = os.getloadavg()
    print(f"load: {one:.2f} {five:.2f} (1 and 5 min averages), {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in args.sizes:
            rmv, traj, line = plan(n, folder, time_limit=args.time_limit)
            print(f"\n{n} robots: {line}")
            for kind in args.formats:
                r = in_child(kind, str(rmv), str(traj), str(folder / f"run.{kind}"))
                print(
                    f"  {kind:4}  {r['frames']:5d} frames of {r['size']:>10} px  "
                    f"{r['cpu']:6.1f} s CPU {r['wall']:6.1f} s wall  "
                    f"peak RSS {r['rss_mb']:5.0f} MB  file {r['mb']:6.2f} MB"
                )
            p = in_child("play", str(rmv), str(traj), str(args.play_frames))
            print(
                f"  play  160 x 50 cells, following one robot: {p['fps']:5.1f} frames/s "
                f"({p['cpu']:.2f} s CPU, {p['wall']:.2f} s wall for {args.play_frames}); "
                f"peak RSS {p['rss_before']:.0f} MB after the first screen, "
                f"{p['rss_mb']:.0f} MB at the end"
            )


if __name__ == "__main__":
    main()
