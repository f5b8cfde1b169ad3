"""How fast a change made while a scenario plays reaches the screen (robomove play).

Two floors: the paper's (scenarios/paper.rmv: 640 x 480, ten boundary lines) with its six
robots and 24 more between random free lattice places (30 robots), and the warehouse floor of
bench/views_bench.py (1200 x 800, 40 shelf blocks) with 300 robots. For each, a live session
(robomove.live.LiveSession) plays the run while the terminal view draws 160 x 50 screens at
frames into memory, as `robomove play` does (10 a second while a change is replanned; one
change is also measured at the full 30 and one with no screen at all); at a few playback
times (5 %, 25 %, 50 %, 60 % and 70 % of the run) a change is asked for (a robot between
random free places, or a block) and the bench measures, from the request to the first frame
drawn from the new plan:

- ``shown``: wall seconds from the request (the key press) to the end of that first frame;
- ``replan``: wall and CPU seconds of the background replan (check, simulation from 0 with
  the plans before the change reused, checker, results, comparison), its CPU counted in its
  own thread;
- ``plan``: the planner's own seconds in the new run (all its plans), and the replan's CPU
  without them (check, simulation bookkeeping, checker, results, comparison);
- ``frames``: the screens drawn meanwhile and their mean milliseconds (the screen slows while
  the replan holds the interpreter);
- ``plans reused, made``: plans taken from the run before, plans made anew;
- ``same``: whether the new run agrees with the old one before the change's time;

and at the end whether the recorded scenario, run from scratch as ``robomove run`` does,
gives the same arrival times and the same tracks (with ``motion any-angle``, the default,
the kept tracks of robomove.anyangle.reuse included). ``plan`` also gives the part of it the
any-angle improvement took in the last plan (``smoothing``) and how many robots kept their
tracks there, and what the diagonal attempt did (robomove.planners.diagonal_repair: how many
robots kept their plan and how many were replanned, or why it planned from scratch). Each floor
ends with its target (the worst ``shown`` against 0.1 s for paper30, 1 s for warehouse300) and
whether the replay is exact.

The run options are those of ``robomove run`` (``--refine S``, ``--planner``); the default
refinement of hybrid ends on its stall rule or its count of effort, so ``--refine 0`` shows the
cost without it.

Run: ``.venv/bin/python bench/live_bench.py [--refine S] [--floors paper30 warehouse300]
[--no-reuse]`` (``--no-reuse``: every rerun plans from 0, the cost without the plan memory).
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import time
from pathlib import Path

import numpy as np
from rich.console import Console

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from robomove.fileio import read_text  # noqa: E402
from robomove.live import LiveSession, RunOptions, free_squares  # noqa: E402
from robomove.render.terminal import TerminalView  # noqa: E402
from robomove.run import Run  # noqa: E402

WIDTH, HEIGHT, FPS = 160, 50, 30.0
BUSY_FPS = 10.0  # what robomove play draws while a change is replanned (cli/view.py)
TICK = 0.01  # how often robomove play looks for the new plan meanwhile (cli/view.py)


def paper_floor(n_robots: int, seed: int = 0) -> str:
    """scenarios/paper.rmv with robots added (numbered on) between random free lattice places
    (distinct starts, distinct goals, clear of the paper's own robots) up to `n_robots`."""
    text = read_text(ROOT / "scenarios" / "paper.rmv")
    session = LiveSession(text, "paper.rmv", options=RunOptions(refine=0.0))
    free = free_squares(session.run, 0.0)
    rng = np.random.default_rng(seed)
    have = len(session.scenario.all_robots())
    picks = rng.choice(len(free), size=2 * (n_robots - have), replace=False).tolist()
    lines = [
        f"robot {have + k} ({free[a][0]:g},{free[a][1]:g}) -> ({free[b][0]:g},{free[b][1]:g})"
        for k, (a, b) in enumerate(zip(picks[0::2], picks[1::2], strict=True))
    ]
    return text + "\n" + "\n".join(lines) + "\n"


def warehouse_floor(n_robots: int) -> str:
    from views_bench import floor_text

    return floor_text(n_robots)


def view_of(run: Run) -> TerminalView:
    return TerminalView(run.scenario, run.trajectory, run.results)


def draw(view: TerminalView, t: float, console: Console) -> float:
    """Build and render one screen at time `t`; its seconds."""
    t0 = time.perf_counter()
    playback = view.playback()
    playback.time = t
    console.print(view.screen(playback, WIDTH, HEIGHT))
    console.file = io.StringIO()
    return time.perf_counter() - t0


def one_change(
    session: LiveSession, kind: str, t: float, console: Console, fps: float, shown_all: list[float]
) -> str:
    """Ask for one change at playback time `t` while drawing `fps` frames a second (0: none,
    the replan alone); the result line. The seconds shown are appended to `shown_all`."""
    view = view_of(session.run)
    draw(view, t, console)  # the view playing before the key press, warmed up as in play
    if kind == "robot":
        change = session.add_random_robot(t)
        if change is None:
            return f"  {kind:<6} at {t:6.2f} s: no free place"
    else:
        free = free_squares(session.run, t)
        x, y = free[len(free) // 2]
        size = session.scenario.robot_size
        change = session.add_block((x, y), (x + size, y + size), t)
    frames: list[float] = []
    next_draw = 0.0
    while True:
        # as robomove play: look for the new plan every TICK, draw every 1/fps
        new = session.poll()
        if new is not None:
            draw(view_of(new), t, console)
            shown = time.perf_counter() - change.asked_at
            break
        if session.pending is None:
            return f"  {kind:<6} at {t:6.2f} s: refused: {session.refused}"
        if fps and time.perf_counter() >= next_draw:
            next_draw = time.perf_counter() + 1.0 / fps
            frames.append(draw(view, t, console))
        time.sleep(TICK)
    a = session.applied
    assert a is not None
    shown_all.append(shown)
    plan = a.plan_seconds or 0.0
    stats = session.run.results.stats
    smooth = float(stats.get("anyangle_seconds", 0.0))
    kept = stats.get("anyangle_kept", "-")
    repair = (
        f"repair kept {stats['diagonal_kept']}, replanned {stats['diagonal_replanned']}"
        if "diagonal_kept" in stats
        else str(stats.get("diagonal_repair", stats.get("diagonal", "-")))
    )
    mean_ms = 1000 * sum(frames) / len(frames) if frames else 0.0
    return (
        f"  {kind:<6} at {t:6.2f} s, screen {fps:2g}/s: shown {shown:6.3f} s"
        f" | replan wall {a.wall_seconds:6.3f} s"
        f" cpu {a.cpu_seconds:6.3f} s (wall without the planner {a.wall_seconds - plan:6.3f} s)"
        f" | plan {plan:6.3f} s, of it smoothing {smooth:6.3f} s"
        f" ({kept} robots kept; diagonal: {repair}) | {len(frames):3d} frames,"
        f" {mean_ms:5.1f} ms each | plans reused {a.plans_reused}, made {a.plans_made}"
        f" | same before: {a.same_before}"
    )


def bench_floor(name: str, text: str, options: RunOptions, *, reuse: bool, target: float) -> None:
    console = Console(file=io.StringIO(), width=WIDTH, height=HEIGHT, force_terminal=True)
    c0, t0 = time.process_time(), time.perf_counter()
    session = LiveSession(text, f"{name}.rmv", options=options, reuse=reuse)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    run = session.run
    n = len(run.scenario.all_robots())
    quiet = draw(view_of(run), run.trajectory.end_time / 2, console)
    draw(view_of(run), run.trajectory.end_time / 2, console)
    quiet = min(quiet, draw(view_of(run), run.trajectory.end_time / 2, console))
    print(
        f"{name}: {n} robots, first run {wall:.3f} s wall, {cpu:.3f} s CPU "
        f"(plan {run.results.plan_seconds or 0:.3f} s), {run.status}; "
        f"one screen alone {1000 * quiet:.1f} ms"
    )
    end = run.trajectory.end_time
    shown_all: list[float] = []
    for kind, share, fps in (
        ("robot", 0.05, BUSY_FPS),  # early: most robots still on their way
        ("robot", 0.25, BUSY_FPS),
        ("block", 0.5, BUSY_FPS),
        ("robot", 0.5, BUSY_FPS),
        ("robot", 0.6, FPS),
        ("robot", 0.7, 0.0),
    ):
        print(one_change(session, kind, round(end * share, 2), console, fps, shown_all), flush=True)
    verdict = session.run
    from robomove.run import execute, parse_text

    t0 = time.perf_counter()
    fresh = execute(
        parse_text(session.record_text(), "recorded.rmv"),
        planner=options.planner,
        refine=options.refine,
    )
    fresh_s = time.perf_counter() - t0
    same = [(r.name, r.arrived) for r in fresh.results.robots] == [
        (r.name, r.arrived) for r in verdict.results.robots
    ]
    tracks = fresh.trajectory.dumps() == verdict.trajectory.dumps()
    print(
        f"  after the changes: {verdict.status}, checker "
        f"{'clean' if not verdict.violations else f'{len(verdict.violations)} violation(s)'}; "
        f"the recorded file run from scratch ({fresh_s:.3f} s, {fresh.status}, checker "
        f"{'clean' if not fresh.violations else 'NOT clean'}) gives the same arrivals: {same},"
        f" the same tracks: {tracks}"
    )
    worst = max(shown_all, default=float("nan"))
    print(
        f"  target: shown at most {target:g} s with {n} robots: worst {worst:.3f} s, "
        f"{'met' if worst <= target else 'NOT met'}; "
        f"replay {'exact' if same and tracks else 'DIFFERS'}"
    )


FLOORS = {"paper30": lambda: paper_floor(30), "warehouse300": lambda: warehouse_floor(300)}
TARGETS = {"paper30": 0.1, "warehouse300": 1.0}
"""The most seconds from a key press to the first frame of the new plan, per floor."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--refine", type=float, default=None, help="as robomove run --refine")
    ap.add_argument("--planner", default=None, help="as robomove run --planner")
    ap.add_argument("--floors", nargs="+", default=list(FLOORS), choices=list(FLOORS))
    ap.add_argument(
        "--no-reuse", action="store_true", help="plan every rerun from 0 (no plans reused)"
    )
    args = ap.parse_args()
    load = os.getloadavg()
    print(
        f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores; "
        f"planner {args.planner or 'the scenario'}, refine "
        f"{'default' if args.refine is None else f'{args.refine:g} s'}; plans before a change "
        f"{'planned again' if args.no_reuse else 'reused'}"
    )
    options = RunOptions(planner=args.planner, refine=args.refine)
    for name in args.floors:
        bench_floor(name, FLOORS[name](), options, reuse=not args.no_reuse, target=TARGETS[name])


if __name__ == "__main__":
    main()
