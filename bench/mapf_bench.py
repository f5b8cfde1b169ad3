"""Benchmark of `solve_lacam` on the MovingAI instances of issue 5 (scenario 1, first N agents).

Prints, per instance (robomove.bench.SPEED_CARD): success, planning seconds (distance tables
included), sum of costs, the lower bound (sum of single-agent shortest paths), their ratio,
makespan, and the ratio of the C++ LaCAM3 first solution for reference. Every plan is checked
with `robomove.mapf.graph.fast_plan_violations` before it is counted as solved.

    .venv/bin/python bench/mapf_bench.py                      # all instances, 20 s each
    .venv/bin/python bench/mapf_bench.py --only random den520d --time-limit 30
    .venv/bin/python bench/mapf_bench.py --anytime 5          # also LaCAM* refinement for 5 s
    .venv/bin/python bench/mapf_bench.py --standard-rules     # right-angle following allowed
    .venv/bin/python bench/mapf_bench.py --scatter-margin 0   # the simplified scatter of before
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from benchdata import ENVIRONMENT, SHIPPED, movingai_dir

from robomove import movingai
from robomove.bench import SPEED_CARD
from robomove.mapf.graph import fast_plan_violations
from robomove.mapf.lacam import LacamOptions, solve_lacam, sum_of_costs


def run_one(
    bench_dir: Path,
    map_name: str,
    agents: int,
    time_limit: float,
    seed: int,
    anytime: float,
    options: LacamOptions,
    standard_rules: bool = False,
) -> dict[str, object]:
    """Solve one instance; the returned row holds the figures of the table."""
    graph, starts, goals = movingai.benchmark_instance(
        bench_dir, map_name, agents, standard_rules=standard_rules
    )
    t0 = time.monotonic()
    result = solve_lacam(
        graph,
        starts,
        goals,
        deadline=t0 + time_limit,
        rng=np.random.default_rng(seed),
        options=options,
    )
    seconds = time.monotonic() - t0
    row: dict[str, object] = {
        "map": map_name,
        "agents": agents,
        "status": result.status,
        "seconds": seconds,
        "lb": result.stats.get("lower_bound", -1),
    }
    if result.paths is not None:
        violations = fast_plan_violations(graph, result.paths)
        if violations or not np.array_equal(result.paths[-1], goals):
            row["status"] = f"INVALID ({len(violations)} violations)"
        row["soc"] = sum_of_costs(result.paths, goals)
        row["makespan"] = len(result.paths) - 1
        if anytime > 0:
            t1 = time.monotonic()
            refined = solve_lacam(
                graph,
                starts,
                goals,
                deadline=t1 + anytime,
                rng=np.random.default_rng(seed),
                anytime=True,
                options=options,
            )
            if refined.paths is not None and not fast_plan_violations(graph, refined.paths):
                row["refined_soc"] = sum_of_costs(refined.paths, goals)
    return row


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
    parser.add_argument("--no-swap", action="store_true", help="LaCAM3's swap emulation off")
    parser.add_argument("--no-scatter", action="store_true", help="scatter paths off")
    parser.add_argument(
        "--scatter-margin",
        type=int,
        default=None,
        help="how much longer than the shortest a scatter path may be (0: the simplified "
        "scatter; default: LacamOptions' for the rules in use)",
    )
    parser.add_argument(
        "--scatter-rounds",
        type=int,
        default=None,
        help="at most this many rounds of LaCAM3's scatter (default: LacamOptions' for the "
        "rules in use)",
    )
    parser.add_argument(
        "--scatter-ties",
        action="store_true",
        help="scatter paths only break ties among equally near candidates (not first of all)",
    )
    parser.add_argument(
        "--scatter-crowded",
        type=float,
        default=LacamOptions.scatter_crowded_strict,
        help="strict rule: above this many scatter meetings per agent, the simplified scatter",
    )
    parser.add_argument("--pibt-runs", type=int, default=1, help="PIBT runs per expansion")
    parser.add_argument(
        "--restart-rate",
        type=float,
        default=LacamOptions.restart_rate,
        help="chance that a known configuration sends the search back to the start",
    )
    parser.add_argument(
        "--no-free-first", action="store_true", help="free nodes first among equals off"
    )
    parser.add_argument(
        "--no-hold-freed", action="store_true", help="nodes left sideways for a pusher not kept"
    )
    parser.add_argument(
        "--no-pending-pulls", action="store_true", help="swap pulls spread over two steps off"
    )
    parser.add_argument(
        "--standard-rules",
        action="store_true",
        help="let robots follow at right angles (the usual MAPF rules, as the C++ solver)",
    )
    args = parser.parse_args(argv)
    options = LacamOptions(
        swap=not args.no_swap,
        scatter=not args.no_scatter,
        pibt_runs=args.pibt_runs,
        restart_rate=args.restart_rate,
        free_first=not args.no_free_first,
        hold_freed=not args.no_hold_freed,
        pending_pulls=not args.no_pending_pulls,
        scatter_first=not args.scatter_ties,
        scatter_crowded_strict=args.scatter_crowded,
    )
    if args.scatter_rounds is not None:
        options = dataclasses.replace(
            options, scatter_rounds=args.scatter_rounds, scatter_rounds_strict=args.scatter_rounds
        )
    if args.scatter_margin is not None:
        options = dataclasses.replace(
            options, scatter_margin=args.scatter_margin, scatter_margin_strict=args.scatter_margin
        )
    header = (
        f"{'map':<24}{'agents':>7}  {'status':<10}{'seconds':>9}{'SoC':>9}{'LB':>9}"
        f"{'SoC/LB':>8}{'LaCAM3':>8}{'makespan':>9}"
    )
    if args.anytime > 0:
        header += f"{'refined':>9}"
    print(header)
    print("-" * len(header))
    for map_name, agents, ref in SPEED_CARD:
        if args.only and not any(s in map_name for s in args.only):
            continue
        if args.max_agents is not None and agents > args.max_agents:
            continue
        row = run_one(
            args.data,
            map_name,
            agents,
            args.time_limit,
            args.seed,
            args.anytime,
            options,
            args.standard_rules,
        )
        soc = row.get("soc")
        lb = row["lb"]
        ratio = (
            f"{int(soc) / int(lb):.2f}"
            if isinstance(soc, int) and isinstance(lb, int) and lb > 0
            else "-"
        )
        line = (
            f"{map_name:<24}{agents:>7}  {row['status']!s:<10}{row['seconds']:>9.2f}"
            f"{soc if soc is not None else '-':>9}{lb!s:>9}{ratio:>8}{ref:>8.2f}"
            f"{row.get('makespan', '-')!s:>9}"
        )
        if args.anytime > 0:
            line += f"{row.get('refined_soc', '-')!s:>9}"
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
