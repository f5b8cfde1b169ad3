"""Benchmark of `refine_plan` (LNS) on the nine MovingAI reference instances (scenario 1, first N).

For each instance (SPEED_CARD): the first plan (solve_prioritized when it
solves, else solve_lacam), its ratio of sum of costs to the lower bound, then the ratio after
each checkpoint of refinement (cumulative seconds, default 1, 2, 5, 10), the iterations and the
counted effort (the deterministic measure of the adaptive rewards) per second, how often an
iteration improved or failed, and the stopping rule's verdict (when the default rule would have
stopped and at what ratio). Every refined plan is checked with fast_plan_violations.

    .venv/bin/python bench/refine_bench.py
    .venv/bin/python bench/refine_bench.py --only random-32-32-10 --checkpoints 0.5 1 2
    .venv/bin/python bench/refine_bench.py --first lacam        # always start from LaCAM
    .venv/bin/python bench/refine_bench.py --plans /tmp/plans   # saved first plans
    .venv/bin/python bench/refine_bench.py --standard-rules     # right-angle following allowed
    .venv/bin/python bench/refine_bench.py --plans /tmp/plans --save-plans  # keep first plans
    .venv/bin/python bench/refine_bench.py --cpu  # checkpoints in CPU seconds (for A/B under load)
    .venv/bin/python bench/refine_bench.py --default  # also hybrid's default refinement
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import pstats
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import numpy as np
from benchdata import ENVIRONMENT, SHIPPED, movingai_dir

from robomove.benchmark import movingai
from robomove.benchmark.figures import SPEED_CARD
from robomove.mapf import refine as refine_module
from robomove.mapf import sipp as sipp_module
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.distances import distance_table
from robomove.mapf.graph import GridGraph
from robomove.mapf.lacam import solve_lacam, sum_of_costs
from robomove.mapf.prioritized import PrioritizedOptions, solve_prioritized
from robomove.mapf.refine import RefineOptions, RefineStats, refine_plan
from robomove.planners import lattice
from robomove.planners.lattice import refine_options

# the module, not the function of the same name that robomove.mapf exports
tighten_module = importlib.import_module("robomove.mapf.tighten")


def first_plan(
    graph: GridGraph,
    starts: np.ndarray,
    goals: np.ndarray,
    dist: np.ndarray,
    how: str,
    limit: float,
    seed: int,
    plans: Path | None = None,
    key: str = "",
) -> tuple[str, np.ndarray | None, float]:
    """(planner name, plan or None, seconds) of the first plan."""
    t0 = time.monotonic()
    if plans is not None:  # saved first plans: {map}_{agents}_{planner}.npy
        for name in ("prioritized", "lacam") if how == "auto" else (how,):
            path = plans / f"{key}_{name}.npy"
            if path.is_file():
                return name, np.load(path), float("nan")
    if how in ("auto", "prioritized"):
        res = solve_prioritized(
            graph,
            starts,
            goals,
            deadline=t0 + min(limit, 2.0),
            rng=np.random.default_rng(seed),
            distances=dist,
            options=PrioritizedOptions(partial=False, stop_when_stuck=True),
        )
        if res.status == "solved" and res.paths is not None:
            return "prioritized", res.paths, time.monotonic() - t0
        if how == "prioritized":
            return "prioritized", None, time.monotonic() - t0
    res = solve_lacam(
        graph,
        starts,
        goals,
        deadline=time.monotonic() + limit,
        rng=np.random.default_rng(seed),
        distances=dist,
    )
    return "lacam", res.paths, time.monotonic() - t0


def _cpu_clock(restore: bool = False) -> Callable[[], float]:
    """With --cpu the refinement's clock (its deadline, its searches' deadline checks and its
    history) is this process's CPU time instead of time.monotonic: on a machine shared with
    other benchmarks a CPU second buys about the same work whatever the load, so that A/B
    comparisons repeat to about 0.01-0.05 x LB instead of 0.1. `restore` puts the real clock
    back. A bench-only device: the library reads time.monotonic, as it must for deadlines."""
    clock = time if restore else types.SimpleNamespace(monotonic=time.process_time)
    setattr(refine_module, "time", clock)  # noqa: B010 - the modules' `time`, swapped
    setattr(sipp_module, "time", clock)  # noqa: B010
    setattr(tighten_module, "time", clock)  # noqa: B010
    return time.monotonic if restore else time.process_time


def run_one(
    map_name: str,
    agents: int,
    cpp: float,
    args: argparse.Namespace,
) -> None:
    graph, starts, goals = movingai.benchmark_instance(
        args.data, map_name, agents, standard_rules=args.standard_rules
    )
    dist = distance_table(graph, goals)
    lb = int(dist[np.arange(agents), starts].sum())
    key = f"{map_name}_{agents}" + ("_std" if args.standard_rules else "")
    name, paths, first_s = first_plan(
        graph, starts, goals, dist, args.first, 20.0, args.seed, args.plans, key
    )
    if args.save_plans and args.plans is not None and paths is not None and first_s == first_s:
        args.plans.mkdir(parents=True, exist_ok=True)
        np.save(args.plans / f"{key}_{name}.npy", paths)
    label = f"{map_name} {agents}" + (" std" if args.standard_rules else "")
    if paths is None:
        print(f"{label:32s} no first plan ({name}, {first_s:.2f} s)", flush=True)
        return
    soc0 = sum_of_costs(paths, goals)
    took = "saved" if first_s != first_s else f"{first_s:.2f}s"
    cells = [f"{label:32s} {name:11s} {took:>6s}  first {soc0 / lb:.3f}"]
    # one run to the last checkpoint without the stall rule; the curve is read off its history
    profile = cProfile.Profile() if args.profile else None
    if profile is not None:
        profile.enable()
    clock = _cpu_clock() if args.cpu else time.monotonic
    t1 = clock()
    res = refine_plan(
        graph,
        paths,
        goals,
        deadline=t1 + args.checkpoints[-1],
        rng=np.random.default_rng(args.seed),
        distances=dist,
        options=RefineOptions(
            min_gain=0.0,
            check=False,
            retiming=not args.no_retiming,
            sizes=tuple(args.sizes),
            search_weights=tuple(args.weights),
        ),
    )
    if args.cpu:
        _cpu_clock(restore=True)
    if profile is not None:
        profile.disable()
        pstats.Stats(profile, stream=sys.stdout).sort_stats("tottime").print_stats(args.profile)
    st = res.stats
    bad = fast_plan_violations(graph, res.paths)
    if bad or not np.array_equal(res.paths[-1], goals):
        cells.append(f"INVALID: {bad[:1]}")
    elif sum_of_costs(res.paths, goals) != st.final_soc:
        cells.append("WRONG COST")
    for mark in args.checkpoints:
        soc = [c for t, c in st.history if t <= mark][-1]
        cells.append(f"{mark:g}s {soc / lb:.3f}")
    search_s = max(st.seconds - st.setup_seconds, 1e-9)
    cells.append(f"setup {st.setup_seconds:.2f}s {st.iterations_per_second:5.0f} it/s")
    cells.append(f"{st.effort / search_s / 1000:4.0f}k effort/s")
    cells.append(f"{st.iterations} it ({st.improved} better, {st.failed} failed)")
    if args.stall:
        # the default stopping rule, from the first plan, with the last checkpoint as deadline
        clock = _cpu_clock() if args.cpu else time.monotonic
        t2 = clock()
        res = refine_plan(
            graph,
            paths,
            goals,
            deadline=t2 + args.checkpoints[-1],
            rng=np.random.default_rng(args.seed),
            distances=dist,
        )
        if args.cpu:
            _cpu_clock(restore=True)
        st = res.stats
        cells.append(f"rule: {st.stop_reason} at {st.seconds:.2f}s {st.final_soc / lb:.3f}")
    if args.default:
        cells.append(_default_rule(graph, paths, goals, dist, lb, first_s, res.stats, args))
    cells.append(f"(C++ {cpp:.2f})")
    print("  ".join(cells), flush=True)


def _default_rule(
    graph: GridGraph,
    paths: np.ndarray,
    goals: np.ndarray,
    dist: np.ndarray,
    lb: int,
    first_s: float,
    long_run: RefineStats,
    args: argparse.Namespace,
) -> str:
    """Hybrid's default refinement of the first plan (robomove.planners.lattice: the stall
    window and the effort cap of `refine_options`, the clock cap of `_REFINE_TIMES` times the
    first plan's seconds), and what the long run had reached at twice the first plan's
    seconds (the clock budget the default had before the effort cap)."""
    options = refine_options(len(goals), forced=False, first_soc=sum_of_costs(paths, goals))
    cap = max(lattice._REFINE_FLOOR, lattice._REFINE_TIMES * first_s)
    clock = _cpu_clock() if args.cpu else time.monotonic
    t0, c0 = clock(), time.process_time()
    res = refine_plan(
        graph,
        paths,
        goals,
        deadline=t0 + (cap if first_s == first_s else args.checkpoints[-1]),
        rng=np.random.default_rng(args.seed),
        distances=dist,
        options=options,
    )
    cpu = time.process_time() - c0
    if args.cpu:
        _cpu_clock(restore=True)
    st = res.stats
    text = (
        f"default: {st.stop_reason} at {st.seconds:.2f}s ({cpu:.2f} CPU s), {st.iterations} it,"
        f" effort {st.effort // 1000}k of {(options.max_effort or 0) // 1000}k,"
        f" {st.final_soc / lb:.3f}"
    )
    if first_s == first_s:
        two = 2 * max(first_s, 0.25)  # the clock budget before: 2 x first, at least 0.5 s
        soc = [c for t, c in long_run.history if t <= two][-1]
        text += f"; at 2 x first ({two:.2f}s) {soc / lb:.3f}"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        default=movingai_dir(),
        help=f"folder of MovingAI .map and .scen files (default: ${ENVIRONMENT} or {SHIPPED})",
    )
    parser.add_argument("--only", nargs="*", default=None, help="map names to keep")
    parser.add_argument("--agents", type=int, nargs="*", default=None, help="agent counts to keep")
    parser.add_argument("--checkpoints", type=float, nargs="+", default=[1.0, 2.0, 5.0, 10.0])
    parser.add_argument("--first", choices=("auto", "prioritized", "lacam"), default="auto")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stall", action="store_true", help="also run the default stop rule")
    parser.add_argument(
        "--default",
        action="store_true",
        help="also run hybrid's default refinement (stall window, effort cap, clock cap)",
    )
    parser.add_argument(
        "--plans",
        type=Path,
        default=None,
        help="a directory of saved first plans MAP_AGENTS_PLANNER.npy (used when present)",
    )
    parser.add_argument(
        "--cpu",
        action="store_true",
        help="time the refinement in CPU seconds (repeatable A/B on a loaded machine)",
    )
    parser.add_argument(
        "--no-retiming", action="store_true", help="refine without tighten (retime, unloop)"
    )
    parser.add_argument(
        "--save-plans", action="store_true", help="save first plans computed into --plans"
    )
    parser.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=list(RefineOptions().sizes),
        metavar="K",
        help="the neighbourhood sizes adapted among (default: the library's)",
    )
    parser.add_argument(
        "--weights",
        type=float,
        nargs="+",
        default=list(RefineOptions().search_weights),
        metavar="W",
        help="the search weights adapted among (default: the library's)",
    )
    parser.add_argument(
        "--standard-rules",
        action="store_true",
        help="right-angle following allowed (the rules of `robomove bench --robot-fill 0.5`)",
    )
    parser.add_argument(
        "--profile", type=int, default=0, metavar="N", help="cProfile: print the top N functions"
    )
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"no benchmark directory {args.data}", file=sys.stderr)
        return 2
    for map_name, agents, cpp in SPEED_CARD:
        if args.only and map_name not in args.only:
            continue
        if args.agents and agents not in args.agents:
            continue
        run_one(map_name, agents, cpp, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
