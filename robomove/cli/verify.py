"""``robomove verify SCENARIO TRAJECTORY.json [--json]``: check a saved trajectory.

Loads the scenario (.rmv) and the trajectory (``robomove-trajectory/1``, docs/checker.md),
runs the independent checker on it completely (the goals too: a robot present at the end and
not on its goal is a ``not-at-goal`` violation) and prints every violation as a table, or
with ``--json`` a JSON object
``{"format": "robomove-verify/1", "scenario", "trajectory", "verified", "violations"}`` whose
violations have the layout of the results JSON. Exit codes: 0 clean, 1 violations
found, 2 bad input (a missing or malformed file; the message, never a traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from robomove.cli._common import (
    EXIT_OK,
    EXIT_PROBLEMS,
    guarded,
    read_input,
    safe_markup,
    safe_text,
)


def register(subparsers: Any) -> None:
    """Add the ``verify`` sub-command."""
    p = subparsers.add_parser(
        "verify",
        help="check a saved trajectory against its scenario",
        description="Run the independent continuous-time checker on a trajectory file. "
        "Exit 0 if it is valid, 1 if it has violations, 2 for bad input.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="the .rmv scenario file")
    p.add_argument(
        "trajectory",
        metavar="TRAJECTORY.json",
        help="the trajectory (robomove-trajectory/1), or - for standard input",
    )
    p.add_argument("--json", action="store_true", help="print the violations as JSON")
    p.set_defaults(handler=run_verify)


def run_verify(args: argparse.Namespace) -> int:
    return guarded(lambda: _run(args))


def _run(args: argparse.Namespace) -> int:
    from robomove.cli.tables import violations_table
    from robomove.dsl import load
    from robomove.trajectory import Trajectory
    from robomove.verify import verify

    scenario = load(args.scenario)
    name, text = read_input(args.trajectory)
    trajectory = Trajectory.loads(text, file=name)
    violations = verify(scenario, trajectory, goals=True)
    if args.json:
        data = {
            "format": "robomove-verify/1",
            "scenario": args.scenario,
            "trajectory": name,
            "verified": not violations,
            "violations": [v.to_json() for v in violations],
        }
        sys.stdout.write(json.dumps(data, indent=1) + "\n")
    else:
        from rich.console import Console

        console = Console(highlight=False)
        if violations:
            console.print(violations_table(violations, title=safe_markup(f"{name}: violations")))
            console.print(f"{len(violations)} violation(s)")
        else:
            robots = sum(1 for t in trajectory.tracks.values() if len(t.times))
            console.print(
                safe_text(
                    f"{name}: verified: every robot on its goal, no violations "
                    f"({robots} robots, {trajectory.end_time:g} s)"
                )
            )
    return EXIT_PROBLEMS if violations else EXIT_OK
