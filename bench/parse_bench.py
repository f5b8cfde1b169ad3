"""How long parsing and checking a generated 10,000-statement .rmv file takes.

Run: ``.venv/bin/python bench/parse_bench.py [--statements N] [--repeat R]``. Prints the time of
``dsl.parse`` (syntax and every check: what each command does) and, measured separately, of
its stages (syntax, building the Scenario, the semantic checks), best and median of R runs.
Target: total under 0.5 s for 10,000 statements.

The file is valid, so every check runs to the end: robots on a 20 px lattice with distinct
starts and goals, walls along lattice lines, blocks on free cells, and events that add and
remove robots and walls.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from robomove import dsl, validate


def generate(statements: int, rng: np.random.Generator) -> str:
    """A valid scenario of about `statements` statements."""
    s = 20
    robots = statements * 4 // 10
    walls = statements * 3 // 10
    blocks = statements // 10
    events = statements - robots - walls - blocks - 1
    side = int(np.ceil(np.sqrt((robots + events) * 2 + blocks) * 1.5)) + 2
    cells = rng.permutation(side * side)
    pos = 0

    def take(n: int) -> list[tuple[int, int]]:
        nonlocal pos
        chosen = cells[pos : pos + n]
        pos += n
        return [(int(c % side) * s, int(c // side) * s) for c in chosen]

    lines = [f'title "generated, {statements} statements"', f"workspace {side * s} x {side * s}"]
    starts, goals = take(robots), take(robots)
    for i, ((x0, y0), (x1, y1)) in enumerate(zip(starts, goals, strict=True)):
        prio = f" priority {i % 5}" if i % 3 == 0 else ""
        lines.append(f"robot r{i} ({x0},{y0}) -> ({x1},{y1}){prio}")
    for i in range(walls):
        x = int(rng.integers(0, side)) * s
        y = int(rng.integers(0, side - 5)) * s
        if i % 2:
            lines.append(f"wall w{i} ({x},{y}) -> ({x},{y + 4 * s})")
        else:
            lines.append(f"wall w{i} ({y},{x}) -> ({y + 3 * s},{x}) -> ({y + 3 * s},{x + s})")
    for i, (x, y) in enumerate(take(blocks)):
        lines.append(f"block b{i} ({x},{y}) {s} x {s}")
    adds = events // 2
    a_starts, a_goals = take(adds), take(adds)
    for i in range(adds):
        (x0, y0), (x1, y1) = a_starts[i], a_goals[i]
        lines.append(f"at {i * 0.5} add robot a{i} ({x0},{y0}) -> ({x1},{y1}) speed 25")
    for i in range(events - adds):
        t = i * 0.25
        if i % 2:
            lines.append(f"at {t}s remove robot r{i}")
        else:
            lines.append(f"at {t} remove wall w{i}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--statements", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    text = generate(args.statements, np.random.default_rng(2024))
    n_lines = text.count("\n")
    dsl.parse_statements("workspace 1 x 1\n")  # load the grammar outside the timing
    rows: dict[str, list[float]] = {"syntax": [], "build": [], "checks": [], "total": []}
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        scenario = dsl.parse(text, file="bench.rmv")  # what every command does
        rows["total"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        parsed = dsl.parse_statements(text, file="bench.rmv")
        t1 = time.perf_counter()
        _, problems = dsl.build(parsed)
        t2 = time.perf_counter()
        problems += validate.check(scenario, parsed.source())
        t3 = time.perf_counter()
        assert not problems, problems[:3]
        rows["syntax"].append(t1 - t0)
        rows["build"].append(t2 - t1)
        rows["checks"].append(t3 - t2)
    print(
        f"parse + check of {n_lines} statements ({len(text) / 1e6:.2f} MB): "
        f"{len(scenario.all_robots())} robots, {len(scenario.walls)} walls, "
        f"{len(scenario.blocks)} blocks, {len(scenario.events)} events"
    )
    print(f"  (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    for name, values in rows.items():
        print(f"  {name:7s} best {min(values):.3f} s   median {statistics.median(values):.3f} s")
    verdict = "meets" if min(rows["total"]) < 0.5 else "MISSES"
    print(f"target < 0.5 s: {verdict} it (best {min(rows['total']):.3f} s)")


if __name__ == "__main__":
    main()
