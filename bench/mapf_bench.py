"""Benchmark of the discrete solvers on the MovingAI reference instances (scenario 1, first N
agents).

Prints, per instance (robomove.benchmark.figures.SPEED_CARD): success, planning wall and CPU seconds
(distance tables included), sum of costs, the lower bound (sum of single-agent shortest paths),
their ratio, makespan, and the ratio of the C++ LaCAM3 first solution for reference; CPU
seconds as a multiple of C++ LaCAM3's first solution ("xC++", `LACAM3_CPU`); the 1-minute load
average at the start of each row ("!" when it is at least half the cores) and before and
after. Every plan is checked with `robomove.mapf.conflict.fast_plan_violations` before it is
counted as solved.

    .venv/bin/python bench/mapf_bench.py                      # all instances, 20 s each
    .venv/bin/python bench/mapf_bench.py --only random den520d --time-limit 30
    .venv/bin/python bench/mapf_bench.py --anytime 5          # also LaCAM* refinement for 5 s
    .venv/bin/python bench/mapf_bench.py --standard-rules     # right-angle following allowed
    .venv/bin/python bench/mapf_bench.py --solver prioritized # the decoupled solver instead
    .venv/bin/python bench/mapf_bench.py --solver hybrid lacam # hybrid's first plan beside LaCAM
    .venv/bin/python bench/mapf_bench.py --solver hybrid --candidate  # and its candidate after
    .venv/bin/python bench/mapf_bench.py --large --data DIR    # the larger maps (DIR: all .scen)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from benchdata import ENVIRONMENT, SHIPPED, movingai_dir

from robomove.benchmark import movingai
from robomove.benchmark.figures import SPEED_CARD
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.distances import DistanceTimeout, distance_table, lower_bound
from robomove.mapf.graph import GridGraph, IntArray, MapfResult
from robomove.mapf.lacam import LacamSettings, solve_lacam, sum_of_costs
from robomove.mapf.prioritized import solve_prioritized
from robomove.planners import lattice
from robomove.planners.lattice import hybrid_candidate, hybrid_first_plan


def _hybrid(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
) -> MapfResult:
    """Hybrid's first plan (no refinement), its distance tables included."""
    try:
        dist = distance_table(graph, goals, deadline=deadline)
    except DistanceTimeout as exc:
        return MapfResult("timeout", None, message=str(exc))
    result, path = hybrid_first_plan(
        graph, starts, goals, deadline=deadline, rng=rng, distances=dist
    )
    result.stats["path"] = path
    return result


# first-solution CPU seconds of C++ LaCAM3, single-threaded, standard rules, on this machine
LACAM3_CPU: dict[tuple[str, int], float] = {
    ("random-32-32-10", 100): 0.05,
    ("random-32-32-10", 200): 0.15,
    ("random-32-32-10", 400): 0.32,
    ("room-32-32-4", 200): 0.12,
    ("maze-32-32-2", 100): 0.06,
    ("warehouse-10-20-10-2-1", 500): 1.29,
    ("warehouse-10-20-10-2-1", 1000): 5.55,
    ("den520d", 500): 4.21,
    ("den520d", 1000): 16.7,
    ("ost003d", 500): 7.1,
}

# the larger maps beyond SPEED_CARD (scenario 1, first N agents), run with `--large`; the
# C++ solver's sum-of-costs ratio is not known for them (0 in the table)
LARGE: tuple[tuple[str, int, float], ...] = (
    ("ost003d", 500, 0.0),
    ("ost003d", 1000, 0.0),
    ("Berlin_1_256", 500, 0.0),
    ("Berlin_1_256", 1000, 0.0),
    ("Paris_1_256", 500, 0.0),
    ("Paris_1_256", 1000, 0.0),
    ("random-64-64-20", 500, 0.0),
    ("room-64-64-16", 500, 0.0),
    ("maze-128-128-2", 300, 0.0),
    ("brc202d", 500, 0.0),
)


def run_one(
    bench_dir: Path,
    map_name: str,
    agents: int,
    args: argparse.Namespace,
    solver: str,
) -> dict[str, object]:
    """Solve one instance with `solver`; the returned row holds the figures of the table."""
    graph, starts, goals = movingai.benchmark_instance(
        bench_dir, map_name, agents, standard_rules=args.standard_rules
    )
    rng = np.random.default_rng(args.seed)
    t0 = time.monotonic()
    c0 = time.process_time()
    solvers: dict[str, Callable[..., MapfResult]] = {
        "lacam": solve_lacam,
        "prioritized": solve_prioritized,
        "hybrid": _hybrid,
    }
    solve = solvers[solver]
    result = solve(
        graph,
        starts,
        goals,
        deadline=t0 + args.time_limit,
        rng=rng,
    )
    row: dict[str, object] = {
        "map": map_name,
        "agents": agents,
        "status": result.status,
        "seconds": time.monotonic() - t0,
        "cpu": time.process_time() - c0,
        "path": result.stats.get("path", solver),
        "lb": result.stats.get("lower_bound", movingai_lower_bound(graph, starts, goals)),
    }
    if result.paths is not None:
        violations = fast_plan_violations(graph, result.paths)
        arrived = np.array_equal(result.paths[-1], goals)
        if violations or (result.status == "solved" and not arrived):
            row["status"] = f"INVALID ({len(violations)} violations)"
        row["soc"] = sum_of_costs(result.paths, goals)
        row["makespan"] = len(result.paths) - 1
        if args.candidate and solver == "hybrid" and result.status == "solved":
            row.update(_candidate(graph, starts, goals, result.paths, t0 + args.time_limit, rng))
        if args.anytime > 0 and solver == "lacam":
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


def _candidate(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    first: IntArray,
    deadline: float,
    rng: np.random.Generator,
) -> dict[str, object]:
    """Hybrid's prioritized candidate after its first plan `first`, with the planner's clock
    share of the time left (robomove.planners.lattice._candidate_share): the columns of
    the candidate, `rng` the first plan's generator as the planner passes it on. The distance
    tables are computed again outside the timing (the planner keeps those of the first plan)."""
    dist = distance_table(graph, goals)
    t0 = time.monotonic()
    c0 = time.process_time()
    share = lattice._candidate_share(len(starts), deadline, None, 0)
    out = hybrid_candidate(
        graph,
        starts,
        goals,
        first,
        deadline=t0 + share,
        rng=rng,
        distances=dist,
    )
    if fast_plan_violations(graph, out.paths) or not np.array_equal(out.paths[-1], goals):
        raise AssertionError("the candidate's plan is not valid")
    return {
        "cand": out.verdict,
        "cand_seconds": time.monotonic() - t0,
        "cand_cpu": time.process_time() - c0,
        "cand_expanded": out.expanded,
        "cand_cap": out.cap,
        "kept_soc": sum_of_costs(out.paths, goals),
    }


def movingai_lower_bound(graph: Any, starts: np.ndarray, goals: np.ndarray) -> int:
    """The lower bound for solvers whose stats do not carry it."""
    return int(lower_bound(graph, starts, goals))


def _line(
    map_name: str,
    agents: int,
    solver: str,
    ref: float,
    row: dict[str, object],
    load: float,
    anytime: bool,
) -> str:
    """One row of the table; the load is the 1-minute average at the row's start, flagged
    with "!" when other work kept at least half the cores busy."""
    soc = row.get("soc")
    lb = row["lb"]
    ratio = (
        f"{int(soc) / int(lb):.2f}"
        if isinstance(soc, int) and isinstance(lb, int) and lb > 0
        else "-"
    )
    cpu = float(row["cpu"])  # type: ignore[arg-type]
    cpp = LACAM3_CPU.get((map_name, agents))
    times_cpp = f"{cpu / cpp:.1f}" if cpp else "-"
    flag = "!" if load >= (os.cpu_count() or 1) / 2 else " "
    line = (
        f"{map_name:<24}{agents:>7} {solver:<14}{row['status']!s:<11}{row['path']!s:<12}"
        f"{row['seconds']:>8.2f}{cpu:>8.2f}{times_cpp:>7}"
        f"{soc if soc is not None else '-':>8}{lb!s:>8}{ratio:>7}{ref:>7.2f}"
        f"{row.get('makespan', '-')!s:>9}{load:>6.2f}{flag}"
    )
    if anytime:
        line += f"{row.get('refined_soc', '-')!s:>9}"
    if "cand" in row:
        line += (
            f" {row['cand']!s:<8}{float(row['cand_seconds']):>8.2f}"  # type: ignore[arg-type]
            f"{float(row['cand_cpu']):>8.2f}{row['cand_expanded']!s:>10}"  # type: ignore[arg-type]
            f"{row['cand_cap']!s:>10}{row['kept_soc']!s:>9}"
        )
    return line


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
    parser.add_argument(
        "--large",
        action="store_true",
        help="the larger maps (ost003d, Berlin, Paris, random-64, room-64, maze-128, brc202d)"
        " instead of the nine reference instances",
    )
    parser.add_argument("--max-agents", type=int, default=None, help="skip bigger instances")
    parser.add_argument(
        "--anytime", type=float, default=0.0, help="also refine with LaCAM* for this many s"
    )
    parser.add_argument(
        "--solver",
        nargs="+",
        choices=("lacam", "prioritized", "hybrid"),
        default=["lacam"],
        help="which solvers, each instance with each in turn (hybrid: its first plan, LaCAM's,"
        " unrefined)",
    )
    parser.add_argument(
        "--candidate",
        action="store_true",
        help="after hybrid's first plan also its prioritized candidate (the improvement phase's"
        " first step, within the planner's share of the time left): its verdict, CPU and wall"
        " seconds, search states and the sum of costs of the plan kept",
    )
    parser.add_argument(
        "--standard-rules",
        action="store_true",
        help="let robots follow at right angles (the usual MAPF rules, as the C++ solver)",
    )
    args = parser.parse_args(argv)
    header = (
        f"{'map':<24}{'agents':>7} {'solver':<14}{'status':<11}{'by':<12}{'seconds':>8}"
        f"{'CPU s':>8}{'xC++':>7}{'SoC':>8}{'LB':>8}{'SoC/LB':>7}{'LaCAM3':>7}{'makespan':>9}"
        f"{'load':>7}"
    )
    if args.anytime > 0:
        header += f"{'refined':>9}"
    if args.candidate:
        header += (
            f" {'cand':<8}{'cand s':>8}{'cand CPU':>8}{'states':>10}{'cap':>10}{'kept SoC':>9}"
        )
    print(f"{' '.join(args.solver)}, {_load()}")
    print(header)
    print("-" * len(header))
    for map_name, agents, ref in LARGE if args.large else SPEED_CARD:
        if args.only and not any(s in map_name for s in args.only):
            continue
        if args.max_agents is not None and agents > args.max_agents:
            continue
        for solver in args.solver:
            load = os.getloadavg()[0]
            row = run_one(args.data, map_name, agents, args, solver)
            print(_line(map_name, agents, solver, ref, row, load, args.anytime > 0), flush=True)
    print(_load())
    return 0


if __name__ == "__main__":
    sys.exit(main())
