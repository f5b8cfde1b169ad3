"""``robomove play [FILE]`` and ``robomove report FILE -o DIR``: watching and reporting a run.

`play` plans and simulates the scenario (the bundled paper scenario when no file is given)
and plays it in the terminal with rich Live: space pause/resume, "." one step while paused,
"+"/"-" speed, "r" restart, "q" quit. The terminal is put in cbreak mode only here, and
restored on quit, Ctrl-C or an error. When standard output is not a terminal it prints the
results table instead. `report` writes run.gif, summary.png and report.md into a folder.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.table import Table

from robomove import resources
from robomove.cli._common import (
    EXIT_OK,
    EXIT_PROBLEMS,
    FPS,
    SCALE,
    SECONDS,
    NumberIn,
    add_refine_option,
    guarded,
    output_path,
    safe_markup,
    safe_text,
)
from robomove.errors import RobomoveError
from robomove.model import PLANNERS
from robomove.render.terminal import Playback, RunInfo, TerminalView
from robomove.report import RunRecord, quality, robot_rows, write_report

DEFAULT_VIEW_FPS = 30.0


# --------------------------------------------------------------------------- the run itself


def run_scenario(
    path: str | None,
    *,
    planner: str | None = None,
    time_limit: float = 60.0,
    refine: float | None = None,
) -> RunRecord:
    """Load, plan, simulate and check one scenario file (None: the bundled paper scenario)."""
    from robomove.dsl import load
    from robomove.planners import get_planner
    from robomove.results import compute_results
    from robomove.simulate import simulate
    from robomove.verify import verify

    source = str(resources.scenario_path()) if path is None else path
    if not Path(source).is_file():
        raise RobomoveError(f"{source}: no such file")
    scenario = load(source)
    name = planner or scenario.planner
    outcome = simulate(scenario, get_planner(name, refine=refine), time_limit=time_limit)
    violations = verify(scenario, outcome.trajectory)
    results = compute_results(
        scenario,
        outcome.trajectory,
        violations=violations,
        status=str(outcome.status),
        planner=name,
        plan_seconds=float(outcome.plan_seconds),
        stats=outcome.stats,
        messages=outcome.messages,
    )
    return RunRecord(
        scenario=scenario,
        trajectory=outcome.trajectory,
        planner=name,
        status=str(outcome.status),
        plan_seconds=float(outcome.plan_seconds),
        stats=dict(outcome.stats),
        results=results,
        violations=violations,
        checked=True,
        messages=list(outcome.messages),
    )


def exit_code(record: RunRecord) -> int:
    """0 when every robot arrived and the checker found nothing, else 1."""
    return EXIT_OK if record.status == "solved" and record.verified else EXIT_PROBLEMS


def results_table(record: RunRecord) -> Table:
    """The results as a rich table (robomove.results' own for a real run)."""
    from robomove.results import Results
    from robomove.results import results_table as make_table

    if isinstance(record.results, Results):
        title = record.results.title
        return make_table(record.results, title=None if title is None else safe_markup(title))
    table = Table(title=None if record.title is None else safe_text(record.title))
    for col in ("robot", "priority", "entered", "arrived", "distance", "status"):
        table.add_column(col, justify="left" if col in ("robot", "status") else "right")
    for r in robot_rows(record):
        table.add_row(
            r.name,
            str(r.priority),
            "" if r.entered is None else f"{r.entered:.1f}",
            "" if r.arrived is None else f"{r.arrived:.1f}",
            "" if r.distance is None else f"{r.distance:.0f}",
            r.status.replace("_", " "),
        )
    q = quality(record)
    makespan = "-" if q["makespan"] is None else f"{q['makespan']:.1f}"
    total = "-" if q["sum_of_arrival_times"] is None else f"{q['sum_of_arrival_times']:.1f}"
    table.caption = (
        f"{record.planner or '-'}: {record.status or '-'}; makespan {makespan} s; "
        f"sum of arrival times {total} s; {record.verdict()}"
    )
    return table


def print_summary(record: RunRecord, console: Console) -> None:
    """The non-terminal output: the results table (its caption: figures and verdict)."""
    console.print(results_table(record))
    for v in record.violations:
        console.print(f"  {v.kind}: {', '.join(v.subjects)} at {v.time:.2f} s", highlight=False)


# --------------------------------------------------------------------------- the keyboard


@contextlib.contextmanager
def cbreak_keys() -> Iterator[int | None]:
    """Put standard input in cbreak mode (keys arrive at once, unechoed); restore after.

    Yields the file descriptor to read keys from, or None when standard input is not a
    terminal (the playback then runs to its end without keys). Ctrl-C still interrupts.
    """
    if not sys.stdin.isatty():
        yield None
        return
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        yield fd
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


def _read_keys(fd: int | None, timeout: float) -> str:
    """Characters typed within `timeout` seconds (waits that long when nothing comes)."""
    if fd is None:
        time.sleep(max(0.0, timeout))
        return ""
    ready, _, _ = select.select([fd], [], [], max(0.0, timeout))
    if not ready:
        return ""
    return os.read(fd, 64).decode("utf-8", errors="ignore")


def play_interactive(
    record: RunRecord,
    console: Console,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_VIEW_FPS,
    trails: bool = True,
    hold_at_end: float = 3.0,
) -> None:
    """Play the run in the terminal until "q".

    Without a keyboard (standard input not a terminal) it ends by itself `hold_at_end`
    seconds after the end of the run.
    """
    view = TerminalView(
        record.scenario,
        record.trajectory,
        results=record.results,
        violations=record.violations,
        info=RunInfo(record.planner, record.plan_seconds, record.status, record.title),
        trails=trails,
    )
    playback = Playback(end_time=record.trajectory.end_time, speed=speed)
    period = 1.0 / fps
    with (
        cbreak_keys() as fd,
        Live(console=console, screen=True, auto_refresh=False, redirect_stdout=False) as live,
    ):
        last = time.monotonic()
        finished_at: float | None = None
        while True:
            width, height = console.size
            live.update(view.screen(playback, width, height), refresh=True)
            if fd is None and playback.finished:
                # No keyboard: hold the last picture a moment, then end by ourselves.
                finished_at = last if finished_at is None else finished_at
                if time.monotonic() - finished_at >= hold_at_end:
                    return
            keys = _read_keys(fd, last + period - time.monotonic())
            for key in keys:
                if not playback.handle_key(key):
                    return
            now = time.monotonic()
            playback.advance(now - last)
            last = now


# --------------------------------------------------------------------------- sub-commands


def _cmd_play(args: argparse.Namespace) -> int:
    def body() -> int:
        out = Console()
        record = run_scenario(
            args.file, planner=args.planner, time_limit=args.time_limit, refine=args.refine
        )
        if not sys.stdout.isatty():
            print_summary(record, out)
            print(
                "standard output is not a terminal, so there is no animation here; "
                "`robomove run FILE --gif OUT.gif` makes one "
                "(or `robomove report FILE -o DIR`)",
                file=sys.stderr,
            )
            return exit_code(record)
        play_interactive(record, out, speed=args.speed, fps=args.fps, trails=not args.no_trails)
        return exit_code(record)

    return guarded(body)


def _cmd_report(args: argparse.Namespace) -> int:
    def body() -> int:
        record = run_scenario(
            args.file, planner=args.planner, time_limit=args.time_limit, refine=args.refine
        )
        files = write_report(record, args.output, fps=args.fps, scale=args.scale, speed=args.speed)
        print(f"wrote {files.gif} ({files.gif_info.frames} frames), {files.png}, {files.markdown}")
        return exit_code(record)

    return guarded(body)


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--planner", choices=PLANNERS, help="planner to use (default: the file's)")
    p.add_argument(
        "-t",
        "--time-limit",
        type=SECONDS,
        default=60.0,
        metavar="S",
        help="computing-time limit for planning, seconds (default 60)",
    )
    add_refine_option(p)
    p.add_argument(
        "--speed",
        type=NumberIn(1e-3, 1e6, "playback speed"),
        default=1.0,
        metavar="X",
        help="simulated seconds per second of playback (default 1)",
    )


def register(subparsers: Any) -> None:
    """Add the `play` and `report` sub-commands."""
    play = subparsers.add_parser(
        "play",
        help="plan a scenario and watch it in the terminal",
        description="Plan and simulate a scenario, then play it in the terminal. Keys: space "
        "pause/resume, . one step while paused, +/- speed, r restart, q quit. Without a "
        "terminal, prints the results table.",
    )
    play.add_argument("file", nargs="?", help="a .rmv scenario (default: the bundled paper one)")
    _add_run_options(play)
    play.add_argument(
        "--fps", type=FPS, default=DEFAULT_VIEW_FPS, help="screen refreshes per second"
    )
    play.add_argument("--no-trails", action="store_true", help="do not draw the paths taken")
    play.set_defaults(handler=_cmd_play)

    report = subparsers.add_parser(
        "report",
        help="write a GIF, a summary picture and a markdown report of a run",
        description="Plan and simulate a scenario and write DIR/run.gif, DIR/summary.png and "
        "DIR/report.md.",
    )
    report.add_argument("file", help="a .rmv scenario")
    report.add_argument(
        "-o", "--output", type=output_path, required=True, metavar="DIR", help="folder to write"
    )
    _add_run_options(report)
    report.add_argument("--fps", type=FPS, default=10.0, help="GIF frames per second")
    report.add_argument("--scale", type=SCALE, default=1.0, help="pixels per scenario pixel")
    report.set_defaults(handler=_cmd_report)
