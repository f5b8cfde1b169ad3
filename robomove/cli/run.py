"""``robomove run [FILE] [--planner P] [--time-limit S] [--horizon S] [--json]
[--trajectory OUT.json] [--gif OUT.gif [--fps N] [--scale K]] [--seed N]``:
simulate a scenario headless and judge the result.

Prints the results table (robot, priority, entered, arrived, distance, waiting, status), the
run's status and why it is not solved, and the independent checker's verdict with every
violation; with ``--json`` prints the ``robomove-results/1`` object of docs/results.md on
standard output (failures and messages also go to standard error). Exit codes: 0 when the run
is solved (every robot arrived and the checker found nothing), 1 for any other status, 2 for
a bad scenario file or bad usage.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import TYPE_CHECKING, Any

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
from robomove.model import PLANNERS

if TYPE_CHECKING:
    from rich.console import Console

    from robomove.run import Run


def _positive(text: str) -> float:
    """A positive, finite number of seconds (argparse type of the time options)."""
    return SECONDS(text)


def add_run_arguments(p: argparse.ArgumentParser, *, file_required: bool = False) -> None:
    """The options of a command that runs a scenario (run, play, report): the file, planner,
    time limit, horizon, seed and refinement."""
    if file_required:
        p.add_argument("file", metavar="FILE", help="a .rmv scenario, or - for standard input")
    else:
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
        "checker's verdict. Exit 0 if solved (every robot arrived, the checker found nothing), "
        "1 if not, 2 for bad input.",
    )
    add_run_arguments(p)
    p.add_argument(
        "--json", action="store_true", help="print the results as JSON (docs/results.md)"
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
        default=None,
        metavar="K",
        help="GIF pixels per px (default: at most 1, the longer side at most about 1000 px)",
    )
    p.set_defaults(handler=handle_run)


# --------------------------------------------------------------------------- one run


def exit_code(run: Run) -> int:
    """0 when the run is solved (every robot arrived, the checker found nothing), else 1."""
    return EXIT_OK if run.solved else EXIT_PROBLEMS


def run_file(
    file: str | None,
    *,
    planner: str | None = None,
    time_limit: float = 60.0,
    horizon: float | None = None,
    seed: int = 0,
    refine: float | None = None,
) -> Run:
    """Load (``-``: standard input; None: the bundled paper scenario), simulate and judge one
    scenario through robomove.run, showing its progress on standard error when that is a
    terminal (robomove.cli.progress.run_progress)."""
    from robomove import run as one_run
    from robomove.cli.progress import run_progress

    t0 = time.perf_counter()
    if file == "-":
        source, text = read_input(file)
        scenario = one_run.parse_text(text, source)
    else:
        source, scenario = one_run.load(file)
    loaded = time.perf_counter() - t0
    with run_progress() as progress:
        return one_run.execute(
            scenario,
            source=source,
            planner=planner,
            refine=refine,
            seed=seed,
            time_limit=time_limit,
            horizon=horizon,
            load_seconds=loaded,
            progress=progress,
        )


# --------------------------------------------------------------------------- output


def print_report(run: Run, console: Console) -> None:
    """The results table, the run's figures, why it is not solved, the messages and the
    checker's verdict."""
    from robomove.cli.tables import failures_table, results_table, violations_table

    res = run.results
    title = safe_markup(f"{run.title} — planner {res.planner}")
    console.print(results_table(res, title=title))
    plan = "-" if res.plan_seconds is None else f"{res.plan_seconds:.3f}"
    console.print(
        f"status [bold]{res.status}[/]; planning {plan} s over {res.replans} plan(s); "
        f"the run ended at {res.end_time:.2f} s"
    )
    if res.failures:
        console.print(failures_table(res.failures))
    for m in res.messages:
        console.print(f"  {m}", markup=False, highlight=False)
    if res.stats.get("refine_stop") == "interrupted":
        console.print("refinement interrupted (Ctrl-C): the run kept the best plan found by then")
    if run.verified:
        console.print("checker: [green]verified[/], no violations")
    else:
        console.print(f"checker: [red]{len(res.violations)} violation(s)[/]")
        console.print(violations_table(res.violations))


def export_outputs(args: argparse.Namespace, run: Run) -> None:
    """Write the files the options ask for (trajectory, GIF), each atomically."""
    from robomove.fileio import atomic_write_text

    if getattr(args, "trajectory", None):
        try:
            atomic_write_text(args.trajectory, run.trajectory.dumps() + "\n")
        except OSError as exc:
            raise RobomoveError(f"{args.trajectory}: cannot write: {exc.strerror}") from None
    if getattr(args, "gif", None):
        from robomove.cli.progress import frame_progress
        from robomove.render.gif import write_gif

        try:
            with frame_progress("GIF") as progress:
                write_gif(
                    run.scenario,
                    run.trajectory,
                    args.gif,
                    fps=args.fps,
                    scale=args.scale,
                    results=run.results,
                    progress=progress,
                )
        except OSError as exc:
            raise RobomoveError(f"{args.gif}: cannot write: {exc.strerror}") from None


def start_run(args: argparse.Namespace) -> Run:
    """The run the options of `add_run_arguments` ask for, through robomove.run."""
    return run_file(
        args.file,
        planner=args.planner,
        time_limit=args.time_limit,
        horizon=args.horizon,
        seed=args.seed,
        refine=args.refine,
    )


def handle_run(args: argparse.Namespace) -> int:
    """The ``run`` handler: returns the exit code."""

    def go() -> int:
        run = start_run(args)
        export_outputs(args, run)
        if args.json:
            print(json.dumps(run.results.to_json(), indent=1))
            for f in run.results.failures:
                print(f"{f.rule}: {f.message}", file=sys.stderr)
            for m in run.results.messages:
                print(m, file=sys.stderr)
        else:
            from rich.console import Console

            print_report(run, Console(highlight=False))
        return exit_code(run)

    return guarded(go)
