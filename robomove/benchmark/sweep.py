"""Benchmark sweeps: the cross product of instances and planners, submitted to any
`concurrent.futures.Executor` (a local process pool or a Dask cluster's, `dask_executor`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path
from typing import Any

from robomove.benchmark.isolated import run_isolated
from robomove.benchmark.records import KNOWN_PLANNERS, Measurement, RunSpec
from robomove.errors import RobomoveError
from robomove.model import DEFAULT_ROBOT_SIZE


def make_specs(
    maps: Sequence[str | Path],
    *,
    scens: Sequence[str | Path] | None = None,
    scen_ids: Sequence[int] = (1,),
    agents: Sequence[int],
    planners: Sequence[str],
    time_limit: float,
    seed: int = 0,
    robot_size: float = DEFAULT_ROBOT_SIZE,
    robot_fill: float = 1.0,
    want_solution: bool = False,
    memory_limit_mb: int | None = None,
) -> list[RunSpec]:
    """The cross product of maps x scenario files x agent counts x planners.

    Without explicit `scens`, each map ``M.map`` uses ``M-random-I.scen`` beside it for each I
    in `scen_ids` (the benchmark's naming). With `scens`, each scen file goes with the map its
    name starts with (or with every map when there is only one).
    """
    if not 0 < robot_fill <= 1:
        raise RobomoveError(f"the robot fill must be in (0, 1], got {robot_fill:g}")
    for p in planners:
        if p not in KNOWN_PLANNERS and ":" not in p:
            raise RobomoveError(f"unknown planner {p!r}; choose one of {', '.join(KNOWN_PLANNERS)}")
    pairs: list[tuple[Path, Path]] = []
    for m in maps:
        mp = Path(m)
        if not mp.is_file():
            raise RobomoveError(f"{m}: no such map file")
        if scens:
            mine = [Path(s) for s in scens if len(maps) == 1 or Path(s).name.startswith(mp.stem)]
            if not mine:
                raise RobomoveError(f"{m}: none of the scenario files belongs to this map")
        else:
            mine = [mp.with_name(f"{mp.stem}-random-{i}.scen") for i in scen_ids]
        for sp in mine:
            if not sp.is_file():
                raise RobomoveError(f"{sp}: no such scenario file")
            pairs.append((mp, sp))
    return [
        RunSpec(
            str(mp),
            str(sp),
            n,
            planner,
            float(time_limit),
            seed,
            robot_size,
            want_solution,
            memory_limit_mb,
            robot_fill,
        )
        for mp, sp in pairs
        for n in agents
        for planner in planners
    ]


def run_sweep(
    specs: Sequence[RunSpec],
    executor: Executor,
    *,
    runner: Callable[[RunSpec], Measurement] = run_isolated,
    on_result: Callable[[Measurement], None] | None = None,
) -> list[Measurement]:
    """Submit every spec to `executor`, return the records in spec order.

    Any `concurrent.futures.Executor` works: a ProcessPoolExecutor, a ThreadPoolExecutor, or
    the executor of a Dask client (``client.get_executor()``). `runner` must be picklable for
    process-based executors. `on_result` is called as each run finishes (for progress bars).
    A run whose submission itself fails (a worker lost) gives an error record.
    """
    futures: dict[Future[Measurement], int] = {
        executor.submit(runner, spec): i for i, spec in enumerate(specs)
    }
    records: list[Measurement | None] = [None] * len(specs)
    try:
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                record = fut.result()
            except Exception as exc:
                record = Measurement.for_spec(specs[i], "error", f"{type(exc).__name__}: {exc}")
            records[i] = record
            if on_result is not None:
                on_result(record)
    except BaseException:
        # interrupted (Ctrl-C) or a callback failed: do not start the runs still queued
        for fut in futures:
            fut.cancel()
        raise
    return [r for r in records if r is not None]


@contextlib.contextmanager
def dask_executor(
    address: str, *, workers: int = 1, connect_timeout: float = 10.0
) -> Iterator[Executor]:
    """An Executor running on the Dask cluster at `address` (``local`` starts a LocalCluster).

    Needs the optional extra ``robomove[cluster]``; every worker needs robomove installed and
    the map and scenario files at the same paths. A LocalCluster listens on 127.0.0.1 only,
    its dashboard too (port 8787, or a free one); ``ROBOMOVE_DASK_DASHBOARD`` chooses another
    address for the dashboard (``0.0.0.0:8787`` to share it: it has no authentication) or
    ``off``. An address that does not answer as a Dask scheduler is a RobomoveError.
    """
    import os

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise RobomoveError(
            "the Dask scheduler needs the optional extra: pip install 'robomove[cluster]'"
        ) from None
    dashboard = os.environ.get("ROBOMOVE_DASK_DASHBOARD", "127.0.0.1:8787").strip()
    with contextlib.ExitStack() as stack:
        if address == "local":
            try:
                cluster = stack.enter_context(
                    LocalCluster(  # type: ignore[no-untyped-call]
                        n_workers=max(1, workers),
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None if dashboard in ("", "off") else dashboard,
                    )
                )
            except (OSError, ValueError, TypeError) as exc:
                raise RobomoveError(f"cannot start a local Dask cluster: {exc}") from None
            client = stack.enter_context(Client(cluster))  # type: ignore[no-untyped-call]
        else:
            import threading

            # the connection runs in a thread bounded by the timeout: a server that accepts
            # the connection but never answers the handshake (not a scheduler) would hang it
            found: dict[str, Any] = {}

            def connect() -> None:
                try:
                    found["client"] = Client(  # type: ignore[no-untyped-call]
                        address, timeout=f"{connect_timeout}s"
                    )
                except Exception as exc:  # whatever answers, it is not a scheduler
                    found["error"] = exc

            thread = threading.Thread(target=connect, daemon=True)
            thread.start()
            thread.join(connect_timeout + 5.0)
            if "client" not in found:
                error = found.get("error")
                reason = (
                    f"no answer within {connect_timeout + 5.0:g} s"
                    if error is None
                    else (str(error).splitlines()[0] if str(error) else type(error).__name__)
                )
                raise RobomoveError(f"cannot reach the Dask scheduler at {address}: {reason}")
            client = stack.enter_context(found["client"])
        yield client.get_executor(pure=False)


# ---------------------------------------------------------------------------------------------
# Output
