"""``robomove run [FILE] [--planner P] [--time-limit S] [--horizon S] [--json]
[--trajectory OUT.json] [--gif OUT.gif [--fps N] [--scale K]] [--seed N]``:
simulate a scenario headless and judge the result.

Prints the results table (robot, priority, entered, arrived, distance, waiting, status) and
the independent checker's verdict with every violation; with ``--json`` prints exactly the
layout of results-json.md on standard output (diagnostics go to standard error). Exit codes:
0 when the run is solved and the checker finds nothing, 1 when the run completed otherwise,
2 for a bad scenario file or bad usage.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console

from robomove.cli._common import (
    EXIT_OK,
    EXIT_PROBLEMS,
    FPS,
    SCALE,
    SECONDS,
    SEED,
    add_refine_option,
    guarded,
    output_path,
    read_input,
    safe_markup,
)
from robomove.errors import RobomoveError
from robomove.model import PLANNERS, Scenario
from robomove.results import Results, compute_results, results_table, violations_table
from robomove.simulate import RunOutcome


def _positive(text: str) -> float:
    """A positive, finite number of seconds (argparse type of the time options)."""
    return SECONDS(text)


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``robomove run`` (other commands that run a scenario may reuse them)."""
    p.add_argument(
        "file",
        nargs="?",
        metavar="FILE",
        help="a .rmv scenario, or - for standard input (default: the bundled paper scenario)",
    )
    p.add_argument(
        "--planner",
        choices=PLANNERS,
        help="the planner (default: the scenario's `planner` setting, else hybrid)",
    )
    p.add_argument(
        "-t",
        "--time-limit",
        type=_positive,
        default=60.0,
        metavar="S",
        help="wall-clock seconds of planning for the whole run (default 60)",
    )
    p.add_argument(
        "--horizon",
        type=_positive,
        metavar="S",
        help="simulated seconds after which the run stops, cutting the plan (default: a bound "
        "derived from the scenario that stops only planners that never finish; "
        "docs/simulation.md)",
    )
    p.add_argument("--seed", type=SEED, default=0, metavar="N", help="random seed (default 0)")
    add_refine_option(p)


def register(subparsers: Any) -> None:
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run",
        help="simulate a scenario and check the result",
        description="Plan and simulate a scenario headless, print the results table and the "
        "checker's verdict. Exit 0 if solved and verified, 1 if not, 2 for bad input.",
    )
    add_run_arguments(p)
    p.add_argument(
        "--json", action="store_true", help="print the results as JSON (results-json.md)"
    )
    p.add_argument(
        "--trajectory",
        metavar="OUT.json",
        type=output_path,
        help="also write the trajectory (robomove-trajectory/1) to this file",
    )
    p.add_argument(
        "--gif", type=output_path, metavar="OUT.gif", help="also write an animated GIF of the run"
    )
    p.add_argument(
        "--fps",
        type=FPS,
        default=10.0,
        metavar="N",
        help="GIF frames a second (default 10)",
    )
    p.add_argument(
        "--scale",
        type=SCALE,
        default=1.0,
        metavar="K",
        help="GIF pixels per px (default 1)",
    )
    p.set_defaults(handler=handle_run)


# --------------------------------------------------------------------------- one run


@dataclass
class RunReport:
    """Everything ``robomove run`` shows: the simulated outcome and its results (the
    checker's violations included)."""

    outcome: RunOutcome
    results: Results
    scenario: Scenario

    @property
    def verified(self) -> bool:
        return self.results.verified

    @property
    def exit_code(self) -> int:
        return EXIT_OK if self.outcome.status == "solved" and self.verified else EXIT_PROBLEMS


def load_scenario(file: str | None) -> tuple[str, Scenario]:
    """Read and parse `file` (None: the bundled paper scenario); errors are RobomoveErrors.

    Returns the name to show for it and the scenario.
    """
    from robomove import dsl
    from robomove.fileio import read_text
    from robomove.resources import scenario_path

    if file is None:
        path = scenario_path()
        return "scenarios/paper.rmv", dsl.parse(read_text(path), file=str(path))
    name, text = read_input(file)
    return name, dsl.parse(text, file=name)


def run_file(
    file: str | None,
    *,
    planner: str | None = None,
    time_limit: float = 60.0,
    horizon: float | None = None,
    seed: int = 0,
    refine: float | None = None,
) -> RunReport:
    """Load, simulate and check one scenario; `refine` as in robomove.planners.get_planner."""
    from robomove.planners import get_planner
    from robomove.simulate import simulate
    from robomove.verify import verify

    source, scenario = load_scenario(file)
    outcome = simulate(
        scenario,
        get_planner(planner or scenario.planner, refine=refine),
        horizon=horizon,
        time_limit=time_limit,
        rng=np.random.default_rng(seed),
    )
    results = compute_results(
        scenario,
        outcome.trajectory,
        violations=verify(scenario, outcome.trajectory),
        status=outcome.status,
        planner=outcome.planner,
        plan_seconds=outcome.plan_seconds,
        stats=outcome.stats,
        messages=outcome.messages,
    )
    results.scenario = source
    rank = {name: i for i, name in enumerate(outcome.priority)}
    results.robots.sort(key=lambda r: rank.get(r.name, len(rank)))
    return RunReport(outcome, results, scenario)


# --------------------------------------------------------------------------- output


def print_report(report: RunReport, console: Console) -> None:
    """The results table, the run's figures, the messages and the checker's verdict."""
    out = report.outcome
    title = safe_markup(
        f"{report.results.title or report.results.scenario} — planner {out.planner}"
    )
    console.print(results_table(report.results, title=title))
    console.print(
        f"status [bold]{out.status}[/]; planning {out.plan_seconds:.3f} s over "
        f"{out.replans} plan(s); the run ended at {out.trajectory.end_time:.2f} s"
    )
    for m in out.messages:
        console.print(f"  {m}", markup=False, highlight=False)
    if report.verified:
        console.print("checker: [green]verified[/], no violations")
    else:
        console.print(f"checker: [red]{len(report.results.violations)} violation(s)[/]")
        console.print(violations_table(report.results.violations))


def export_outputs(args: argparse.Namespace, report: RunReport) -> None:
    """Write the files the options ask for. The trajectory is written atomically.

    This is the one place that receives the finished run to write files from it; further
    outputs (an animated GIF: ``--gif OUT.gif --fps --scale``) belong here.
    """
    from robomove.fileio import atomic_write_text

    if getattr(args, "trajectory", None):
        try:
            atomic_write_text(args.trajectory, report.outcome.trajectory.dumps() + "\n")
        except OSError as exc:
            raise RobomoveError(f"{args.trajectory}: cannot write: {exc.strerror}") from None
    if getattr(args, "gif", None):
        from robomove.render.gif import write_gif

        try:
            write_gif(
                report.scenario,
                report.outcome.trajectory,
                args.gif,
                fps=args.fps,
                scale=args.scale,
                results=report.results,
                violations=report.results.violations,
            )
        except OSError as exc:
            raise RobomoveError(f"{args.gif}: cannot write: {exc.strerror}") from None


def handle_run(args: argparse.Namespace) -> int:
    """The ``run`` handler: returns the exit code."""

    def go() -> int:
        report = run_file(
            args.file,
            planner=args.planner,
            time_limit=args.time_limit,
            horizon=args.horizon,
            seed=args.seed,
            refine=args.refine,
        )
        export_outputs(args, report)
        if args.json:
            print(json.dumps(report.results.to_json(), indent=1))
            for m in report.outcome.messages:
                print(m, file=sys.stderr)
        else:
            print_report(report, Console(highlight=False))
        return report.exit_code

    return guarded(go)
