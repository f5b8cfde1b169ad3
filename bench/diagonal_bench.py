"""Benchmark of the diagonal first attempt: any-angle motion with and without it, in one run.

Runs the scenarios of bench/anyangle_bench.py (its `SUITE`) with the default planner (hybrid)
three ways and prints, per scenario: the `motion grid` plan, `motion any-angle` as it was
(robomove.anyangle.planner.AnyAnglePlanner round the 4-connected planner) and `motion
any-angle` with robomove.planners.diagonal.DiagonalFirst in between (what get_planner builds):
sum of arrival times, makespan, sum / geometric lower bound, CPU and wall seconds of the whole
simulation, the checker's verdict, what the last plan's diagonal attempt did and the wall
seconds of its diagonal attempt and of its any-angle improvement, and the load.

    .venv/bin/python bench/diagonal_bench.py                  # the whole suite
    .venv/bin/python bench/diagonal_bench.py --only shelves   # scenarios whose name has it
    .venv/bin/python bench/diagonal_bench.py --markdown       # the table as markdown
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from anyangle_bench import SUITE, Figures, figure_cells, measure, print_header, print_row

from robomove.anyangle.planner import AnyAnglePlanner
from robomove.lowerbound import lower_bound
from robomove.model import Scenario
from robomove.planners import get_planner, lattice
from robomove.planners.base import Planner

_INNER = {
    "prioritized": lattice.PrioritizedPlanner,
    "lacam": lattice.LacamPlanner,
    "hybrid": lattice.HybridPlanner,
}


def _variant(sc: Scenario, name: str) -> tuple[Scenario, Planner]:
    """The scenario and planner of one way of running it."""
    if name == "grid":
        return dataclasses.replace(sc, motion_setting="grid"), get_planner(sc.planner)
    sc = dataclasses.replace(sc, motion_setting="any-angle")
    if name == "any-angle":
        return sc, AnyAnglePlanner(_INNER[sc.planner]())
    return sc, get_planner(sc.planner)


def run(sc: Scenario, name: str, time_limit: float) -> Figures:
    out, figures = measure(*_variant(sc, name), time_limit)
    figures.update(
        diagonal=str(out.stats.get("diagonal", "-")),
        diagonal_s=float(out.stats.get("diagonal_seconds", 0.0)),
        anyangle_s=float(out.stats.get("anyangle_seconds", 0.0)),
    )
    return figures


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--only", default="", help="run the scenarios whose name contains this")
    ap.add_argument("--time-limit", type=float, default=60.0, help="planning seconds per run")
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}", flush=True)
    cols = (
        "scenario",
        "robots",
        "bound",
        "run",
        "status",
        "sum",
        "makespan",
        "sum/bound",
        "cpu s",
        "wall s",
        "checker",
        "diagonal (last plan)",
        "diag s",
        "smooth s",
        "load",
    )
    print_header(cols, markdown=args.markdown)
    for name, build in SUITE.items():
        if args.only not in name:
            continue
        sc = build()
        lb = lower_bound(sc)
        for variant in ("grid", "any-angle", "diagonal+any-angle"):
            r = run(sc, variant, args.time_limit)
            row = (
                name,
                str(len(sc.all_robots())),
                f"{lb.value:.1f}",
                variant,
                *figure_cells(r, lb.value),
                "clean" if r["verified"] else "VIOLATIONS",
                str(r["diagonal"]),
                f"{r['diagonal_s']:.2f}",
                f"{r['anyangle_s']:.2f}",
                f"{os.getloadavg()[0]:.1f}",
            )
            print_row(row, markdown=args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
