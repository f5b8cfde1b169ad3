"""What a benchmark run is asked to do (`RunSpec`) and what it measured (`Measurement`), and
the CSV and solution files they are written to and read back from.

A Measurement is the benchmark's row of one run: its instance and settings, its status (the
run's, as robomove.run judged it, or ``error`` when the run did not finish), and the figures
re-derived from its Trajectory in MovingAI units.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

from robomove.errors import RobomoveError
from robomove.fileio import atomic_write_text
from robomove.model import DEFAULT_ROBOT_SIZE, PLANNERS

GRID_PLANNERS: tuple[str, ...] = ("grid-lacam", "grid-prioritized")
"""Discrete solvers run straight on the map's grid graph, bypassing the continuous pipeline."""
KNOWN_PLANNERS: tuple[str, ...] = PLANNERS + GRID_PLANNERS

RunStatus = Literal["solved", "timeout", "infeasible", "incomplete", "invalid", "error"]
STATUSES: tuple[str, ...] = ("solved", "timeout", "infeasible", "incomplete", "invalid", "error")
"""A benchmark run's status: the planner's own (``timeout``, ``infeasible``, ``incomplete``),
``invalid`` when a plan claimed solved is not (the checker found something, or a robot does
not end on its goal), ``error`` when the run crashed; else ``solved``."""
CSV_FIELDS: tuple[str, ...] = (
    "map",
    "scen",
    "agents",
    "planner",
    "time_limit",
    "seed",
    "status",
    "seconds",
    "plan_seconds",
    "verify_seconds",
    "sum_of_costs",
    "makespan",
    "lower_bound",
    "soc_over_lb",
    "first_seconds",
    "first_soc_over_lb",
    "peak_mb",
    "violations",
    "message",
    "robot_fill",
    "cpu_seconds",
    "load",
)


@dataclass(frozen=True)
class RunSpec:
    """One benchmark run. Paths must be readable where the run executes (on every Dask worker).

    `planner` is one of KNOWN_PLANNERS or ``package.module:function`` naming a `PlanFunction`.
    `robot_fill` is the robot's side as a fraction of a map cell: 1 (a robot fills its cell,
    so it may not follow another around a corner) or at most 0.5 (the standard MAPF rules,
    which is what the C++ reference figures play by); see `cell_size`.
    """

    map_path: str
    scen_path: str
    agents: int
    planner: str
    time_limit: float
    seed: int = 0
    robot_size: float = DEFAULT_ROBOT_SIZE
    want_solution: bool = False
    memory_limit_mb: int | None = None
    robot_fill: float = 1.0
    # a file the run keeps its latest progress in, for the sweep's display
    # (robomove.benchmark.progress_file); None: no progress is written
    progress_path: str | None = None

    @property
    def cell_size(self) -> float:
        """A map cell's side in pixels: the lattice pitch of the imported scenario."""
        return self.robot_size / self.robot_fill

    @property
    def map_name(self) -> str:
        return Path(self.map_path).stem

    @property
    def scen_name(self) -> str:
        return Path(self.scen_path).stem

    def label(self) -> str:
        return f"{self.scen_name} x{self.agents} {self.planner}"


@dataclass
class Measurement:
    """What one run measured. Figures are None when the run did not produce them.

    `seconds` is the wall time of planning and building the trajectory (what a user waits for
    a plan), `cpu_seconds` the CPU time of the same span (on a shared machine the figure to
    compare); `load` is the machine's 1-minute load average when the run started
    (`under_load`); `plan_seconds` is the planner's own figure; `peak_mb` is the peak resident
    memory of the process that ran it. `solution` is Kei18's ``t:(x,y),...`` text when asked for.
    """

    map: str
    scen: str
    agents: int
    planner: str
    time_limit: float
    seed: int
    status: RunStatus
    seconds: float | None = None
    plan_seconds: float | None = None
    verify_seconds: float | None = None
    sum_of_costs: float | None = None
    makespan: float | None = None
    lower_bound: int | None = None
    soc_over_lb: float | None = None
    first_seconds: float | None = None
    first_soc_over_lb: float | None = None
    peak_mb: float | None = None
    violations: int | None = None
    message: str = ""
    robot_fill: float = 1.0
    cpu_seconds: float | None = None
    load: float | None = None
    solution: str | None = field(default=None, repr=False)

    def under_load(self, cores: int | None = None) -> bool:
        """Whether other work kept at least half of the `cores` (default: this machine's) busy
        when the run started, so that its wall seconds overstate the planner's own.

        >>> r = Measurement("m", "s", 1, "hybrid", 1.0, 0, "solved", load=1.0)
        >>> r.under_load(2), r.under_load(4)
        (True, False)
        >>> Measurement("m", "s", 1, "hybrid", 1.0, 0, "error").under_load(2)  # no load known
        False
        """
        n = cores if cores is not None else os.cpu_count() or 1
        return self.load is not None and self.load >= n / 2

    @classmethod
    def for_spec(cls, spec: RunSpec, status: RunStatus, message: str = "") -> Measurement:
        return cls(
            map=spec.map_name,
            scen=spec.scen_name,
            agents=spec.agents,
            planner=spec.planner,
            time_limit=spec.time_limit,
            seed=spec.seed,
            status=status,
            message=message,
            robot_fill=spec.robot_fill,
        )

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Measurement:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})

    def csv_row(self) -> dict[str, str]:
        """The record as CSV cells: numbers without spurious digits, empty for missing."""
        row: dict[str, str] = {}
        for name in CSV_FIELDS:
            value = getattr(self, name)
            if value is None:
                row[name] = ""
            elif isinstance(value, float):
                exact = name in ("time_limit", "robot_fill")
                row[name] = f"{value:g}" if exact else f"{value:.6g}"
            else:
                row[name] = str(value)
        return row


# ---------------------------------------------------------------------------------------------
# CSV and solution files


def write_csv(path: str | Path, records: Iterable[Measurement]) -> None:
    """Write the records as CSV (columns CSV_FIELDS), atomically."""
    atomic_write_text(path, csv_text(records))


def csv_text(records: Iterable[Measurement]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_FIELDS), lineterminator="\n")
    writer.writeheader()
    for r in records:
        writer.writerow(r.csv_row())
    return buf.getvalue()


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """The rows of a CSV written by `write_csv`, as dicts of strings."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def read_records(path: str | Path) -> list[Measurement]:
    """Records back from a CSV written by `write_csv` (solutions are not in the CSV).

    Raises RobomoveError naming the file and row when a row is not one of ours.
    """
    try:
        rows = read_csv(path)
    except OSError as exc:
        raise RobomoveError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (csv.Error, UnicodeDecodeError) as exc:
        raise RobomoveError(f"{path}: not a CSV file: {exc}") from None
    out: list[Measurement] = []
    for k, row in enumerate(rows, start=2):
        try:
            status = row["status"]
            if status not in STATUSES:
                raise ValueError(f"unknown status {status!r}")

            def num(name: str, row: dict[str, str] = row) -> float | None:
                # columns added later (first_*, cpu_seconds, load) are absent from older files
                later = name.startswith("first_") or name in ("cpu_seconds", "load")
                v = row.get(name, "") if later else row[name]
                return float(v) if v != "" else None

            lb = num("lower_bound")
            violations = num("violations")
            out.append(
                Measurement(
                    map=row["map"],
                    scen=row["scen"],
                    agents=int(row["agents"]),
                    planner=row["planner"],
                    time_limit=float(row["time_limit"]),
                    seed=int(row["seed"]),
                    status=status,  # type: ignore[arg-type]
                    seconds=num("seconds"),
                    plan_seconds=num("plan_seconds"),
                    verify_seconds=num("verify_seconds"),
                    sum_of_costs=num("sum_of_costs"),
                    makespan=num("makespan"),
                    lower_bound=None if lb is None else int(lb),
                    soc_over_lb=num("soc_over_lb"),
                    first_seconds=num("first_seconds"),
                    first_soc_over_lb=num("first_soc_over_lb"),
                    peak_mb=num("peak_mb"),
                    violations=None if violations is None else int(violations),
                    message=row["message"],
                    robot_fill=float(row.get("robot_fill") or 1.0),
                    cpu_seconds=num("cpu_seconds"),
                    load=num("load"),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise RobomoveError(f"{path}: row {k} is not a robomove bench row: {exc}") from None
    return out


def solution_filename(record: Measurement) -> str:
    return f"{record.scen}-{record.agents}-{record.planner.replace(':', '_')}.txt"


def write_solutions(folder: str | Path, records: Iterable[Measurement]) -> list[Path]:
    """Write each solved record's solution text into `folder` (created); return the files."""
    out: list[Path] = []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for r in records:
        if r.solution is None:
            continue
        target = folder / solution_filename(r)
        atomic_write_text(target, r.solution)
        out.append(target)
    return out
