"""``robomove demo`` (what ``make demo`` runs): the paper scenario, played and reported.

Plans the bundled paper scenario, writes its report (run.gif, summary.png, report.md) into
``./report/``, then plays it in the terminal, or prints the results table when standard
output is not a terminal.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from robomove.cli._common import guarded
from robomove.model import PLANNERS


def _cmd_demo(args: argparse.Namespace) -> int:
    def body() -> int:
        from rich.console import Console

        from robomove.cli.run import exit_code, run_file
        from robomove.cli.view import play_interactive, print_summary
        from robomove.report import write_report

        console = Console()
        run = run_file(None, planner=args.planner)
        files = write_report(run, args.output)
        if sys.stdout.isatty() and not args.no_play:
            play_interactive(run, console)
        else:
            print_summary(run, console)
        print(f"report written: {files.markdown} (animation {files.gif}, picture {files.png})")
        return exit_code(run)

    return guarded(body)


def register(subparsers: Any) -> None:
    """Add the `demo` sub-command."""
    demo = subparsers.add_parser(
        "demo",
        help="play the paper's scenario and write its report into ./report/",
        description="Plan the bundled paper scenario, write report/run.gif, "
        "report/summary.png and report/report.md, and play it in the terminal (q quits).",
    )
    demo.add_argument("--planner", choices=PLANNERS, help="planner to use (default: the file's)")
    demo.add_argument("-o", "--output", default="report", metavar="DIR", help="report folder")
    demo.add_argument("--no-play", action="store_true", help="only print the results")
    demo.set_defaults(handler=_cmd_demo)
