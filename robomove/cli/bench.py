"""``robomove import`` (a MovingAI map as a .rmv scenario) and ``robomove bench`` (sweeps)."""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import sys
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import AbstractContextManager
from pathlib import Path

from robomove.benchmark.records import (
    KNOWN_PLANNERS,
    Measurement,
    read_records,
    write_csv,
    write_solutions,
)
from robomove.cli._common import (
    COUNT,
    EXIT_OK,
    EXIT_PROBLEMS,
    SECONDS,
    SEED,
    IntegerIn,
    guarded,
    positive_number,
)
from robomove.errors import RobomoveError
from robomove.fileio import atomic_write_text


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    imp = subparsers.add_parser(
        "import",
        help="turn a MovingAI .map (and .scen) into a .rmv scenario",
        description=(
            "Turn a MovingAI .map into a .rmv scenario: one cell is one robot_size square, "
            "blocked cells become blocks, and with --scen the first N agents become robots "
            "0..N-1. The scenario goes to standard output unless -o is given."
        ),
    )
    imp.add_argument("map", metavar="MAP", help="a MovingAI .map file")
    imp.add_argument("--scen", metavar="SCEN", help="a MovingAI .scen file for the robots")
    imp.add_argument(
        "--agents", type=COUNT, metavar="N", help="use the first N agents (default: all)"
    )
    imp.add_argument(
        "--robot-size",
        type=positive_number,
        default=20.0,
        metavar="PX",
        help="pixels per cell (20); the robot's side is PX x F (--robot-fill)",
    )
    imp.add_argument(
        "--robot-fill",
        type=float,
        default=1.0,
        metavar="F",
        help="the robot's side as a fraction of a cell (1); 0.5 or less gives the standard MAPF "
        "rules (a robot may follow another around a corner)",
    )
    imp.add_argument("-o", "--output", metavar="OUT.rmv", help="write here instead of stdout")
    imp.set_defaults(handler=_import_handler)

    b = subparsers.add_parser(
        "bench",
        help="run planners on MovingAI instances: table, CSV, solutions, plot",
        description=(
            "Run each planner on each map, scenario file and agent count, every run in a "
            "fresh process under a time limit. A run counts as solved only when the "
            "independent checker finds nothing and every robot ends on its goal."
        ),
    )
    b.add_argument("maps", nargs="*", metavar="MAP", help="MovingAI .map files")
    b.add_argument(
        "-p",
        "--planners",
        default="hybrid",
        help=f"comma-separated, from {', '.join(KNOWN_PLANNERS)} or module:function "
        "(default hybrid)",
    )
    b.add_argument(
        "--scen",
        nargs="+",
        metavar="SCEN",
        help="scenario files (default: MAP-random-I.scen beside each map, see --scen-ids)",
    )
    b.add_argument(
        "--scen-ids",
        default="1",
        metavar="I,J-K",
        help="which MAP-random-I.scen files to use, e.g. 1,2 or 1-25 (default 1)",
    )
    b.add_argument(
        "-a", "--agents", default="10", metavar="N,...", help="agent counts (default 10)"
    )
    b.add_argument(
        "-t", "--time-limit", type=SECONDS, default=10.0, metavar="S", help="seconds per run (10)"
    )
    b.add_argument("--seed", type=SEED, default=0, help="seed of every run's generator (0)")
    b.add_argument(
        "-w",
        "--workers",
        type=IntegerIn(1, 256, "integer count"),
        default=1,
        metavar="N",
        help="parallel runs (default 1)",
    )
    b.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster (tcp://host:8786), or 'local' for a LocalCluster "
        "of --workers processes on 127.0.0.1 (its dashboard too; ROBOMOVE_DASK_DASHBOARD="
        "HOST:PORT or off to change that); needs robomove[cluster]",
    )
    b.add_argument(
        "--robot-fill",
        type=float,
        default=1.0,
        metavar="F",
        help="the robot's side as a fraction of a map cell (1: the robot fills it and may not "
        "follow another around a corner; 0.5 or less: the standard MAPF rules of the C++ "
        "reference figures)",
    )
    b.add_argument("--memory-limit", type=COUNT, metavar="MB", help="address space cap per run")
    b.add_argument("--csv", metavar="OUT.csv", help="write every run as a CSV row")
    b.add_argument(
        "--solutions", metavar="DIR", help="write solved plans in Kei18's t:(x,y) format"
    )
    b.add_argument("--plot", metavar="OUT.png", help="success rate and time against agents")
    b.add_argument(
        "--from-csv",
        nargs="+",
        metavar="CSV",
        help="run nothing: read earlier runs from these CSV files (for the table, --csv, --plot)",
    )
    b.set_defaults(handler=_bench_handler)


def _import_handler(args: argparse.Namespace) -> int:
    def go() -> int:
        from robomove import dsl
        from robomove.benchmark.mapimport import import_movingai
        from robomove.fmt import format_scenario

        if not 0 < args.robot_fill <= 1:
            raise RobomoveError(f"--robot-fill must be in (0, 1], got {args.robot_fill:g}")
        scenario = import_movingai(
            args.map,
            args.scen,
            agents=args.agents,
            robot_size=args.robot_size * args.robot_fill,
            cell=args.robot_size,
        )
        text = format_scenario(scenario)
        dsl.parse(text, file=args.output or "<stdout>")  # only what `check` accepts is written
        if args.output:
            with _writing(args.output):
                atomic_write_text(args.output, text)
            print(
                f"{args.output}: {len(scenario.robots)} robots, {len(scenario.blocks)} blocks",
                file=sys.stderr,
            )
        else:
            sys.stdout.write(text)
        return EXIT_OK

    return guarded(go)


@contextlib.contextmanager
def _writing(target: str) -> Iterator[None]:
    """Turn a failing write (missing folder, no permission, full disk) into a clear error."""
    try:
        yield
    except OSError as exc:
        raise RobomoveError(f"{target}: cannot write: {exc.strerror or exc}") from None


def parse_int_list(text: str, *, what: str) -> list[int]:
    """``"1,2,5-7"`` -> [1, 2, 5, 6, 7]; RobomoveError for anything else."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            if sep:
                a, b = int(lo), int(hi)
                if b < a:
                    raise ValueError
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise RobomoveError(f"{what}: expected numbers like 1,2,5-7, found {part!r}") from None
    if any(v < 0 for v in out):
        raise RobomoveError(f"{what}: numbers must not be negative")
    return out


def _bench_handler(args: argparse.Namespace) -> int:
    return guarded(lambda: _bench(args))


def _bench(args: argparse.Namespace) -> int:
    from rich.console import Console

    from robomove.benchmark.plot import write_plot

    console = Console(stderr=True)
    if args.from_csv:
        if args.maps:
            raise RobomoveError("give either maps to run or --from-csv, not both")
        records = [r for path in args.from_csv for r in read_records(path)]
    else:
        if not args.maps:
            raise RobomoveError("give at least one MovingAI .map file (or --from-csv)")
        records = _run(args)
    out = Console()
    if not out.is_terminal:
        out = Console(width=140)  # a file or a pipe: no need to squeeze the table
    out.print(results_table(records))
    if len({(r.map, r.planner, r.agents) for r in records}) < len(records):
        out.print(summary_table(records))
    for r in records:
        if r.status != "solved" and r.message:
            console.print(f"{r.scen} x{r.agents} {r.planner}: {r.status}: {r.message}")
    if args.csv:
        with _writing(args.csv):
            write_csv(args.csv, records)
        console.print(f"wrote {args.csv}")
    if args.solutions:
        with _writing(args.solutions):
            files = write_solutions(args.solutions, records)
        console.print(f"wrote {len(files)} solutions to {args.solutions}")
    if args.plot:
        with _writing(args.plot):
            write_plot(args.plot, records)
        console.print(f"wrote {args.plot}")
    solved = sum(r.status == "solved" for r in records)
    bad = [r for r in records if r.status in ("invalid", "error")]
    console.print(f"{solved} of {len(records)} runs solved")
    return EXIT_PROBLEMS if bad else EXIT_OK


def _run(args: argparse.Namespace) -> list[Measurement]:
    from robomove.benchmark.sweep import dask_executor, make_specs, run_sweep
    from robomove.cli.progress import bench_progress

    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if not planners:
        raise RobomoveError("--planners: give at least one planner")
    if args.workers < 1:
        raise RobomoveError("--workers must be at least 1")
    if not args.time_limit > 0:
        raise RobomoveError("--time-limit must be positive")
    specs = make_specs(
        args.maps,
        scens=args.scen,
        scen_ids=parse_int_list(args.scen_ids, what="--scen-ids"),
        agents=parse_int_list(args.agents, what="--agents"),
        planners=planners,
        time_limit=args.time_limit,
        seed=args.seed,
        robot_fill=args.robot_fill,
        want_solution=args.solutions is not None,
        memory_limit_mb=args.memory_limit,
    )
    for target in (args.csv, args.plot):
        if target and not Path(target).resolve().parent.is_dir():
            raise RobomoveError(f"{target}: cannot write: its folder does not exist")
    executor_cm: AbstractContextManager[Executor]
    if args.scheduler:
        executor_cm = dask_executor(args.scheduler, workers=args.workers)
    else:
        executor_cm = _local_pool(args.workers)
    # the pool's workers are forked before the display starts its thread (`_local_pool`)
    with executor_cm as executor, bench_progress(specs) as display:
        finished: list[Measurement] = []

        def done(record: Measurement) -> None:
            finished.append(record)
            if args.csv:  # keep what is done so far, should the sweep be interrupted
                with _writing(args.csv):
                    write_csv(args.csv, finished)
            if display is not None:
                display.done(record)

        return run_sweep(specs if display is None else display.specs, executor, on_result=done)


def _local_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers are forked now, before the progress bar starts a thread
    (forking a process that runs threads can deadlock the child)."""
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))
    pool.submit(int).result()  # with fork, the first submit starts every worker
    return pool


def _fmt(value: float | None, digits: int = 2) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def results_table(records: Sequence[Measurement]) -> object:
    """The rich table of a sweep: one row per run (a scen column when several were used)."""
    from rich.table import Table

    style = {
        "solved": "green",
        "timeout": "yellow",
        "incomplete": "yellow",
        "infeasible": "cyan",
        "invalid": "bold red",
        "error": "bold red",
    }
    with_scen = len({(r.map, r.scen) for r in records}) > len({r.map for r in records})
    table = Table(title="robomove bench")
    table.add_column("map")
    if with_scen:
        table.add_column("scen")
    table.add_column("agents", justify="right")
    table.add_column("planner")
    fills = any(r.robot_fill != 1 for r in records)
    if fills:  # robots smaller than a cell: at fill <= 0.5 the standard MAPF rules
        table.add_column("fill", justify="right")
    table.add_column("status")
    refined = any(r.first_seconds is not None for r in records)
    names = ["seconds", "CPU s", "sum of costs", "makespan", "soc/lb"]
    if refined:  # hybrid refines its first plan: show what the first plan took and cost
        names += ["first s", "first soc/lb"]
    for name in [*names, "peak MB", "load"]:
        table.add_column(name, justify="right")
    for r in records:
        cells = [r.map]
        if with_scen:
            cells.append(r.scen.removeprefix(f"{r.map}-"))
        cells += [
            str(r.agents),
            r.planner,
            *([f"{r.robot_fill:g}"] if fills else []),
            f"[{style.get(r.status, '')}]{r.status}[/]",
            _fmt(r.seconds, 3),
            _fmt(r.cpu_seconds, 3),
            _fmt(r.sum_of_costs, 0 if r.sum_of_costs is None or r.sum_of_costs.is_integer() else 1),
            _fmt(r.makespan, 0 if r.makespan is None or r.makespan.is_integer() else 1),
            _fmt(r.soc_over_lb, 3),
        ]
        if refined:
            cells += [_fmt(r.first_seconds, 3), _fmt(r.first_soc_over_lb, 3)]
        cells.append(_fmt(r.peak_mb, 0))
        # "!": other work kept half the cores busy when the run started (wall > CPU)
        cells.append(_fmt(r.load, 2) + ("!" if r.under_load() else ""))
        table.add_row(*cells)
    return table


def summary_table(records: Sequence[Measurement]) -> object:
    """Per map, planner and agent count over all scenario files: solved share and medians."""
    from rich.table import Table

    from robomove.benchmark.plot import summarize

    table = Table(title="summary over scenario files (medians of solved runs)")
    table.add_column("map")
    table.add_column("planner")
    table.add_column("agents", justify="right")
    table.add_column("solved", justify="right")
    table.add_column("s to 1st plan", justify="right")
    table.add_column("soc/lb", justify="right")
    for m, by_planner in summarize(records).items():
        for p, points in by_planner.items():
            for pt in points:
                table.add_row(
                    m,
                    p,
                    str(pt.agents),
                    f"{pt.solved}/{pt.runs}",
                    _fmt(pt.median_seconds, 3),
                    _fmt(pt.median_soc_over_lb, 3),
                )
    return table
