"""``robomove run [FILE] [--planner P] [--time-limit S] [--horizon S] [--json]
[--trajectory OUT.json] [--seed N]``: simulate a scenario headless and judge the result.

Prints the results table (robot, priority, entered, arrived, distance, waiting, status) and
the independent checker's verdict with every violation; with ``--json`` prints exactly the
layout of results-json.md on standard output (diagnostics go to standard error). Exit codes:
0 when the run is solved and the checker finds nothing, 1 when the run completed otherwise,
2 for a bad scenario file or bad usage.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from robomove.cli._common import EXIT_OK, EXIT_PROBLEMS, guarded, read_input
from robomove.errors import RobomoveError
from robomove.model import PLANNERS, Scenario
from robomove.simulate import RunOutcome
from robomove.verify import Violation

RESULTS_FORMAT = "robomove-results/1"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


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
        help="simulated seconds after which the run stops (default: derived from the scenario, "
        "see docs/simulation.md)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")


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
        help="also write the trajectory (robomove-trajectory/1) to this file",
    )
    p.set_defaults(handler=handle_run)


# --------------------------------------------------------------------------- one run


@dataclass
class RunReport:
    """Everything ``robomove run`` shows: the outcome, its checked violations, the source."""

    source: str
    outcome: RunOutcome
    violations: list[Violation]

    @property
    def scenario(self) -> Scenario:
        return self.outcome.scenario

    @property
    def verified(self) -> bool:
        return not self.violations

    @property
    def exit_code(self) -> int:
        return EXIT_OK if self.outcome.status == "solved" and self.verified else EXIT_PROBLEMS


def load_scenario(file: str | None) -> tuple[str, Scenario]:
    """Read and parse `file` (None: the bundled paper scenario); errors are RobomoveErrors."""
    from robomove import dsl
    from robomove.resources import scenario_path

    if file is None:
        path = scenario_path()
        name, text = str(path), path.read_text(encoding="utf-8")
        display = "scenarios/paper.rmv"
    else:
        name, text = read_input(file)
        display = name
    return display, dsl.parse(text, file=name)


def run_file(
    file: str | None,
    *,
    planner: str | None = None,
    time_limit: float = 60.0,
    horizon: float | None = None,
    seed: int = 0,
) -> RunReport:
    """Load, simulate and check one scenario."""
    from robomove.planners import get_planner
    from robomove.simulate import simulate
    from robomove.verify import verify

    source, scenario = load_scenario(file)
    chosen = planner or scenario.planner
    outcome = simulate(
        scenario,
        get_planner(chosen),
        horizon=horizon,
        time_limit=time_limit,
        rng=np.random.default_rng(seed),
    )
    return RunReport(source, outcome, verify(scenario, outcome.trajectory))


# --------------------------------------------------------------------------- results


def robot_rows(outcome: RunOutcome) -> list[dict[str, Any]]:
    """Per robot, in priority order: the results-json.md fields."""
    sc = outcome.scenario
    traj = outcome.trajectory
    robots = {r.name: r for r in sc.all_robots()}
    rows = []
    for name in outcome.priority:
        robot = robots[name]
        tr = traj.tracks.get(name)
        row: dict[str, Any] = {
            "name": name,
            "priority": robot.priority,
            "entered": None,
            "arrived": None,
            "distance": 0.0,
            "waiting": 0.0,
            "status": "never_entered",
        }
        if tr is None or not len(tr.times):
            rows.append(row)
            continue
        times, xy = tr.times, tr.xy
        row["entered"] = float(times[0])
        steps = np.diff(xy, axis=0)
        row["distance"] = float(np.sum(np.hypot(steps[:, 0], steps[:, 1])))
        at_goal = np.all(np.abs(xy - np.asarray(robot.goal)) <= 1e-6, axis=1)
        if tr.left is not None:
            row["status"] = "removed"
            stop = tr.left
        elif at_goal[-1]:
            k = len(at_goal) - 1
            while k > 0 and at_goal[k - 1]:
                k -= 1
            row["arrived"] = float(times[k])
            row["status"] = "arrived"
            stop = float(times[k])
        else:
            row["status"] = "not_arrived"
            stop = traj.end_time
        still = np.all(np.abs(steps) <= 1e-12, axis=1)
        dts = np.diff(np.minimum(times, stop))
        waiting = float(np.sum(dts[still]))
        if tr.left is None and not at_goal[-1]:
            waiting += max(0.0, traj.end_time - float(times[-1]))  # standing still to the end
        row["waiting"] = waiting
        rows.append(row)
    return rows


def results_json(report: RunReport) -> dict[str, Any]:
    """The object of results-json.md."""
    out = report.outcome
    rows = robot_rows(out)
    arrivals = [r["arrived"] for r in rows if r["arrived"] is not None]
    return {
        "format": RESULTS_FORMAT,
        "scenario": report.source,
        "title": report.scenario.title,
        "planner": out.planner,
        "status": out.status,
        "plan_seconds": round(out.plan_seconds, 6),
        "makespan": max(arrivals) if arrivals else None,
        "sum_of_arrival_times": float(sum(arrivals)),
        "robots": rows,
        "violations": [v.to_json() for v in report.violations],
        "verified": report.verified,
    }


def _t(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def results_table(report: RunReport) -> Table:
    """The results as a rich table, one row per robot in priority order."""
    out = report.outcome
    title = report.scenario.title or report.source
    table = Table(title=f"{title} — planner {out.planner}")
    for col, justify in (
        ("robot", "left"),
        ("priority", "right"),
        ("entered", "right"),
        ("arrived", "right"),
        ("distance", "right"),
        ("waiting", "right"),
        ("status", "left"),
    ):
        table.add_column(col, justify=justify)  # type: ignore[arg-type]
    styles = {"arrived": "green", "removed": "cyan", "not_arrived": "red", "never_entered": "red"}
    for r in robot_rows(out):
        table.add_row(
            r["name"],
            str(r["priority"]),
            _t(r["entered"]),
            _t(r["arrived"]),
            f"{r['distance']:.1f}",
            f"{r['waiting']:.2f}",
            f"[{styles[r['status']]}]{r['status']}[/]",
        )
    return table


def print_report(report: RunReport, console: Console) -> None:
    """The table, the run's figures, the messages and the checker's verdict."""
    out = report.outcome
    data = results_json(report)
    console.print(results_table(report))
    makespan = _t(data["makespan"])
    console.print(
        f"status [bold]{out.status}[/]  makespan {makespan}  "
        f"sum of arrival times {data['sum_of_arrival_times']:.2f}  "
        f"planning {out.plan_seconds:.3f} s ({out.replans} plans)  "
        f"ended at {out.trajectory.end_time:.2f}"
    )
    for m in out.messages:
        console.print(f"  {m}", markup=False, highlight=False)
    if report.verified:
        console.print("checker: [green]verified[/], no violations")
        return
    console.print(f"checker: [red]{len(report.violations)} violation(s)[/]")
    vt = Table(show_header=True)
    for col in ("kind", "subjects", "time", "where", "detail"):
        vt.add_column(col)
    for v in report.violations:
        vt.add_row(
            v.kind,
            ", ".join(v.subjects),
            f"{v.time:.3f}",
            f"({v.where[0]:.1f}, {v.where[1]:.1f})",
            v.detail,
        )
    console.print(vt)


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


def handle_run(args: argparse.Namespace) -> int:
    """The ``run`` handler: returns the exit code."""

    def go() -> int:
        report = run_file(
            args.file,
            planner=args.planner,
            time_limit=args.time_limit,
            horizon=args.horizon,
            seed=args.seed,
        )
        export_outputs(args, report)
        if args.json:
            print(json.dumps(results_json(report), indent=1))
            for m in report.outcome.messages:
                print(m, file=sys.stderr)
        else:
            print_report(report, Console(highlight=False))
        return report.exit_code

    return guarded(go)
