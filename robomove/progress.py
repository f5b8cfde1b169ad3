"""Progress of a run, told to a callback: the library never prints.

A caller that wants to show progress passes a `ProgressSink` (any callable taking a
`ProgressEvent`) to robomove.run.execute or robomove.simulate.simulate; it travels to the
planners on `robomove.planners.base.Problem.progress`. Without one (the default) nothing is
told. Phases come in this order for each plan of a lattice planner: ``roadmap`` (the lattice
for the walls and blocks present), ``planning`` (the first complete plan), ``refining`` (once
at its start, then after every iteration, with the best sum of costs so far), ``smoothing`` (the
any-angle pass); ``checking`` once at the end of the run (the independent checker).

A sink may raise KeyboardInterrupt (as Ctrl-C does) to cut the refinement short: it keeps the
best plan found so far (robomove.mapf.refine).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

__all__ = ["PHASES", "Phase", "ProgressEvent", "ProgressSink", "tell"]

Phase = Literal["roadmap", "planning", "refining", "smoothing", "checking"]
PHASES: tuple[Phase, ...] = ("roadmap", "planning", "refining", "smoothing", "checking")


@dataclass(frozen=True)
class ProgressEvent:
    """One step of a run. `at` is the simulated time of the plan being made (0 at the start,
    an event's time later); `best` the best sum of costs so far (lattice steps) and
    `lower_bound` the least it could be, when known; `deadline` the time.monotonic() value by
    which the phase ends at the latest, when known."""

    phase: Phase
    at: float = 0.0
    best: int | None = None
    lower_bound: int | None = None
    deadline: float | None = None


class ProgressSink(Protocol):
    """What receives the events."""

    def __call__(self, event: ProgressEvent, /) -> None: ...


def tell(sink: ProgressSink | None, event: ProgressEvent) -> None:
    """Give `event` to `sink` when there is one.

    >>> tell(None, ProgressEvent("planning"))
    >>> seen: list[ProgressEvent] = []
    >>> tell(seen.append, ProgressEvent("checking"))
    >>> [e.phase for e in seen]
    ['checking']
    """
    if sink is not None:
        sink(event)
