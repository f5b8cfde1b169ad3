"""Benchmark of the motion models: `motion grid` against `motion any-angle` on built scenarios.

Runs scenarios/paper.rmv and a suite of geometric scenarios it builds (open rooms, rooms with
boundary lines and doorways, a polygon workspace, oblique walls, shelves, events, robots of
two speeds) with the default planner (hybrid) under both motion models and prints, per
scenario and model: the sum of arrival times, the makespan, the geometric lower bound
(robomove.lowerbound) and the ratio, planning CPU and wall seconds (the whole run's, and the
any-angle improvement's: its CPU in
the planning thread and wall seconds, summed over the plans), the checker's verdict,
the robots' share of the free area and the machine's load. The targets: sum at most 1.10 x
the bound under 10 % cover, at most 1.3 x up to 30 %, and never above the grid plan of the
same scenario.

    .venv/bin/python bench/anyangle_bench.py                  # the whole suite
    .venv/bin/python bench/anyangle_bench.py --only shelves   # scenarios whose name has it
    .venv/bin/python bench/anyangle_bench.py --markdown       # the table as markdown
    .venv/bin/python bench/anyangle_bench.py --baseline DIR   # and each any-angle row with
                                                              # the checkout in DIR, in turn
    .venv/bin/python bench/anyangle_bench.py --refine 0       # lattice plans without the
                                                              # refinement (no clock in them)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np

from robomove import geometry
from robomove.dsl import load, parse
from robomove.lowerbound import lower_bound
from robomove.model import Scenario
from robomove.planners import get_planner
from robomove.planners.base import Planner, PlanResult, Problem
from robomove.results import compute_results
from robomove.simulate import RunOutcome, simulate

Figures = dict[str, object]
"""The figures of one run, by name."""

S = 20


def _free_cells(sc: Scenario) -> np.ndarray:
    """Top-left corners of the lattice squares that stand clear (inside, no wall or block)."""
    x0, y0, x1, y1 = sc.bounds()
    xs = np.arange(x0, x1 - S + 1, S)
    ys = np.arange(y0, y1 - S + 1, S)
    pts = np.array([(x, y) for y in ys for x in xs], dtype=np.float64)
    ok = geometry.squares_in_polygon(pts, S, sc.workspace)
    segs = [(a[0], a[1], b[0], b[1]) for w in sc.walls for a, b in w.segments()]
    if segs:
        ok &= ~geometry.squares_meet_segments(pts, S, segs)
    if sc.blocks:
        ok &= ~geometry.squares_meet_rects(pts, S, [b.bounds for b in sc.blocks])
    return pts[ok]


def _with_robots(
    head: str, n: int, seed: int, *, fast: int = 0, later: int = 0, extra: str = ""
) -> Scenario:
    """`head` (workspace, walls, blocks) with n robots on random distinct free lattice squares:
    the first `fast` at speed 40, the last `later` added by events at 4 s and 8 s."""
    rng = np.random.default_rng(seed)
    cells = _free_cells(parse(head))
    starts = cells[rng.choice(len(cells), n, replace=False)]
    goals = cells[rng.choice(len(cells), n, replace=False)]
    lines = [head]
    for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
        speed = " speed 40" if i < fast else ""
        robot = f"robot r{i} ({s[0]:g},{s[1]:g}) -> ({g[0]:g},{g[1]:g}){speed}"
        if i >= n - later:
            lines.append(f"at {4 if i % 2 else 8} add {robot}")
        else:
            lines.append(robot)
    return parse("\n".join(lines) + "\n" + extra)


def _shelves(w: int, h: int, cols: int, rows: int) -> str:
    """A floor of w x h with cols x rows shelves (40 x 100 blocks) in a regular pattern."""
    out = [f"workspace {w} x {h}"]
    gx, gy = w // (cols + 1), h // (rows + 1)
    for i in range(cols):
        for j in range(rows):
            x = (i + 1) * gx // S * S - 20
            y = (j + 1) * gy // S * S - 40
            out.append(f"block ({x},{y}) 40 x 80")
    return "\n".join(out)


ROOMS = (
    "workspace 800 x 600\n"
    "wall (400,0) -> (400,120)\nwall (400,200) -> (400,400)\nwall (400,480) -> (400,600)\n"
    "wall (0,300) -> (160,300)\nwall (240,300) -> (560,300)\nwall (640,300) -> (800,300)"
)
POLYGON = "workspace (100,0) (500,0) (600,100) (600,400) (500,500) (100,500) (0,400) (0,100)"
OBLIQUE = (
    "workspace 600 x 400\n"
    "wall (100,60) -> (220,200)\nwall (300,380) -> (420,240)\nwall (460,40) -> (560,160)"
)

SUITE: dict[str, Callable[[], Scenario]] = {
    "paper": lambda: load("scenarios/paper.rmv"),
    "open-10": lambda: _with_robots("workspace 600 x 400", 10, 1),
    "open-50": lambda: _with_robots("workspace 600 x 400", 50, 2),
    "open-100": lambda: _with_robots("workspace 800 x 600", 100, 3),
    "rooms-doors-40": lambda: _with_robots(ROOMS, 40, 4),
    "polygon-30": lambda: _with_robots(POLYGON, 30, 5),
    "oblique-30": lambda: _with_robots(OBLIQUE, 30, 6),
    "shelves-30": lambda: _with_robots(_shelves(800, 600, 6, 3), 30, 7),
    "shelves-300": lambda: _with_robots(_shelves(1200, 800, 10, 4), 300, 8),
    "events-20": lambda: _with_robots(
        "workspace 600 x 400\nwall gate (300,0) -> (300,300)",
        20,
        9,
        later=6,
        extra="at 6 remove wall gate\n",
    ),
    "two-speeds-30": lambda: _with_robots(ROOMS, 30, 10, fast=15),
}


def _cover(sc: Scenario) -> float:
    """The robots' squares over the free area (workspace minus blocks)."""
    area = abs(geometry.polygon_signed_area(sc.workspace))
    area -= sum(b.size[0] * b.size[1] for b in sc.blocks)
    return len(sc.all_robots()) * sc.robot_size**2 / area


class _Figures:
    """A planner that adds up the any-angle figures of every plan it passes on."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = inner.name
        self.wall = self.cpu = 0.0

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        self.wall += float(result.stats.get("anyangle_seconds", 0.0))
        self.cpu += float(result.stats.get("anyangle_cpu_seconds", 0.0))
        return result


def measure(sc: Scenario, planner: Planner, time_limit: float) -> tuple[RunOutcome, Figures]:
    """`sc` simulated with `planner` (seed 0) and the figures of the run: status, sum,
    makespan, verified, cpu and wall seconds."""
    cpu0, wall0 = time.process_time(), time.monotonic()
    out = simulate(sc, planner, time_limit=time_limit, rng=np.random.default_rng(0))
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    res = compute_results(sc, out.trajectory, status=out.status, stats=out.stats)
    return out, {
        "status": out.status,
        "sum": res.sum_of_arrival_times,
        "makespan": res.makespan,
        "verified": res.verified,
        "cpu": cpu,
        "wall": wall,
    }


def figure_cells(r: Figures, bound: float) -> tuple[str, ...]:
    """Status, sum, makespan, sum / `bound`, cpu s and wall s of one run, as table cells."""
    total = r["sum"]
    ratio = f"{total / bound:.3f}" if isinstance(total, float) and bound else "-"
    return (
        str(r["status"]),
        f"{total:.1f}" if isinstance(total, float) else "-",
        f"{r['makespan']:.1f}" if isinstance(r["makespan"], float) else "-",
        ratio,
        f"{r['cpu']:.2f}",
        f"{r['wall']:.2f}",
    )


def print_header(cols: tuple[str, ...], *, markdown: bool) -> None:
    """The table's header, as markdown or plain columns."""
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
    else:
        print("  ".join(cols))


def print_row(row: tuple[str, ...], *, markdown: bool) -> None:
    print(("| " + " | ".join(row) + " |") if markdown else "  ".join(row), flush=True)


def run(sc: Scenario, motion: str, time_limit: float, refine: float | None = None) -> Figures:
    sc = dataclasses.replace(sc, motion_setting=motion)
    planner = _Figures(get_planner(sc.planner, refine=refine))
    out, figures = measure(sc, planner, time_limit)
    figures.update(
        plan=out.plan_seconds,
        anyangle=planner.wall,
        anyangle_cpu=planner.cpu if planner.cpu else None,
    )
    return figures


def baseline(
    path: str, name: str, time_limit: float, refine: float | None = None
) -> dict[str, object]:
    """`run` of scenario `name` (any-angle) with the robomove and bench found under `path`
    (another checkout, for a before/after in one sitting), in a child process; `refine` is
    handed to its planner registry."""
    code = (
        "import json, sys\n"
        f"sys.path[:0] = [{path!r}, {path + '/bench'!r}]\n"
        "import anyangle_bench as b\n"
        "import robomove.planners as p\n"
        "get = p.get_planner\n"
        f"b.get_planner = lambda name, refine=None: get(name, refine={refine!r})\n"
        f"r = b.run(b.SUITE[{name!r}](), 'any-angle', {time_limit!r})\n"
        "print(json.dumps({k: r.get(k) for k in ('status', 'sum', 'makespan', 'verified', "
        "'cpu', 'wall', 'anyangle', 'anyangle_cpu')}))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=path, check=True
    )
    out: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", default="", help="run the scenarios whose name contains this")
    ap.add_argument("--time-limit", type=float, default=60.0, help="planning seconds per run")
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    ap.add_argument(
        "--baseline",
        default=None,
        help="also run each scenario's any-angle row with the checkout at this path",
    )
    ap.add_argument(
        "--refine",
        type=float,
        default=None,
        help="the lattice planner's refinement seconds (default: its own rule; 0: none)",
    )
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}", flush=True)
    cols = (
        "scenario",
        "robots",
        "cover",
        "bound",
        "method",
        "motion",
        "status",
        "sum",
        "makespan",
        "sum/bound",
        "cpu s",
        "wall s",
        "smooth cpu s",
        "smooth wall s",
        "checker",
        "load",
    )
    print_header(cols, markdown=args.markdown)
    for name, build in SUITE.items():
        if args.only not in name:
            continue
        sc = build()
        t0 = time.monotonic()
        lb = lower_bound(sc)
        lb_s = time.monotonic() - t0
        kinds = ["grid", "any-angle"] + (["baseline"] if args.baseline else [])
        for motion in kinds:
            if motion == "baseline":
                r = baseline(args.baseline, name, args.time_limit, args.refine)
            else:
                r = run(sc, motion, args.time_limit, args.refine)
            smooth_cpu = r.get("anyangle_cpu")
            row = (
                name,
                str(len(sc.all_robots())),
                f"{100 * _cover(sc):.1f} %",
                f"{lb.value:.1f}",
                f"{lb.method} ({lb_s:.2f} s)",
                motion,
                *figure_cells(r, lb.value),
                f"{smooth_cpu:.2f}" if isinstance(smooth_cpu, float) else "-",
                f"{r['anyangle']:.2f}" if motion != "grid" else "-",
                "clean" if r["verified"] else "VIOLATIONS",
                f"{os.getloadavg()[0]:.1f}",
            )
            print_row(row, markdown=args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
