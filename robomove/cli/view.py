"""``robomove play [FILE]`` and ``robomove report FILE -o DIR``: watching and reporting a run.

`play` plans and simulates the scenario (the bundled paper scenario when no file is given)
and plays it in the terminal with rich Live: space pause/resume, "." one step while paused,
"+"/"-" speed, "r" restart, "n"/"p"/"f" follow a robot, "?" keys, "q" quit (docs/views.md).
The terminal is put in cbreak mode only here, and restored on quit, Ctrl-C or an error.
When standard output is not a terminal it prints the results table instead. `report`
writes run.gif (or run.apng, run.webp: --format), summary.png and report.md into a folder.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import sys
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from robomove.cli._common import FPS, SCALE, NumberIn, guarded, output_path, safe_markup
from robomove.cli.run import add_run_arguments, exit_code, run_file
from robomove.errors import RobomoveError

if TYPE_CHECKING:
    from rich.console import Console

    from robomove.run import Run

DEFAULT_VIEW_FPS = 30.0


# --------------------------------------------------------------------------- the run itself


def start_run(args: argparse.Namespace) -> Run:
    """The run the options ask for, through robomove.run (as ``robomove run`` makes it)."""
    return run_file(
        args.file,
        planner=args.planner,
        time_limit=args.time_limit,
        horizon=args.horizon,
        seed=args.seed,
        refine=args.refine,
    )


def print_summary(run: Run, console: Console) -> None:
    """The non-terminal output: the results table (its caption: figures and verdict), why the
    run is not solved, and the checker's findings."""
    from robomove.cli.tables import results_table

    console.print(results_table(run.results, title=safe_markup(run.title)))
    for f in run.results.failures:
        console.print(f"  {f.rule}: {f.message}", markup=False, highlight=False)
    for v in run.violations:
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
    run: Run,
    console: Console,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_VIEW_FPS,
    trails: bool = True,
    hold_at_end: float = 3.0,
    follow: str | None = None,
) -> None:
    """Play the run in the terminal until "q".

    Without a keyboard (standard input not a terminal) it ends by itself `hold_at_end`
    seconds after the end of the run.
    """
    from rich.live import Live

    from robomove.render.terminal import RunInfo, TerminalView

    res = run.results
    view = TerminalView(
        run.scenario,
        run.trajectory,
        res,
        info=RunInfo(res.planner, res.plan_seconds, res.status, run.title),
        trails=trails,
    )
    playback = view.playback(speed=speed)
    playback.selected = follow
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
        from rich.console import Console

        out = Console()
        run = start_run(args)
        if not sys.stdout.isatty():
            print_summary(run, out)
            print(
                "standard output is not a terminal, so there is no animation here; "
                "`robomove run FILE --gif OUT.gif` makes one "
                "(or `robomove report FILE -o DIR`)",
                file=sys.stderr,
            )
            return exit_code(run)
        if args.follow is not None and args.follow not in {
            r.name for r in run.scenario.all_robots()
        }:
            raise RobomoveError(f"there is no robot {args.follow!r} to follow")
        play_interactive(
            run,
            out,
            speed=args.speed,
            fps=args.fps,
            trails=not args.no_trails,
            follow=args.follow,
        )
        return exit_code(run)

    return guarded(body)


def _cmd_report(args: argparse.Namespace) -> int:
    def body() -> int:
        from robomove.cli.progress import frame_progress
        from robomove.report import write_report

        run = start_run(args)
        with frame_progress(args.format.upper()) as progress:
            files = write_report(
                run,
                args.output,
                fps=args.fps,
                scale=args.scale,
                speed=args.speed,
                format=args.format,
                follow=args.follow,
                progress=progress,
            )
        print(f"wrote {files.gif} ({files.gif_info.frames} frames), {files.png}, {files.markdown}")
        return exit_code(run)

    return guarded(body)


def _add_speed_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed",
        type=NumberIn(1e-3, 1e6, "playback speed"),
        default=1.0,
        metavar="X",
        help="simulated seconds per second of playback (default 1)",
    )


def register(subparsers: Any) -> None:
    """Add the `play` and `report` sub-commands."""
    from robomove.render.gif import FORMATS

    play = subparsers.add_parser(
        "play",
        help="plan a scenario and watch it in the terminal",
        description="Plan and simulate a scenario, then play it in the terminal. Keys: space "
        "pause/resume, . one step while paused, +/- speed, r restart, n/p follow the next/"
        "previous robot, f type a robot id to follow, c stop following, ? keys, q quit. Without a "
        "terminal, prints the results table.",
    )
    add_run_arguments(play)
    _add_speed_option(play)
    play.add_argument(
        "--fps", type=FPS, default=DEFAULT_VIEW_FPS, help="screen refreshes per second"
    )
    play.add_argument("--no-trails", action="store_true", help="do not draw the paths taken")
    play.add_argument("--follow", metavar="ID", help="follow this robot from the start")
    play.set_defaults(handler=_cmd_play)

    report = subparsers.add_parser(
        "report",
        help="write a GIF, a summary picture and a markdown report of a run",
        description="Plan and simulate a scenario and write DIR/run.gif, DIR/summary.png and "
        "DIR/report.md.",
    )
    add_run_arguments(report, file_required=True)
    report.add_argument(
        "-o", "--output", type=output_path, required=True, metavar="DIR", help="folder to write"
    )
    _add_speed_option(report)
    report.add_argument("--fps", type=FPS, default=10.0, help="GIF frames per second")
    report.add_argument(
        "--scale",
        type=SCALE,
        default=None,
        help="pixels per scenario pixel (default: at most 1, the longer side at most ~1000 px)",
    )
    report.add_argument(
        "--format",
        choices=FORMATS,
        default="gif",
        help="animation format: gif (run.gif), apng (run.apng) or webp (run.webp; smallest)",
    )
    report.add_argument("--follow", metavar="ID", help="highlight this robot and its path")
    report.set_defaults(handler=_cmd_report)
