"""Benchmark of `solve_prioritized` as hybrid's candidate calls it, on the nine MovingAI instances.

The candidate's count cap is left out: it depends on LaCAM's plan
(robomove.planners.lattice.candidate_cap).

Prints, per instance (SPEED_CARD, scenario 1, first N agents): status, seconds
(distance tables excluded, as hybrid computes them before), sum of costs, the lower bound,
their ratio, the attempts, and (with --polish) the same before polishing. Every solved
plan is checked with `robomove.mapf.conflict.fast_plan_violations`.

    .venv/bin/python bench/pp_bench.py                         # all instances, strict rules
    .venv/bin/python bench/pp_bench.py --only den520d --standard-rules
    .venv/bin/python bench/pp_bench.py --share 10 --polish 1   # with 1 s of polishing
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from benchdata import ENVIRONMENT, SHIPPED, movingai_dir

from robomove.benchmark import movingai
from robomove.benchmark.figures import SPEED_CARD
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.lacam import sum_of_costs
from robomove.mapf.prioritized import PrioritizedOptions, solve_prioritized
from robomove.planners import lattice


def run_one(
    bench_dir: Path,
    map_name: str,
    agents: int,
    *,
    share: float | None,
    polish: float,
    seed: int,
    standard_rules: bool,
) -> dict[str, object]:
    """Solve one instance as hybrid's candidate does; the returned row holds the figures."""
    graph, starts, goals = movingai.benchmark_instance(
        bench_dir, map_name, agents, standard_rules=standard_rules
    )
    dist = distance_table(graph, goals)
    lb = int(dist[np.arange(len(starts)), starts].sum())
    # the clock share hybrid's candidate would get with 19 s left (under `robomove bench -t 20`
    # it starts after the lattice, the distance tables and LaCAM's first plan, so it gets less)
    limit = min(lattice._SHARE * 19.0, 0.5 + 0.025 * agents) if share is None else share
    t0 = time.monotonic()
    res = solve_prioritized(
        graph,
        starts,
        goals,
        deadline=t0 + limit,
        rng=np.random.default_rng(seed),
        distances=dist,
        options=PrioritizedOptions(
            partial=False, max_attempts=lattice.ATTEMPTS, stop_when_stuck=True, polish=polish
        ),
    )
    row: dict[str, object] = {
        "status": res.status,
        "seconds": time.monotonic() - t0,
        "lb": lb,
        "attempts": res.stats.get("attempts", "-"),
    }
    if res.paths is not None:
        if fast_plan_violations(graph, res.paths) or not np.array_equal(res.paths[-1], goals):
            row["status"] = "INVALID"
        row["soc"] = sum_of_costs(res.paths, goals)
        for k in ("unpolished_soc", "polish_trials"):
            if k in res.stats:
                row[k] = res.stats[k]
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=movingai_dir(),
        help=f"folder of MovingAI .map and .scen files (default: ${ENVIRONMENT} or {SHIPPED})",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="*", default=[], help="substrings of map names")
    parser.add_argument("--agents", type=int, nargs="*", default=[], help="only these counts")
    parser.add_argument(
        "--share", type=float, default=None, help="seconds for prioritized (default: hybrid's)"
    )
    parser.add_argument("--polish", type=float, default=0.0, help="polish seconds (0, as hybrid)")
    parser.add_argument("--standard-rules", action="store_true", help="right-angle following")
    args = parser.parse_args(argv)
    header = (
        f"{'map':<24}{'agents':>7}  {'status':<11}{'seconds':>8}{'SoC':>9}{'LB':>9}"
        f"{'SoC/LB':>8}{'unpol.':>8}{'att':>4}{'trials':>7}"
    )
    print(header)
    print("-" * len(header))
    for map_name, agents, _ref in SPEED_CARD:
        if args.only and not any(s in map_name for s in args.only):
            continue
        if args.agents and agents not in args.agents:
            continue
        row = run_one(
            args.data,
            map_name,
            agents,
            share=args.share,
            polish=args.polish,
            seed=args.seed,
            standard_rules=args.standard_rules,
        )
        lb = int(str(row["lb"]))
        soc = row.get("soc")
        ratio = f"{int(str(soc)) / lb:.3f}" if soc is not None else "-"
        unp = row.get("unpolished_soc")
        unp_ratio = f"{int(str(unp)) / lb:.3f}" if unp is not None else "-"
        print(
            f"{map_name:<24}{agents:>7}  {row['status']!s:<11}{row['seconds']:>8.2f}"
            f"{soc if soc is not None else '-'!s:>9}{lb:>9}{ratio:>8}{unp_ratio:>8}"
            f"{row['attempts']!s:>4}{row.get('polish_trials', '-')!s:>7}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
