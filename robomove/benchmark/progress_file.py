"""A benchmark run's progress, passed from the process that plans it to the sweep that shows
it: the run writes its latest progress event (robomove.progress) to a small file, replaced
atomically, and the sweep reads it back.

A file, not a pipe: the run happens in a fresh process started by a worker of a process pool,
two hops from the process that draws the display, and a file needs no channel through them.
Runs on a Dask cluster write where their worker is; when that is another machine the sweep
finds no file and shows the count of runs done only.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

from robomove.fileio import atomic_write_text
from robomove.progress import ProgressEvent

__all__ = ["ProgressFile", "RunProgress", "read_progress"]

# a run rewrites its file at most this often (seconds), unless the phase changed
EVERY = 0.2


@dataclass(frozen=True)
class RunProgress:
    """What a run last said: its phase, the best sum of costs so far and the lower bound (when
    known), and the seconds its phase had left at `written` (a time.time() value)."""

    phase: str
    best: int | None = None
    lower_bound: int | None = None
    left: float | None = None
    written: float = 0.0

    def seconds_left(self, now: float) -> float | None:
        """The seconds the phase has left at `now` (a time.time() value), never below 0.

        >>> RunProgress("refining", left=2.0, written=10.0).seconds_left(10.5)
        1.5
        >>> RunProgress("refining", left=2.0, written=10.0).seconds_left(13.0)
        0.0
        >>> RunProgress("planning").seconds_left(1.0) is None
        True
        """
        if self.left is None:
            return None
        return max(0.0, self.left - (now - self.written))


class ProgressFile:
    """A progress sink (robomove.progress.ProgressSink) that keeps the latest event in the file
    `path`: rewritten at once when the phase changes, else at most every `every` seconds (the
    refinement tells of every iteration)."""

    def __init__(self, path: str | Path, *, every: float = EVERY) -> None:
        self.path, self.every = Path(path), every
        self.phase: str | None = None
        self.last = float("-inf")

    def __call__(self, event: ProgressEvent, /) -> None:
        now = time.monotonic()
        if event.phase == self.phase and now - self.last < self.every:
            return
        self.phase, self.last = event.phase, now
        left = None if event.deadline is None else max(0.0, event.deadline - now)
        data = {
            "phase": event.phase,
            "best": event.best,
            "lower_bound": event.lower_bound,
            "left": left,
            "written": time.time(),
        }
        with contextlib.suppress(OSError):  # progress is a courtesy: a full disk costs nothing
            atomic_write_text(self.path, json.dumps(data))


def read_progress(path: str | Path) -> RunProgress | None:
    """The progress in the file `path`, or None when there is none (not started, unreadable)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return RunProgress(
            str(data["phase"]),
            _int_or_none(data.get("best")),
            _int_or_none(data.get("lower_bound")),
            None if data.get("left") is None else float(data["left"]),
            float(data.get("written", 0.0)),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _int_or_none(value: object) -> int | None:
    return int(value) if isinstance(value, int | float) else None
