"""Hybrid's final sum of costs at one budget: first plan, candidate, refinement, per instance.

Per MovingAI instance (scenario 1, first N agents, strict rule unless `--standard-rules`):
hybrid's first plan (robomove.planners.lattice.hybrid_first_plan), its prioritized candidate
where the tree has one (`hybrid_candidate`, the planner's clock share), then `refine_plan`
from the plan kept: forced to the end of the budget (`--budget` seconds after the start), or
by the default stopping rule (`--default`: counted; the clock cap of ten times the first plan,
at least 2.5 s, as a safety). `--cpu` makes every clock of the pipeline read CPU seconds, a
budget the load does not shrink. `--tree DIR` runs the robomove package of another checkout
(for before/after runs: alternate two calls per instance). Every final plan is checked with
fast_plan_violations.

    .venv/bin/python bench/quality_bench.py random-32-32-10:200 den520d:500 --budget 10
    .venv/bin/python bench/quality_bench.py random-32-32-10:100 --cpu --seed 1
    .venv/bin/python bench/quality_bench.py room-32-32-4:200 --default --tree /tmp/before
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from types import ModuleType

from benchdata import ENVIRONMENT, SHIPPED, movingai_dir


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("instances", nargs="+", help="MAP:AGENTS, e.g. random-32-32-10:200")
    parser.add_argument(
        "--data",
        type=Path,
        default=movingai_dir(),
        help=f"folder of MovingAI .map and .scen files (default: ${ENVIRONMENT} or {SHIPPED})",
    )
    parser.add_argument("--budget", type=float, default=10.0, help="seconds after the start")
    parser.add_argument("--default", action="store_true", help="the default stopping rule")
    parser.add_argument("--cpu", action="store_true", help="every clock reads CPU seconds")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--standard-rules", action="store_true")
    parser.add_argument("--tree", type=Path, default=None, help="another checkout's robomove")
    return parser.parse_args(argv)


def run_one(lattice: ModuleType, args: argparse.Namespace, map_name: str, agents: int) -> str:
    """The figures of one instance as one line."""
    import numpy as np

    from robomove.benchmark import movingai
    from robomove.mapf.conflict import fast_plan_violations
    from robomove.mapf.distances import distance_table
    from robomove.mapf.lacam import sum_of_costs
    from robomove.mapf.refine import RefineOptions, refine_plan

    graph, starts, goals = movingai.benchmark_instance(
        args.data, map_name, agents, standard_rules=args.standard_rules
    )
    load = os.getloadavg()[0]
    rng = np.random.default_rng(args.seed)
    t0, c0 = time.monotonic(), time.process_time()
    deadline = t0 + args.budget
    dist = distance_table(graph, goals, deadline=deadline)
    res, path = lattice.hybrid_first_plan(
        graph, starts, goals, deadline=deadline, rng=rng, distances=dist
    )
    first_seconds = time.monotonic() - t0
    if res.status != "solved" or res.paths is None:
        return f"{map_name}:{agents} first plan {res.status} after {first_seconds:.2f} s"
    paths, verdict = res.paths, "-"
    first_soc = sum_of_costs(paths, goals)
    c1 = time.process_time()
    if hasattr(lattice, "hybrid_candidate"):  # the tree before it had no candidate
        now = time.monotonic()
        given = None if args.default else deadline - now
        share = lattice._candidate_share(agents, deadline, given, 0)
        out = lattice.hybrid_candidate(
            graph, starts, goals, paths, deadline=now + share, rng=rng, distances=dist
        )
        paths, verdict = out.paths, out.verdict
        path = "prioritized" if verdict == "better" else path
    candidate_cpu = time.process_time() - c1
    kept = sum_of_costs(paths, goals)
    if args.default:
        options = lattice.refine_options(agents, forced=False, first_soc=kept)
        cap = max(lattice._REFINE_FLOOR, lattice._REFINE_TIMES * first_seconds)
        until = min(deadline, time.monotonic() + cap)
    else:
        options, until = RefineOptions(min_gain=0.0), deadline
    out_r = refine_plan(
        graph, paths, goals, deadline=until, rng=rng, distances=dist, options=options
    )
    if fast_plan_violations(graph, out_r.paths):
        return f"{map_name}:{agents} INVALID refined plan"
    return (
        f"{map_name}:{agents} seed={args.seed} by={path} first={first_soc} candidate={verdict}"
        f" kept={kept} final={sum_of_costs(out_r.paths, goals)} first_s={first_seconds:.2f}"
        f" candidate_cpu={candidate_cpu:.2f} iterations={out_r.stats.iterations}"
        f" stop={out_r.stats.stop_reason} seconds={time.monotonic() - t0:.2f}"
        f" cpu={time.process_time() - c0:.2f} load={load:.2f}"
    )


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    if args.cpu:  # before robomove is imported: its modules bind the clock at import
        time.monotonic = time.process_time
    if args.tree is not None:
        sys.path.insert(0, str(args.tree.resolve()))
    from robomove.planners import lattice

    print(f"robomove from {Path(lattice.__file__).parents[2]}", flush=True)
    for item in args.instances:
        map_name, agents = item.rsplit(":", 1)
        print(run_one(lattice, args, map_name, int(agents)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
