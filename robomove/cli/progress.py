"""A rich progress bar on standard error for long renders, shown only on a terminal."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)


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
