"""Rich progress displays on standard error, shown only on a terminal: frames of long renders,
and the phases of a run (robomove.progress)."""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable, Iterator

from rich.console import Console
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
