"""SIPP's hot loops timed: prioritized planning's searches on the shipped MovingAI maps.

Two measures per instance (scenario 1, the first N agents, strict rules unless told):

- ``pass``: one pass of prioritized planning, the robots in shortest-first order, each planned
  by SIPP around the robots before it (`plan_one`: with the start guard, then without; the
  heuristic weighted as in the first attempt, or by ``--weight``) and reserved; no repair.
  Only the pass is timed: the distance tables and the instance are made before.
- ``solve``: `solve_prioritized` with its default options, distance tables given.

Each row prints CPU seconds (process time) beside wall seconds, the states expanded (``pass``)
and a hash of the plan, so that two trees can be seen to plan alike. Every measurement runs in
a child process of its own with ``PYTHONPATH`` naming the tree it measures: this tree, and with
``--old DIR ...`` other trees (for example the one before the discrete core was re-housed,
``git archive 4fb7ad0^ | tar -x -C DIR``, whose single-loop search lives in
robomove/mapf/prioritized.py), each named by its folder's name. The trees alternate: this one,
then each other one, again, ... per instance and repetition, and the 1-minute load average is
printed beside each row.

``--instructions`` runs the ``pass`` children under ``valgrind --tool=callgrind`` instead and
prints the instructions the pass executed: the count of a child that makes the pass, minus that
of one that stops before it (same imports, instance and distance tables). These counts do not
depend on the machine's load (the same child counted again differs by a few million).

    .venv/bin/python bench/sipp_bench.py                                  # this tree alone
    .venv/bin/python bench/sipp_bench.py --old /tmp/sipp_old --repeat 5
    .venv/bin/python bench/sipp_bench.py --old /tmp/sipp_old --instructions \\
        --instance random-32-32-10:100 maze-32-32-2:40
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median
from typing import Any

import numpy as np
from benchdata import movingai_dir

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_INSTANCES = ("random-32-32-10:200", "maze-32-32-2:100")
WEIGHT = 1.1  # the heuristic's weight in prioritized planning's shortest-first attempts
NEVER = 1e6  # seconds: a deadline no run reaches


def _digest(paths: list[list[int]]) -> str:
    """The first 12 hex digits of a SHA-256 of the paths."""
    h = hashlib.sha256()
    for p in paths:
        h.update(np.asarray(p, dtype=np.int64).tobytes())
        h.update(b"|")
    return h.hexdigest()[:12]


class _Tree:
    """The pieces of the tree on the import path that a pass needs, in either layout: the
    reservation table and `plan_one` of robomove.mapf.attempt, or the single-loop search's
    `_World` and `_plan_one` of robomove.mapf.prioritized (the tree before the split)."""

    def __init__(self) -> None:
        movingai: Any
        try:
            movingai = importlib.import_module("robomove.benchmark.movingai")
        except ModuleNotFoundError:
            movingai = importlib.import_module("robomove.movingai")
        self.instance = movingai.benchmark_instance
        self.distance_table = importlib.import_module("robomove.mapf.distances").distance_table
        self.solve = importlib.import_module("robomove.mapf.prioritized").solve_prioritized
        try:
            self.attempt: Any = importlib.import_module("robomove.mapf.attempt")
        except ModuleNotFoundError:
            self.attempt = None
        self.prioritized: Any = importlib.import_module("robomove.mapf.prioritized")

    def plan_pass(
        self, graph: Any, starts: Any, goals: Any, dist: Any, weight: float
    ) -> tuple[list[Any], int]:
        """One pass in shortest-first order, the searches' heuristic weighted by `weight`; the
        paths (None for a failed robot) and the states expanded."""
        n = len(starts)
        length = dist[np.arange(n), starts]
        order = [int(a) for a in np.lexsort((np.arange(n), length))]
        deadline = time.monotonic() + NEVER
        s_list, g_list = starts.tolist(), goals.tolist()
        if self.attempt is not None:
            problem = self.attempt.Problem(graph, starts, goals, dist)
            table = importlib.import_module("robomove.mapf.reservations").ReservationTable(
                graph, s_list, set()
            )
            table.weight = weight
            plan = self.attempt.plan_one

            def one(i: int) -> Any:
                return plan(table, problem, i, deadline)
        else:
            table = self.prioritized._World(graph, s_list, set())
            table.weight = weight
            budget = 10 * graph.num_nodes + 10000
            plan = self.prioritized._plan_one

            def one(i: int) -> Any:
                return plan(table, i, s_list[i], g_list[i], dist, deadline, budget)

        paths: list[Any] = [None] * n
        for i in order:
            path = one(i)
            if path is not None:
                table.reserve(i, path)
                paths[i] = path
        return paths, int(table.expanded)


def child(kind: str, spec: str, standard: bool, skip_pass: bool, weight: float) -> dict[str, Any]:
    """One measurement on the tree on the import path (see the module docstring)."""
    tree = _Tree()
    name, agents = spec.split(":")
    graph, starts, goals = tree.instance(movingai_dir(), name, int(agents), standard_rules=standard)
    dist = tree.distance_table(graph, goals)
    row: dict[str, Any] = {"tree": str(Path(tree.prioritized.__file__).parents[2])}
    if skip_pass:
        return row
    c0, w0 = time.process_time(), time.perf_counter()
    if kind == "pass":
        paths, expanded = tree.plan_pass(graph, starts, goals, dist, weight)
        row["expanded"] = expanded
        row["failed"] = sum(p is None for p in paths)
        row["plan"] = _digest([p or [] for p in paths])
    else:
        res = tree.solve(
            graph,
            starts,
            goals,
            deadline=time.monotonic() + NEVER,
            rng=np.random.default_rng(0),
            distances=dist,
        )
        row["status"] = res.status
        row["plan"] = _digest(res.paths.T.tolist()) if res.paths is not None else "none"
    row["cpu"] = time.process_time() - c0
    row["wall"] = time.perf_counter() - w0
    return row


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    env["PYTHONHASHSEED"] = "0"  # the same dictionaries, so the same instruction counts
    return env


def _child_args(kind: str, spec: str, standard: bool, weight: float) -> list[str]:
    args = [sys.executable, str(Path(__file__).resolve()), "--child", kind, "--instance", spec]
    args += ["--weight", repr(weight)]
    return [*args, "--standard-rules"] if standard else args


def run_child(tree: Path, kind: str, spec: str, standard: bool, weight: float) -> dict[str, Any]:
    """One measurement in a child process on `tree`."""
    out = subprocess.run(
        _child_args(kind, spec, standard, weight),
        env=_env(tree),
        cwd=tempfile.gettempdir(),
        capture_output=True,
        text=True,
        check=True,
    )
    row: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return row


def instructions(tree: Path, spec: str, standard: bool, skip_pass: bool, weight: float) -> int:
    """The instructions callgrind counts for one ``pass`` child on `tree` (or for one that
    stops before the pass)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={tmp}/callgrind.out",
            *_child_args("pass", spec, standard, weight),
        ]
        if skip_pass:
            cmd.append("--skip-pass")
        out = subprocess.run(
            cmd, env=_env(tree), cwd=tmp, capture_output=True, text=True, check=True
        )
    found = re.search(r"Collected\s*:\s*(\d+)", out.stderr)
    if found is None:
        raise RuntimeError(f"no instruction count in valgrind's output:\n{out.stderr}")
    return int(found.group(1))


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def _label(tree: Path) -> str:
    return "new" if tree == ROOT else tree.name


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--instance", nargs="*", default=list(DEFAULT_INSTANCES), help="MAP:AGENTS pairs"
    )
    parser.add_argument("--kind", nargs="*", default=["pass", "solve"], choices=["pass", "solve"])
    parser.add_argument("--repeat", type=int, default=3, help="measurements per tree")
    parser.add_argument(
        "--old", type=Path, nargs="*", default=[], help="other trees to alternate with this one"
    )
    parser.add_argument("--standard-rules", action="store_true", help="right-angle following")
    parser.add_argument(
        "--weight", type=float, default=WEIGHT, help="the heuristic's weight in the pass"
    )
    parser.add_argument("--instructions", action="store_true", help="callgrind counts (pass)")
    parser.add_argument("--child", choices=["pass", "solve"], help=argparse.SUPPRESS)
    parser.add_argument("--skip-pass", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        row = child(args.child, args.instance[0], args.standard_rules, args.skip_pass, args.weight)
        print(json.dumps(row))
        return 0
    trees = [ROOT, *(t.resolve() for t in args.old)]
    rule = "standard" if args.standard_rules else "strict"
    print(
        f"rules {rule}, pass weight {args.weight}; trees: "
        + ", ".join(f"{_label(t)} {t}" for t in trees)
    )
    if args.instructions:
        print("instance | tree | instructions of the pass | whole child | load")
        for spec in args.instance:
            for tree in trees:
                base = instructions(tree, spec, args.standard_rules, True, args.weight)
                whole = instructions(tree, spec, args.standard_rules, False, args.weight)
                label = _label(tree)
                print(f"{spec} | {label} | {whole - base:,} | {whole:,} | {_load()}", flush=True)
        return 0
    print("instance | kind | tree | cpu s | wall s | expanded | plan | load")
    runs: dict[tuple[str, str, str], list[tuple[float, float]]] = {}
    for spec in args.instance:
        for kind in args.kind:
            for _ in range(args.repeat):
                for tree in trees:
                    load = _load()
                    row = run_child(tree, kind, spec, args.standard_rules, args.weight)
                    extra = row.get("expanded", row.get("status", ""))
                    print(
                        f"{spec} | {kind} | {_label(tree)} | {row['cpu']:.3f} | "
                        f"{row['wall']:.3f} | {extra} | {row['plan']} | {load}",
                        flush=True,
                    )
                    runs.setdefault((spec, kind, _label(tree)), []).append(
                        (row["cpu"], row["wall"])
                    )
    print("\ninstance | kind | tree | cpu s min / median | wall s min / median | runs")
    for (spec, kind, label), times in runs.items():
        cpu, wall = sorted(t[0] for t in times), sorted(t[1] for t in times)
        print(
            f"{spec} | {kind} | {label} | {cpu[0]:.3f} / {median(cpu):.3f} | "
            f"{wall[0]:.3f} / {median(wall):.3f} | {len(times)}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
