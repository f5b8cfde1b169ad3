"""Hashes of the plans the lattice planners make, to prove a change leaves them as they were.

Prints one line per plan: a SHA-256 prefix of its paths (every robot's node at every step, or
of every robot's track for the bundled scenarios), the instance and the planner. Every limit
that could depend on the machine is a count or a deadline no run reaches, so the output is the
same on every machine and under any load:

- the nine MovingAI reference instances (scenario 1) under the strict rules, and the five
  32 x 32 ones under the standard rules (right-angle following): `solve_prioritized` (two
  attempts, then the partial plan), `solve_lacam` (the first plan), a fixed chain
  labelled "hybrid" (prioritized that gives up when stuck, LaCAM when it fails: a plan of
  both solvers' code to hash; the hybrid planner's own first plan is LaCAM's) and that plan
  refined by `refine_plan` for a fixed number of iterations;
- the bundled scenarios/ through `simulate` with the lattice planners prioritized, lacam and
  hybrid, hybrid's refinement with its default rule, which ends on counts (its stall rule or
  its count of effort) under a time limit no run reaches.

    .venv/bin/python bench/plan_hashes.py > before.txt      # on the tree before a change
    .venv/bin/python bench/plan_hashes.py > after.txt       # after it
    diff before.txt after.txt                                # nothing: the plans are equal
    .venv/bin/python bench/plan_hashes.py --only random maze --skip-scenarios
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from benchdata import movingai_dir

from robomove.benchmark import movingai
from robomove.dsl import load
from robomove.mapf import GridGraph, MapfResult, refine_plan, solve_lacam, solve_prioritized
from robomove.mapf.prioritized import PrioritizedOptions
from robomove.mapf.refine import RefineOptions
from robomove.planners import get_planner
from robomove.simulate import simulate

IntArray = npt.NDArray[np.int64]

INSTANCES: tuple[tuple[str, int], ...] = (
    ("random-32-32-10", 100),
    ("random-32-32-10", 200),
    ("random-32-32-10", 400),
    ("room-32-32-4", 200),
    ("maze-32-32-2", 100),
    ("warehouse-10-20-10-2-1", 500),
    ("warehouse-10-20-10-2-1", 1000),
    ("den520d", 500),
    ("den520d", 1000),
)
# the instances also planned under the standard rules (their branches of the conflict rule)
STANDARD = INSTANCES[:5]
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
# far beyond any run: the planners' own counts and rules end them, never the clock
NEVER = 1e6
SEED = 0
REFINE_ITERATIONS = 300
# the standalone prioritized planner's attempts (each failed one costs a full pass)
PRIORITIZED_ATTEMPTS = 2


def digest(paths: IntArray | None) -> str:
    """The first 16 hex digits of the SHA-256 of a plan's int64 bytes (or "none")."""
    if paths is None:
        return "none"
    arr = np.ascontiguousarray(np.asarray(paths, dtype=np.int64))
    h = hashlib.sha256(str(arr.shape).encode())
    h.update(arr.tobytes())
    return h.hexdigest()[:16]


def _deadline() -> float:
    return time.monotonic() + NEVER


def _prioritized(graph: GridGraph, starts: IntArray, goals: IntArray) -> MapfResult:
    rng = np.random.default_rng(SEED)
    return solve_prioritized(
        graph,
        starts,
        goals,
        deadline=_deadline(),
        rng=rng,
        **_prioritized_options(max_attempts=PRIORITIZED_ATTEMPTS),
    )


def _lacam(graph: GridGraph, starts: IntArray, goals: IntArray) -> MapfResult:
    rng = np.random.default_rng(SEED)
    return solve_lacam(graph, starts, goals, deadline=_deadline(), rng=rng)


def _hybrid(graph: GridGraph, starts: IntArray, goals: IntArray) -> MapfResult:
    """A chain with no clock in it: prioritized that gives up when stuck, LaCAM on failure."""
    rng = np.random.default_rng(SEED)
    first = solve_prioritized(
        graph,
        starts,
        goals,
        deadline=_deadline(),
        rng=rng,
        **_prioritized_options(partial=False, max_attempts=4, stop_when_stuck=True),
    )
    if first.status in ("solved", "infeasible"):
        return first
    return solve_lacam(graph, starts, goals, deadline=_deadline(), rng=rng)


def _prioritized_options(**kw: Any) -> dict[str, Any]:
    return {"options": PrioritizedOptions(**kw)}


def _refine_options() -> dict[str, Any]:
    return {"options": RefineOptions(max_iterations=REFINE_ITERATIONS)}


def _row(label: str, paths: IntArray | None, extra: str = "") -> str:
    return f"{digest(paths)}  {label}{extra}"


def movingai_lines(only: list[str], rules: list[bool], skip: set[str]) -> list[str]:
    """The hash lines of the MovingAI instances (`only`: map names containing one of them;
    `skip`: "map agents rule solver" labels left out, with the refinement of a hybrid one)."""
    out: list[str] = []
    folder = movingai_dir()
    solvers: tuple[tuple[str, Callable[[GridGraph, IntArray, IntArray], MapfResult]], ...] = (
        ("prioritized", _prioritized),
        ("lacam", _lacam),
        ("hybrid", _hybrid),
    )
    for standard in rules:
        rule = "standard" if standard else "strict"
        for name, agents in STANDARD if standard else INSTANCES:
            if only and not any(o in name for o in only):
                continue
            graph, starts, goals = movingai.benchmark_instance(
                folder, name, agents, standard_rules=standard
            )
            for solver, fn in solvers:
                if f"{name} {agents} {rule} {solver}" in skip:
                    continue
                t0 = time.monotonic()
                res = fn(graph, starts, goals)
                print(f"  {time.monotonic() - t0:.1f} s", file=sys.stderr)
                label = f"{name} {agents} {rule} {solver}"
                out.append(_row(label, res.paths, f" {res.status}"))
                print(out[-1], flush=True)
                if solver == "hybrid" and res.paths is not None and res.status == "solved":
                    refined = refine_plan(
                        graph,
                        res.paths,
                        goals,
                        deadline=_deadline(),
                        rng=np.random.default_rng(SEED),
                        **_refine_options(),
                    )
                    out.append(_row(f"{label}+refine{REFINE_ITERATIONS}", refined.paths))
                    print(out[-1], flush=True)
    return out


def scenario_lines() -> list[str]:
    """The hash lines of the bundled scenarios through the simulator and the lattice planners."""
    out: list[str] = []
    for path in sorted(SCENARIOS.glob("*.rmv")):
        scenario = load(path)
        for name in ("prioritized", "lacam", "hybrid"):
            planner = get_planner(name, refine=None if name == "hybrid" else 0.0)
            run = simulate(scenario, planner, time_limit=NEVER, rng=np.random.default_rng(SEED))
            h = hashlib.sha256()
            for robot in sorted(run.trajectory.tracks):
                track = run.trajectory.tracks[robot]
                h.update(robot.encode())
                h.update(np.ascontiguousarray(track.times, dtype=np.float64).tobytes())
                h.update(np.ascontiguousarray(track.xy, dtype=np.float64).tobytes())
            out.append(f"{h.hexdigest()[:16]}  {path.name} {name} {run.status}")
            print(out[-1], flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="*", default=[], help="map names containing these")
    parser.add_argument("--skip-scenarios", action="store_true", help="MovingAI instances only")
    parser.add_argument("--skip-movingai", action="store_true", help="bundled scenarios only")
    parser.add_argument("--strict-only", action="store_true", help="no standard-rules runs")
    parser.add_argument(
        "--skip",
        nargs="*",
        default=[],
        help='plans left out, as "MAP AGENTS RULE SOLVER" (e.g. "den520d 1000 strict prioritized")',
    )
    args = parser.parse_args(argv)
    rules = [False] if args.strict_only else [False, True]
    t0 = time.monotonic()
    lines: list[str] = []
    if not args.skip_movingai:
        lines += movingai_lines(args.only, rules, set(args.skip))
    if not args.skip_scenarios:
        lines += scenario_lines()
    total = hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]
    print(f"{total}  all {len(lines)} plans", flush=True)
    print(f"({time.monotonic() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
