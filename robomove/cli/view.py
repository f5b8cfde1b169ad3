"""``robomove play [FILE]`` and ``robomove report FILE -o DIR``: watching and reporting a run.

`play` plans and simulates the scenario (the bundled paper scenario when no file is given)
and plays it in the terminal with rich Live: space pause/resume, "." one step while paused,
"+"/"-" speed, "r" restart, "n"/"p"/"f" follow a robot, "?" keys, "q" quit (docs/views.md).
Robots, walls and blocks are added and removed while it plays (robomove.live: "a", "g", "x",
"w", "b", "d"; robomove.render.terminal.LiveEditor); `--record OUT.rmv` writes the scenario
with those changes as `at T` lines when the playback ends, "s" at any time.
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
from robomove.cli.run import add_run_arguments, exit_code, start_run
from robomove.errors import RobomoveError

if TYPE_CHECKING:
    from rich.console import Console

    from robomove.live import LiveSession, RunOptions
    from robomove.render.terminal import TerminalView
    from robomove.run import Run

DEFAULT_VIEW_FPS = 30.0
BUSY_FPS = 10.0
"""Screens per second at most while a live change is being replanned."""
REPORT_FORMATS: tuple[str, ...] = ("gif", "apng", "webp")
"""The animation formats of `report --format` (robomove.render.gif.FORMATS, named here so that
`--help` imports no renderer; tests/test_cli_help.py checks that they agree)."""
BUSY_TICK = 0.01
"""Seconds between looks for the new plan while a live change is being replanned."""


# --------------------------------------------------------------------------- the run itself


def run_options(args: argparse.Namespace) -> RunOptions:
    """The run options of the command line, for every run of a live session."""
    from robomove.live import RunOptions

    return RunOptions(
        planner=args.planner,
        refine=args.refine,
        seed=args.seed,
        time_limit=args.time_limit,
        horizon=args.horizon,
    )


def scenario_text(file: str | None) -> tuple[str, str]:
    """(name shown, text) of the scenario at `file` (``-``: standard input; None: the
    bundled paper scenario)."""
    from robomove.cli._common import read_input
    from robomove.fileio import read_text
    from robomove.resources import scenario_path
    from robomove.run import DEFAULT_SOURCE

    if file is None:
        return DEFAULT_SOURCE, read_text(scenario_path())
    return read_input(file)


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


def default_record_path(source: str) -> str:
    """Where "s" saves without --record: ``NAME-live.rmv`` in the current folder.

    >>> default_record_path("scenarios/paper.rmv"), default_record_path("<stdin>")
    ('paper-live.rmv', 'scenario-live.rmv')
    """
    from pathlib import Path

    stem = Path(source).stem
    if not stem or not stem.replace("-", "").replace("_", "").isalnum():
        stem = "scenario"
    return f"{stem}-live.rmv"


def make_view(run: Run, *, trails: bool) -> TerminalView:
    from robomove.render.terminal import RunInfo, TerminalView

    res = run.results
    return TerminalView(
        run.scenario,
        run.trajectory,
        res,
        info=RunInfo(res.planner, res.plan_seconds, res.status, run.title),
        trails=trails,
    )


def session_of(run: Run) -> LiveSession:
    """A live session that starts from `run` (its scenario written canonically, its options)."""
    from robomove.fmt import format_scenario
    from robomove.live import LiveSession, RunOptions

    refine = run.planner_options.get("refine")
    options = RunOptions(
        planner=None if run.planner == run.scenario.planner else run.planner,
        refine=float(refine) if isinstance(refine, int | float) else None,
        seed=run.seed or 0,
        time_limit=run.time_limit if run.time_limit is not None else 60.0,
        horizon=run.horizon,
    )
    return LiveSession(format_scenario(run.scenario), run.source, options=options, run=run)


def play_interactive(
    played: LiveSession | Run,
    console: Console,
    *,
    speed: float = 1.0,
    fps: float = DEFAULT_VIEW_FPS,
    trails: bool = True,
    hold_at_end: float = 3.0,
    follow: str | None = None,
    record: str | None = None,
) -> None:
    """Play the session's run (or a run, in a session of its own) in the terminal until "q",
    taking in live changes.

    Without a keyboard (standard input not a terminal) it ends by itself `hold_at_end`
    seconds after the end of the run. With `record`, the scenario with the changes is
    written there when the playback ends (also on Ctrl-C).
    """
    from rich.live import Live

    from robomove.live import LiveSession
    from robomove.render.terminal import LiveEditor, split_keys

    session = played if isinstance(played, LiveSession) else session_of(played)
    view = make_view(session.run, trails=trails)
    playback = view.playback(speed=speed)
    playback.selected = follow
    save_path = record or default_record_path(session.source)
    editor = LiveEditor(session, playback, save_path=save_path)
    try:
        with (
            cbreak_keys() as fd,
            Live(console=console, screen=True, auto_refresh=False, redirect_stdout=False) as live,
        ):
            last = time.monotonic()
            next_draw = last
            finished_at: float | None = None
            while True:
                asked = None if session.pending is None else session.pending.change.asked_at
                new = session.poll()
                if new is not None:
                    view = make_view(new, trails=trails)
                    playback.retarget(new.trajectory.end_time, view.playback().robots)
                # while a change is replanned the screen is drawn less often, so that the
                # replanning thread gets the interpreter more of the time, and the new plan
                # is looked for every BUSY_TICK seconds
                period = 1.0 / (min(fps, BUSY_FPS) if session.busy else fps)
                if new is not None or time.monotonic() >= next_draw:
                    next_draw = time.monotonic() + period
                    width, height = console.size
                    screen = view.screen(
                        playback, width, height, marks=editor.marks(), extra=editor.lines()
                    )
                    live.update(screen, refresh=True)
                    if new is not None and asked is not None:
                        editor.shown_after = time.perf_counter() - asked
                if fd is None and playback.finished and not session.busy:
                    # No keyboard: hold the last picture a moment, then end by ourselves.
                    finished_at = last if finished_at is None else finished_at
                    if time.monotonic() - finished_at >= hold_at_end:
                        return
                wait = next_draw - time.monotonic()
                keys = _read_keys(fd, min(wait, BUSY_TICK) if session.busy else wait)
                for key in split_keys(keys):
                    if not editor.handle_key(key):
                        return
                if keys:
                    next_draw = time.monotonic()  # show what the keys did at once
                now = time.monotonic()
                playback.advance(now - last)
                last = now
    finally:
        if record is not None:
            session.save(record)


# --------------------------------------------------------------------------- sub-commands


def _cmd_play(args: argparse.Namespace) -> int:
    def body() -> int:
        from rich.console import Console

        from robomove.live import LiveSession

        out = Console()
        if not sys.stdout.isatty():
            run = start_run(args)
            print_summary(run, out)
            print(
                "standard output is not a terminal, so there is no animation here; "
                "`robomove run FILE --gif OUT.gif` makes one "
                "(or `robomove report FILE -o DIR`)",
                file=sys.stderr,
            )
            return exit_code(run)
        from robomove.cli.progress import run_progress

        source, text = scenario_text(args.file)
        with run_progress() as progress:
            session = LiveSession(text, source, options=run_options(args), progress=progress)
        if args.follow is not None and args.follow not in {
            r.name for r in session.scenario.all_robots()
        }:
            raise RobomoveError(f"there is no robot {args.follow!r} to follow")
        play_interactive(
            session,
            out,
            speed=args.speed,
            fps=args.fps,
            trails=not args.no_trails,
            follow=args.follow,
            record=args.record,
        )
        return exit_code(session.run)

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
    play = subparsers.add_parser(
        "play",
        help="plan a scenario and watch it in the terminal",
        description="Plan and simulate a scenario, then play it in the terminal. Keys: space "
        "pause/resume, . one step while paused, +/- speed, r restart, n/p follow the next/"
        "previous robot, f type a robot id to follow, c stop following, ? keys, q quit. While it "
        "plays: a/A add a robot (picked with the arrows / typed), g add a random robot, x/X "
        "remove a robot, w/W add a wall, b/B add a block, d remove a wall or block, s save "
        "the scenario with the changes. Without a terminal, prints the results table.",
    )
    add_run_arguments(play)
    _add_speed_option(play)
    play.add_argument(
        "--fps", type=FPS, default=DEFAULT_VIEW_FPS, help="screen refreshes per second"
    )
    play.add_argument("--no-trails", action="store_true", help="do not draw the paths taken")
    play.add_argument("--follow", metavar="ID", help="follow this robot from the start")
    play.add_argument(
        "--record",
        metavar="OUT.rmv",
        help="write the scenario with the changes made while playing (as `at T` lines) here "
        "when the playback ends; s saves there at any time",
    )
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
        choices=REPORT_FORMATS,
        default="gif",
        help="animation format: gif (run.gif), apng (run.apng) or webp (run.webp; smallest)",
    )
    report.add_argument("--follow", metavar="ID", help="highlight this robot and its path")
    report.set_defaults(handler=_cmd_report)
