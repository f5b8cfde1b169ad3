"""Benchmark of the discrete solvers on the MovingAI reference instances (scenario 1, first N
agents).

Prints, per instance (robomove.benchmark.figures.SPEED_CARD): success, planning wall and CPU seconds
(distance tables included), sum of costs, the lower bound (sum of single-agent shortest paths),
their ratio, makespan, and the ratio of the C++ LaCAM3 first solution for reference; the load
average before and after. Every plan is checked with
`robomove.mapf.conflict.fast_plan_violations` before it is counted as solved.

    .venv/bin/python bench/mapf_bench.py                      # all instances, 20 s each
    .venv/bin/python bench/mapf_bench.py --only random den520d --time-limit 30
    .venv/bin/python bench/mapf_bench.py --anytime 5          # also LaCAM* refinement for 5 s
    .venv/bin/python bench/mapf_bench.py --standard-rules     # right-angle following allowed
    .venv/bin/python bench/mapf_bench.py --solver prioritized # the decoupled solver instead
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from benchdata import ENVIRONMENT, SHIPPED, movingai_dir

from robomove.benchmark import movingai
from robomove.benchmark.figures import SPEED_CARD
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.distances import lower_bound
from robomove.mapf.lacam import LacamSettings, solve_lacam, sum_of_costs
from robomove.mapf.prioritized import solve_prioritized


def run_one(
    bench_dir: Path,
    map_name: str,
    agents: int,
    args: argparse.Namespace,
) -> dict[str, object]:
    """Solve one instance; the returned row holds the figures of the table."""
    graph, starts, goals = movingai.benchmark_instance(
        bench_dir, map_name, agents, standard_rules=args.standard_rules
    )
    t0 = time.monotonic()
    c0 = time.process_time()
    solve = solve_lacam if args.solver == "lacam" else solve_prioritized
    result = solve(
        graph,
        starts,
        goals,
        deadline=t0 + args.time_limit,
        rng=np.random.default_rng(args.seed),
    )
    row: dict[str, object] = {
        "map": map_name,
        "agents": agents,
        "status": result.status,
        "seconds": time.monotonic() - t0,
        "cpu": time.process_time() - c0,
        "lb": result.stats.get("lower_bound", movingai_lower_bound(graph, starts, goals)),
    }
    if result.paths is not None:
        violations = fast_plan_violations(graph, result.paths)
        arrived = np.array_equal(result.paths[-1], goals)
        if violations or (result.status == "solved" and not arrived):
            row["status"] = f"INVALID ({len(violations)} violations)"
        row["soc"] = sum_of_costs(result.paths, goals)
        row["makespan"] = len(result.paths) - 1
        if args.anytime > 0 and args.solver == "lacam":
            t1 = time.monotonic()
            refined = solve_lacam(
                graph,
                starts,
                goals,
                deadline=t1 + args.anytime,
                rng=np.random.default_rng(args.seed),
                settings=LacamSettings(anytime=True),
            )
            if refined.paths is not None and not fast_plan_violations(graph, refined.paths):
                row["refined_soc"] = sum_of_costs(refined.paths, goals)
    return row


def movingai_lower_bound(graph: Any, starts: np.ndarray, goals: np.ndarray) -> int:
    """The lower bound for solvers whose stats do not carry it."""
    return int(lower_bound(graph, starts, goals))


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=movingai_dir(),
        help=f"folder of MovingAI .map and .scen files (default: ${ENVIRONMENT} or {SHIPPED})",
    )
    parser.add_argument("--time-limit", type=float, default=20.0, help="seconds per instance")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--only", nargs="*", default=[], help="substrings of map names to run (default: all)"
    )
    parser.add_argument("--max-agents", type=int, default=None, help="skip bigger instances")
    parser.add_argument(
        "--anytime", type=float, default=0.0, help="also refine with LaCAM* for this many s"
    )
    parser.add_argument(
        "--solver", choices=("lacam", "prioritized"), default="lacam", help="which solver"
    )
    parser.add_argument(
        "--standard-rules",
        action="store_true",
        help="let robots follow at right angles (the usual MAPF rules, as the C++ solver)",
    )
    args = parser.parse_args(argv)
    header = (
        f"{'map':<24}{'agents':>7}  {'status':<11}{'seconds':>9}{'CPU s':>8}{'SoC':>9}{'LB':>9}"
        f"{'SoC/LB':>8}{'LaCAM3':>8}{'makespan':>9}"
    )
    if args.anytime > 0:
        header += f"{'refined':>9}"
    print(f"{args.solver}, {_load()}")
    print(header)
    print("-" * len(header))
    for map_name, agents, ref in SPEED_CARD:
        if args.only and not any(s in map_name for s in args.only):
            continue
        if args.max_agents is not None and agents > args.max_agents:
            continue
        row = run_one(args.data, map_name, agents, args)
        soc = row.get("soc")
        lb = row["lb"]
        ratio = (
            f"{int(soc) / int(lb):.2f}"
            if isinstance(soc, int) and isinstance(lb, int) and lb > 0
            else "-"
        )
        line = (
            f"{map_name:<24}{agents:>7}  {row['status']!s:<11}{row['seconds']:>9.2f}"
            f"{row['cpu']:>8.2f}"
            f"{soc if soc is not None else '-':>9}{lb!s:>9}{ratio:>8}{ref:>8.2f}"
            f"{row.get('makespan', '-')!s:>9}"
        )
        if args.anytime > 0:
            line += f"{row.get('refined_soc', '-')!s:>9}"
        print(line, flush=True)
    print(_load())
    return 0


if __name__ == "__main__":
    sys.exit(main())
