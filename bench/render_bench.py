"""How fast the views are: GIF encoding and terminal rendering.

GIF: 300 frames of about 600 x 400 pixels with 10 robots (target: 0.6 s of CPU or less to
encode).
Terminal: the full playback screen (canvas and panel) of 30 robots rendered into a
160 x 50 truecolor console (target: 25 frames per second or more, sustained).

Run: ``.venv/bin/python bench/render_bench.py``. The robots walk random lattice paths made
with a seeded numpy Generator, so every run draws the same pictures.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console

from robomove.model import Robot, Scenario
from robomove.render.gif import encode_gif, frame_schedule, write_gif
from robomove.render.raster import Rasterizer
from robomove.render.terminal import Playback, RunInfo, TerminalView
from robomove.results import compute_results
from robomove.trajectory import Track, Trajectory

STEP = 20.0


def bench_run(
    n_robots: int, rng: np.random.Generator, *, width: float = 590.0, height: float = 374.0
) -> tuple[Scenario, Trajectory]:
    """An L-shaped workspace with robots taking random lattice walks of one move a second."""
    cut_x, cut_y = width * 0.7, height * 0.5
    ws = ((0.0, 0.0), (width, 0.0), (width, cut_y), (cut_x, cut_y), (cut_x, height), (0.0, height))
    cols, rows = int(cut_x // STEP) - 1, int(height // STEP) - 1
    cells = rng.choice(cols * rows, size=2 * n_robots, replace=False)
    robots, tracks = [], {}
    for i in range(n_robots):
        c, r = divmod(int(cells[i]), rows)
        gc, gr = divmod(int(cells[n_robots + i]), rows)
        start = (c * STEP + STEP, r * STEP + STEP)
        robots.append(Robot(str(i), start, (gc * STEP + STEP, gr * STEP + STEP), priority=i % 3))
        pts = [start]
        for _ in range(29):
            x, y = pts[-1]
            dx, dy = [(STEP, 0.0), (-STEP, 0.0), (0.0, STEP), (0.0, -STEP), (0.0, 0.0)][
                int(rng.integers(5))
            ]
            nx, ny = x + dx, y + dy
            inside = STEP <= nx <= cut_x - 2 * STEP and STEP <= ny <= height - 2 * STEP
            pts.append((nx, ny) if inside else (x, y))
        tracks[str(i)] = Track(str(i), np.arange(30.0), np.array(pts))
    scenario = Scenario(workspace=ws, robots=tuple(robots), title="render benchmark")
    return scenario, Trajectory(tracks, {}, 29.0)


def bench_gif(frames: int, robots: int, rng: np.random.Generator) -> None:
    scenario, trajectory = bench_run(robots, rng)
    results = compute_results(scenario, trajectory, violations=[])
    raster = Rasterizer(scenario, trajectory, results, scale=1.0)
    h, w = raster.static.shape
    times = np.linspace(0.0, trajectory.end_time, frames)
    c0, t0 = time.process_time(), time.perf_counter()
    pictures = [raster.frame(float(t)) for t in times]
    c1, t1 = time.process_time(), time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.gif"
        encode_gif(pictures, [50] * frames, path)
        c2, t2 = time.process_time(), time.perf_counter()
        size = path.stat().st_size
        schedule, _ = frame_schedule(trajectory, fps=10)
        t3 = time.perf_counter()
        write_gif(scenario, trajectory, Path(tmp) / "whole.gif", results=results, fps=10)
        t4 = time.perf_counter()
    print(f"GIF: {frames} frames of {w} x {h} px, {robots} robots (wall, then CPU seconds)")
    rate = frames / (t1 - t0)
    print(f"  drawing frames   {t1 - t0:6.3f} s  {c1 - c0:6.3f} s CPU  ({rate:7.0f} frames/s)")
    print(
        f"  encoding         {t2 - t1:6.3f} s  {c2 - c1:6.3f} s CPU  "
        f"({frames / (t2 - t1):7.0f} frames/s)  "
        f"target <= 0.6 s CPU  {'ok' if c2 - c1 <= 0.6 else 'SLOW'}"
    )
    print(f"  file size        {size / 1024:6.0f} KiB")
    print(f"  write_gif, whole run ({len(schedule)} frames at 10 fps): {t4 - t3:6.3f} s")


def bench_terminal(frames: int, robots: int, rng: np.random.Generator) -> None:
    scenario, trajectory = bench_run(robots, rng)
    results = compute_results(scenario, trajectory, violations=[])
    view = TerminalView(scenario, trajectory, results, info=RunInfo("hybrid", 0.05, "solved"))
    playback = Playback(end_time=trajectory.end_time)
    sink = io.StringIO()
    console = Console(
        file=sink, width=160, height=50, color_system="truecolor", force_terminal=True
    )
    console.print(view.screen(playback, 160, 50))  # first frame builds the rasterizer
    t0 = time.perf_counter()
    for k in range(frames):
        playback.time = trajectory.end_time * k / frames
        sink.seek(0)
        sink.truncate()
        console.print(view.screen(playback, 160, 50))
    elapsed = time.perf_counter() - t0
    fps = frames / elapsed
    print(f"terminal: {frames} screens of 160 x 50 cells, {robots} robots (canvas + panel)")
    print(
        f"  {elapsed:6.3f} s  ({fps:6.1f} frames/s)  target >= 25  "
        f"{'ok' if fps >= 25 else 'SLOW'}; {len(sink.getvalue()) / 1024:.0f} KiB per screen"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--gif-frames", type=int, default=300)
    parser.add_argument("--terminal-frames", type=int, default=200)
    args = parser.parse_args()
    bench_gif(args.gif_frames, 10, np.random.default_rng(1))
    bench_terminal(args.terminal_frames, 30, np.random.default_rng(2))


if __name__ == "__main__":
    main()
