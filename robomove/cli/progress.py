"""Rich progress displays on standard error, shown only on a terminal: frames of long renders,
the phases of a run (robomove.progress) and the runs of a benchmark sweep."""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from rich.console import Console, Group
from rich.live import Live
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    SpinnerColumn,
    Task,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from robomove.benchmark.progress_file import read_progress
from robomove.benchmark.records import Measurement, RunSpec
from robomove.progress import ProgressEvent, ProgressSink


@contextlib.contextmanager
def frame_progress(label: str) -> Iterator[Callable[[int, int], None] | None]:
    """Yield a (done, total) callback that drives a progress bar of frames on standard
    error when it is a terminal; yield None (no output at all) when it is not."""
    if not sys.stderr.isatty():
        yield None
        return
    bar = Progress(
        TextColumn(f"{label} frames"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    task = bar.add_task(label, total=None)

    def update(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    with bar:
        yield update


class _RunColumn(ProgressColumn):
    """The run's phase, the best sum of costs so far and the time the phase has left,
    counted down at every refresh."""

    def render(self, task: Task) -> Text:
        event: ProgressEvent | None = task.fields.get("event")
        if event is None:
            return Text("starting")
        parts = [f"{event.phase} (plan at t = {event.at:g} s)"]
        if event.best is not None:
            best = f"best sum of costs {event.best}"
            if event.lower_bound is not None:
                best += f" (lower bound {event.lower_bound})"
            parts.append(best)
        if event.deadline is not None:
            left = max(0.0, event.deadline - time.monotonic())
            parts.append(f"at most {left:.1f} s left")
        return Text(" · ".join(parts))


class _RunDisplay:
    """The sink of a run's progress events: it shows the latest one."""

    def __init__(self, bar: Progress, task: TaskID) -> None:
        self.bar, self.task = bar, task

    def __call__(self, event: ProgressEvent, /) -> None:
        self.bar.update(self.task, event=event)


@contextlib.contextmanager
def run_progress() -> Iterator[ProgressSink | None]:
    """Yield a progress sink (robomove.progress) that shows a run's phase, best sum of costs
    and time left on standard error when it is a terminal; yield None (no output at all) when
    it is not. The display goes away when the run is done."""
    if not sys.stderr.isatty():
        yield None
        return
    bar = Progress(
        SpinnerColumn(),
        _RunColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
    )
    task = bar.add_task("run", total=None, event=None)
    with bar:
        yield _RunDisplay(bar, task)


class BenchDisplay:
    """What `robomove bench` shows on a terminal while its runs go on: a line of the runs done
    out of all, and one line per run in progress (its number, instance, phase, best sum of
    costs and time left), read from the progress files the runs write
    (robomove.benchmark.progress_file). A finished run leaves a line above the display."""

    def __init__(self, specs: Sequence[RunSpec], folder: Path, console: Console) -> None:
        """`specs` the runs (each given a progress file in `folder`)."""
        self.specs = [
            dataclasses.replace(s, progress_path=str(folder / f"run-{k}.json"))
            for k, s in enumerate(specs)
        ]
        self.console = console
        self.open = {_key(s): k for k, s in enumerate(self.specs)}
        self.started = time.monotonic()

    def done(self, record: Measurement) -> None:
        """Mark the run of `record` finished and print its line."""
        k = self.open.pop(_record_key(record), None)
        number = "" if k is None else f"{k + 1}/{len(self.specs)} "
        ratio = "" if record.soc_over_lb is None else f", SoC/LB {record.soc_over_lb:.3f}"
        took = "" if record.seconds is None else f" in {record.seconds:.1f} s"
        line = f"{number}{record.scen} x{record.agents} {record.planner}: {record.status}"
        self.console.print(Text(line + took + ratio))

    def __rich__(self) -> Group:
        total = len(self.specs)
        finished = total - len(self.open)
        elapsed = time.monotonic() - self.started
        lines = [Text(f"bench: {finished} of {total} runs done · {elapsed:.0f} s")]
        now = time.time()
        for k in sorted(self.open.values()):
            spec = self.specs[k]
            assert spec.progress_path is not None
            seen = read_progress(spec.progress_path)
            if seen is None:
                continue  # queued, or not yet planning
            parts = [f"  {k + 1}/{total} {spec.scen_name} x{spec.agents} {spec.planner}"]
            parts.append(seen.phase)
            if seen.best is not None:
                best = f"best sum of costs {seen.best}"
                if seen.lower_bound is not None:
                    best += f" (lower bound {seen.lower_bound})"
                parts.append(best)
            left = seen.seconds_left(now)
            if left is not None:
                parts.append(f"at most {left:.1f} s left")
            lines.append(Text(" · ".join(parts)))
        return Group(*lines)


def _key(spec: RunSpec) -> tuple[str, str, int, str]:
    return (spec.map_name, spec.scen_name, spec.agents, spec.planner)


def _record_key(record: Measurement) -> tuple[str, str, int, str]:
    return (record.map, record.scen, record.agents, record.planner)


@contextlib.contextmanager
def bench_progress(specs: Sequence[RunSpec]) -> Iterator[BenchDisplay | None]:
    """Yield a BenchDisplay live on standard error when it is a terminal (its `specs` carry
    the progress files to run with); yield None (no output at all) when it is not. The live
    part goes away when the sweep is done; the lines of the finished runs stay."""
    if not sys.stderr.isatty():
        yield None
        return
    console = Console(stderr=True)
    with tempfile.TemporaryDirectory(prefix="robomove-bench-") as folder:
        display = BenchDisplay(specs, Path(folder), console)
        with Live(display, console=console, transient=True, refresh_per_second=4):
            yield display
