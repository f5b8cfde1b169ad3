"""How the views hold up with many robots: GIF, WebP and APNG reports and terminal playback.

Builds its own warehouse floor: 1200 x 800 px with 40 shelf blocks (8 columns of 5) and N
robots on free cells of the 20 px lattice, starts and goals drawn with a seeded numpy
Generator. Plans it like ``robomove run FLOOR.rmv --refine 0`` (the default planner, no
refinement), then for each size prints the frames, the seconds to render and encode (CPU and
wall), the peak resident memory of a child process that does only that, the file size of
each animation format, and the terminal playback's frame-build rate at 160 x 50 cells.

Run: ``.venv/bin/python bench/views_bench.py [--sizes 30 100 300 1000] [--floor-only N]``.
"""

from __future__ import annotations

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
