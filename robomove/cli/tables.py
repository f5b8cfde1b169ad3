"""The rich tables of a run's results: per robot, the checker's findings, the failures.

`run`, `play` (without a terminal), `demo` and `verify` print these; the data they show is
robomove.results', in its one robot order.
"""

from __future__ import annotations

from collections.abc import Sequence

from rich.table import Table

from robomove.results import Failure, Results
from robomove.verify import Violation

ROBOT_STYLES = {
    "arrived": "green",
    "removed": "yellow",
    "not_arrived": "red",
    "never_entered": "dim",
}


def _num(value: float | None, fmt: str = "{:.1f}") -> str:
    return "-" if value is None else fmt.format(value)


def verdict(results: Results) -> str:
    """The checker's verdict in a few words."""
    n = len(results.violations)
    return "verified" if not n else f"{n} violation(s)"


def results_table(results: Results, *, title: str | None = None) -> Table:
    """The per-robot results as a rich table, with the run's figures as its caption."""
    table = Table(title=title if title is not None else results.title)
    for col in ("robot", "priority", "entered", "arrived", "distance", "waiting", "status"):
        table.add_column(col, justify="left" if col in ("robot", "status") else "right")
    for r in results.robots:
        table.add_row(
            r.name,
            str(r.priority),
            _num(r.entered),
            _num(r.arrived),
            _num(r.distance, "{:.0f}"),
            _num(r.waiting),
            f"[{ROBOT_STYLES[r.status]}]{r.status.replace('_', ' ')}[/]",
        )
    bound = ""
    if results.geometric_lower_bound is not None:
        bound = f" (lower bound {_num(results.geometric_lower_bound)} s"
        bound += ")" if results.quality is None else f", x {results.quality:.3f})"
    table.caption = (
        f"{results.planner}: {results.status}; makespan {_num(results.makespan)} s; "
        f"sum of arrival times {_num(results.sum_of_arrival_times)} s{bound}; "
        f"{verdict(results)}"
    )
    return table


def violations_table(violations: Sequence[Violation], *, title: str = "violations") -> Table:
    """The checker's findings as a rich table (kind, subjects, first time, where, detail)."""
    table = Table(title=title)
    for col in ("kind", "subjects", "time", "where", "detail"):
        table.add_column(col, justify="right" if col == "time" else "left")
    for v in violations:
        table.add_row(
            v.kind,
            ", ".join(v.subjects),
            f"{v.time:.3f}",
            f"({v.where[0]:.1f}, {v.where[1]:.1f})",
            v.detail,
        )
    return table


def failures_table(failures: Sequence[Failure], *, title: str = "why it is not solved") -> Table:
    """The run's failures: the rule that failed, the robots, when, and the sentence."""
    table = Table(title=title)
    for col in ("rule", "robots", "time", "what happened"):
        table.add_column(col, justify="right" if col == "time" else "left")
    for f in failures:
        table.add_row(f.rule, ", ".join(f.robots), _num(f.time, "{:.2f}"), f.message)
    return table
