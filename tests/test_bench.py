"""The benchmark engine: figures from trajectories, lower bounds, sweeps on any executor, CSV,
Kei18 solutions, the plot, and `robomove bench` end to end (process pool and Dask)."""

from __future__ import annotations

import collections
import csv
import os
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.benchmark.figures import arrival_times, kei18_solution, lower_bounds
from robomove.benchmark.isolated import run_isolated, run_spec
from robomove.benchmark.mapimport import grid_to_scenario
from robomove.benchmark.planning import Attempt, grid_trajectory, plan_on_grid
from robomove.benchmark.plot import PLOT_COLORS, summarize, write_plot
from robomove.benchmark.records import (
    CSV_FIELDS,
    Measurement,
    RunSpec,
    read_csv,
    read_records,
    write_csv,
)
from robomove.benchmark.sweep import dask_executor, make_specs, run_sweep
from robomove.cli import main
from robomove.errors import RobomoveError
from robomove.mapf.graph import GridGraph
from robomove.model import Scenario
from robomove.trajectory import Track, Trajectory

HERE = Path(__file__).resolve().parent


# ---------------------------------------------------------------------------------------------
# Helpers: a tiny empty-8-8 instance written to a temporary folder, and test planners that the
# fresh worker processes import by name (``test_bench:...`` with this folder on PYTHONPATH).


def write_instance(folder: Path, agents: int = 6, seed: int = 3) -> tuple[Path, Path]:
    """empty-8-8 and a scenario file of `agents` agents with distinct starts and goals."""
    m = folder / "empty-8-8.map"
    m.write_text("type octile\nheight 8\nwidth 8\nmap\n" + "........\n" * 8, encoding="utf-8")
    rng = np.random.default_rng(seed)
    starts = rng.permutation(64)[:agents]
    goals = rng.permutation(64)[:agents]
    lines = ["version 1"]
    for s, g in zip(starts, goals, strict=True):
        lines.append(f"0\tempty-8-8.map\t8\t8\t{s % 8}\t{s // 8}\t{g % 8}\t{g // 8}\t1.0")
    sc = folder / "empty-8-8-random-1.scen"
    sc.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return m, sc


def stay_put(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
    """Claims success but nobody moves: the bench must not count it as solved."""
    tracks = {r.name: Track(r.name, [0.0], [r.start]) for r in scenario.robots}
    return Attempt("solved", Trajectory(tracks, {}, 0.0), 0.0)


def teleport(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
    """Claims success and jumps every robot to its goal in a millisecond (far too fast)."""
    tracks = {r.name: Track(r.name, [0.0, 0.001], [r.start, r.goal]) for r in scenario.robots}
    return Attempt("solved", Trajectory(tracks, {}, 0.001), 0.0)


def crash(scenario: Scenario, time_limit: float, rng: np.random.Generator) -> Attempt:
    raise ZeroDivisionError("planner bug")


@pytest.fixture
def importable_tests(monkeypatch: pytest.MonkeyPatch) -> None:
    """Let worker processes import this module as ``test_bench``."""
    old = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", str(HERE) + (os.pathsep + old if old else ""))


# ---------------------------------------------------------------------------------------------
# Figures


def bfs(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> int:
    """Plain breadth-first search, the oracle for `lower_bounds`."""
    rows, cols = free.shape
    dist = {start: 0}
    queue = collections.deque([start])
    while queue:
        x, y = queue.popleft()
        if (x, y) == goal:
            return dist[(x, y)]
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < cols and 0 <= ny < rows and free[ny, nx] and (nx, ny) not in dist:
                dist[(nx, ny)] = dist[(x, y)] + 1
                queue.append((nx, ny))
    return -1


@st.composite
def grid_and_pairs(
    draw: st.DrawFn,
) -> tuple[np.ndarray, list[tuple[tuple[int, int], tuple[int, int]]]]:
    rows, cols = draw(st.integers(1, 9)), draw(st.integers(1, 9))
    free = np.array(
        draw(
            st.lists(
                st.lists(st.booleans(), min_size=cols, max_size=cols), min_size=rows, max_size=rows
            )
        )
    )
    cells = [(x, y) for y in range(rows) for x in range(cols)]
    free_cells = [c for c in cells if free[c[1], c[0]]]
    if not free_cells:  # constructive: make one cell free rather than filter
        free[0, 0] = True
        free_cells = [(0, 0)]
    pick = st.sampled_from(free_cells)
    pairs = draw(st.lists(st.tuples(pick, pick), min_size=1, max_size=6))
    return free, pairs


@given(grid_and_pairs())
@settings(max_examples=80)
def test_lower_bounds_equal_plain_bfs(
    case: tuple[np.ndarray, list[tuple[tuple[int, int], tuple[int, int]]]],
) -> None:
    free, pairs = case
    got = lower_bounds(free, pairs).tolist()
    assert got == [bfs(free, s, g) for s, g in pairs]


def test_grid_trajectory_and_figures() -> None:
    free = np.ones((1, 4), dtype=bool)
    s = grid_to_scenario(free, [((0, 0), (2, 0)), ((3, 0), (3, 0))])
    graph = GridGraph.from_free(free)
    # robot 0 waits one step, then walks two cells; robot 1 stays on its goal
    paths = np.array([[0, 3], [0, 3], [1, 3], [2, 3], [2, 3]])
    traj = grid_trajectory(s, graph, paths)
    assert traj.tracks["0"].times.tolist() == [0.0, 1.0, 2.0, 3.0]  # trailing wait dropped
    assert traj.tracks["0"].xy[:, 0].tolist() == [0.0, 0.0, 20.0, 40.0]
    assert traj.tracks["1"].times.tolist() == [0.0]
    assert arrival_times(s, traj) == {"0": 3.0, "1": 0.0}
    assert (
        kei18_solution(s, traj)
        == "0:(0,0),(3,0),\n1:(0,0),(3,0),\n2:(1,0),(3,0),\n3:(2,0),(3,0),\n"
    )
    # leaving the goal and coming back: the arrival is the final one
    back = Trajectory(
        {"0": Track("0", [0, 1, 2, 3], [(40, 0), (40, 0), (20, 0), (40, 0)]), "1": traj.tracks["1"]}
    )
    s2 = grid_to_scenario(free, [((2, 0), (2, 0)), ((3, 0), (3, 0))])
    assert arrival_times(s2, back)["0"] == 3.0
    # not ending on the goal: no arrival; off the cell corners: no Kei18 text
    off = Trajectory({"0": Track("0", [0, 1.5], [(0, 0), (30, 0)]), "1": traj.tracks["1"]})
    assert arrival_times(s, off)["0"] is None
    assert kei18_solution(s, off) is None


# ---------------------------------------------------------------------------------------------
# Specs, sweeps, CSV, plot


def test_make_specs(tmp_path: Path) -> None:
    m, sc = write_instance(tmp_path)
    specs = make_specs([m], agents=[2, 4], planners=["lacam", "prioritized"], time_limit=3)
    assert [(s.scen_name, s.agents, s.planner) for s in specs] == [
        ("empty-8-8-random-1", 2, "lacam"),
        ("empty-8-8-random-1", 2, "prioritized"),
        ("empty-8-8-random-1", 4, "lacam"),
        ("empty-8-8-random-1", 4, "prioritized"),
    ]
    assert make_specs([m], scens=[sc], agents=[1], planners=["hybrid"], time_limit=1)[
        0
    ].scen_path == str(sc)
    with pytest.raises(RobomoveError, match="unknown planner 'astar'"):
        make_specs([m], agents=[1], planners=["astar"], time_limit=1)
    with pytest.raises(RobomoveError, match="no such scenario file"):
        make_specs([m], scen_ids=[2], agents=[1], planners=["lacam"], time_limit=1)
    with pytest.raises(RobomoveError, match="no such map file"):
        make_specs([tmp_path / "nope.map"], agents=[1], planners=["lacam"], time_limit=1)


def fake_runner(spec: RunSpec) -> Measurement:
    """An in-process runner for the plumbing: solved for even agent counts, crashes on 3."""
    if spec.agents == 3:
        raise RuntimeError("worker lost")
    record = Measurement.for_spec(spec, "solved" if spec.agents % 2 == 0 else "timeout")
    record.seconds = spec.agents / 10
    return record


def test_run_sweep_keeps_spec_order_and_reports_failures(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path)
    specs = make_specs([m], agents=[1, 2, 3, 4], planners=["lacam"], time_limit=1)
    seen: list[int] = []
    with ThreadPoolExecutor(max_workers=3) as ex:
        records = run_sweep(
            specs, ex, runner=fake_runner, on_result=lambda r: seen.append(r.agents)
        )
    assert sorted(seen) == [1, 2, 3, 4]
    assert [(r.agents, r.status) for r in records] == [
        (1, "timeout"),
        (2, "solved"),
        (3, "error"),
        (4, "solved"),
    ]
    assert "RuntimeError: worker lost" in records[2].message


def test_csv_and_plot(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path)
    specs = make_specs([m], agents=[2, 4, 6], planners=["lacam", "hybrid"], time_limit=1)
    with ThreadPoolExecutor(max_workers=2) as ex:
        records = run_sweep(specs, ex, runner=fake_runner)
    records[0].sum_of_costs, records[0].lower_bound, records[0].soc_over_lb = 12.0, 10, 1.2
    records[0].message = 'a "quoted", message'
    out = tmp_path / "runs.csv"
    write_csv(out, records)
    rows = read_csv(out)
    assert list(rows[0]) == list(CSV_FIELDS)
    assert [(r["agents"], r["planner"], r["status"]) for r in rows] == [
        ("2", "lacam", "solved"),
        ("2", "hybrid", "solved"),
        ("4", "lacam", "solved"),
        ("4", "hybrid", "solved"),
        ("6", "lacam", "solved"),
        ("6", "hybrid", "solved"),
    ]
    assert rows[0]["sum_of_costs"] == "12" and rows[0]["soc_over_lb"] == "1.2"
    assert rows[0]["message"] == 'a "quoted", message' and rows[1]["sum_of_costs"] == ""
    again = read_records(out)
    assert [r.csv_row() for r in again] == [r.csv_row() for r in records]
    bad = tmp_path / "bad.csv"
    bad.write_text("map,status\nx,maybe\n", encoding="utf-8")
    with pytest.raises(RobomoveError, match="row 2 is not a robomove bench row"):
        read_records(bad)
    summary = summarize(records)
    assert [p.success_rate for p in summary["empty-8-8"]["lacam"]] == [1.0, 1.0, 1.0]
    png = tmp_path / "plot.png"
    write_plot(png, records)
    from PIL import Image

    with Image.open(png) as img:
        assert img.format == "PNG" and img.size[0] == 880
        colors = {c for _, c in img.convert("RGB").getcolors(1 << 20) or []}
    assert PLOT_COLORS[0] in colors and PLOT_COLORS[1] in colors


# ---------------------------------------------------------------------------------------------
# Real runs: every run in a fresh process, judged by the checker


@pytest.mark.slow
def test_claimed_solutions_are_checked(tmp_path: Path, importable_tests: None) -> None:
    m, _sc = write_instance(tmp_path, agents=4)
    specs = make_specs(
        [m],
        agents=[4],
        planners=["test_bench:stay_put", "test_bench:teleport", "test_bench:crash"],
        time_limit=5,
    )
    with ThreadPoolExecutor(max_workers=3) as ex:
        stay, tele, boom = run_sweep(specs, ex)
    assert stay.status == "invalid" and "do not end on their goals" in stay.message
    assert tele.status == "invalid" and tele.violations and "violations" in tele.message
    assert boom.status == "error" and "ZeroDivisionError: planner bug" in boom.message
    assert stay.sum_of_costs is None and tele.sum_of_costs is None
    assert stay.peak_mb is not None and stay.peak_mb > 1


def check_csv(path: Path, planners: list[str], agents: list[int]) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [(int(r["agents"]), r["planner"]) for r in rows] == [
        (n, p) for n in agents for p in planners
    ]
    for r in rows:
        assert r["map"] == "empty-8-8" and r["scen"] == "empty-8-8-random-1"
        assert r["status"] == "solved", r["message"]
        assert r["violations"] == "0"
        soc, lb = float(r["sum_of_costs"]), int(r["lower_bound"])
        assert soc >= lb and float(r["soc_over_lb"]) == pytest.approx(soc / lb, rel=1e-5)
        assert float(r["makespan"]) <= soc
        assert float(r["seconds"]) <= 5.0 * 1.05 + 0.5
        assert float(r["peak_mb"]) > 1
    return rows


@pytest.mark.slow
def test_bench_cli_process_pool(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    m, _sc = write_instance(tmp_path)
    out, sol = tmp_path / "runs.csv", tmp_path / "solutions"
    code = main(
        [
            "bench",
            str(m),
            "-p",
            "grid-lacam,lacam",
            "-a",
            "3,6",
            "-t",
            "5",
            "-w",
            "2",
            "--csv",
            str(out),
            "--solutions",
            str(sol),
            "--plot",
            str(tmp_path / "p.png"),
        ]
    )
    assert code == 0
    rows = check_csv(out, ["grid-lacam", "lacam"], [3, 6])
    # the same lower bound whichever planner ran
    assert rows[0]["lower_bound"] == rows[1]["lower_bound"]
    text = (sol / "empty-8-8-random-1-6-grid-lacam.txt").read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0].startswith("0:") and lines[0].count("(") == 6
    assert len(lines) == int(float(rows[2]["makespan"])) + 1
    assert (tmp_path / "p.png").stat().st_size > 1000
    shown = capsys.readouterr().out
    assert "empty-8-8" in shown and "solved" in shown
    # the runs read back: the same table, merged CSV
    merged = tmp_path / "merged.csv"
    assert main(["bench", "--from-csv", str(out), str(out), "--csv", str(merged)]) == 0
    assert len(read_records(merged)) == 8
    assert "summary over scenario files" in capsys.readouterr().out
    assert main(["bench", str(m), "--from-csv", str(out)]) == 2
    assert main(["bench", str(m), "--csv", str(tmp_path / "no" / "such.csv")]) == 2
    assert "its folder does not exist" in capsys.readouterr().err


@pytest.mark.slow
def test_bench_on_dask_local_cluster(tmp_path: Path) -> None:
    """The same sweep on a Dask cluster: its executor directly, and `--scheduler ADDRESS`."""
    from dask.distributed import Client, LocalCluster

    m, _ = write_instance(tmp_path, agents=4)
    specs = make_specs([m], agents=[2, 4], planners=["grid-lacam"], time_limit=5)
    out = tmp_path / "dask.csv"
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        with Client(cluster) as client:
            records = run_sweep(specs, client.get_executor(pure=False))
        write_csv(out, records)
        check_csv(out, ["grid-lacam"], [2, 4])
        cli_out = tmp_path / "dask-cli.csv"
        args = ["bench", str(m), "-p", "lacam", "-a", "2,4", "-t", "5", "--csv", str(cli_out)]
        assert main([*args, "--scheduler", cluster.scheduler_address]) == 0
    check_csv(cli_out, ["lacam"], [2, 4])
    with (
        pytest.raises(RobomoveError, match="cannot reach the Dask scheduler"),
        dask_executor("tcp://127.0.0.1:9", connect_timeout=0.5),
    ):
        pass


@pytest.mark.slow
def test_process_pool_executor_directly(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path, agents=2)
    specs = make_specs([m], agents=[2], planners=["grid-lacam"], time_limit=5)
    with ProcessPoolExecutor(max_workers=1) as ex:
        (record,) = run_sweep(specs, ex)
    assert record.status == "solved", record.message


def test_import_cli_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from robomove.benchmark.mapimport import import_movingai
    from robomove.dsl import parse

    m, sc = write_instance(tmp_path, agents=5)
    assert main(["import", str(m), "--scen", str(sc), "--agents", "3"]) == 0
    text = capsys.readouterr().out
    assert parse(text) == import_movingai(m, sc, agents=3)
    assert main(["import", str(m), "--agents", "3"]) == 2
    assert "needs a scenario file" in capsys.readouterr().err
    assert main(["import", str(tmp_path / "missing.map")]) == 2
    out = tmp_path / "inst.rmv"
    assert main(["import", str(m), "--scen", str(sc), "-o", str(out)]) == 0
    assert parse(out.read_text(encoding="utf-8")) == import_movingai(m, sc)
    assert "5 robots, 0 blocks" in capsys.readouterr().err


def test_memory_limit_is_reported(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path, agents=2)
    (spec,) = make_specs([m], agents=[2], planners=["lacam"], time_limit=5, memory_limit_mb=120)
    record = run_isolated(spec)
    assert record.status == "error" and "out of memory" in record.message


def test_interrupted_sweep_starts_no_more_runs(tmp_path: Path) -> None:
    m, _ = write_instance(tmp_path)
    specs = make_specs([m], agents=[2, 4, 6, 8, 10, 12], planners=["lacam"], time_limit=1)
    started: list[int] = []

    def runner(spec: RunSpec) -> Measurement:
        started.append(spec.agents)
        time.sleep(0.05)  # long enough for the main thread to see the first result
        return Measurement.for_spec(spec, "solved")

    def stop(record: Measurement) -> None:
        raise KeyboardInterrupt

    with ThreadPoolExecutor(max_workers=1) as ex, pytest.raises(KeyboardInterrupt):
        run_sweep(specs, ex, runner=runner, on_result=stop)
    assert len(started) < len(specs)


def test_hybrid_runs_report_their_first_plan_and_old_csv_files_still_read(tmp_path: Path) -> None:
    m, sc = write_instance(tmp_path, agents=6)
    (spec,) = make_specs([m], scens=[sc], agents=[6], planners=["hybrid"], time_limit=5)
    record = run_spec(spec)
    assert record.status == "solved", record.message
    assert record.first_seconds is not None and record.seconds is not None
    assert 0.0 < record.first_seconds <= record.seconds
    assert record.first_soc_over_lb is not None and record.soc_over_lb is not None
    assert record.first_soc_over_lb >= record.soc_over_lb >= 1.0
    out = tmp_path / "runs.csv"
    write_csv(out, [record])
    (again,) = read_records(out)
    assert again.first_seconds == pytest.approx(record.first_seconds, rel=1e-5)
    # a file written before the first_* columns existed
    old = tmp_path / "old.csv"
    with out.open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    fields = [f for f in CSV_FIELDS if not f.startswith("first_")]
    with old.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    (legacy,) = read_records(old)
    assert legacy.first_seconds is None and legacy.status == "solved"


@pytest.mark.slow
def test_half_cell_robots_play_by_the_standard_rules(tmp_path: Path) -> None:
    """With --robot-fill 0.5 (cells twice the robot's side) the grid solver may let robots follow
    each other around corners, and the checker agrees that this is safe for robots of that
    size, while the same motion by robots that fill their cells collides."""
    from robomove.benchmark.mapimport import import_movingai, scenario_cells, scenario_free
    from robomove.verify import verify

    m, sc = write_instance(tmp_path, agents=40)
    half = import_movingai(m, sc, agents=40, robot_size=20.0, cell=40.0)
    attempt = plan_on_grid("grid-lacam")(half, 10.0, np.random.default_rng(0))
    assert attempt.status == "solved" and attempt.trajectory is not None
    assert verify(half, attempt.trajectory) == []
    full = grid_to_scenario(scenario_free(half), scenario_cells(half), robot_size=40.0)
    assert verify(full, attempt.trajectory) != []

    specs = make_specs(
        [m], scens=[sc], agents=[40], planners=["hybrid"], time_limit=10, robot_fill=0.5
    )
    (record,) = [run_spec(spec) for spec in specs]
    assert record.status == "solved", record.message
    assert record.robot_fill == 0.5 and record.soc_over_lb is not None
    out = tmp_path / "runs.csv"
    write_csv(out, [record])
    (again,) = read_records(out)
    assert again.robot_fill == 0.5 and again.sum_of_costs == record.sum_of_costs
    with pytest.raises(RobomoveError, match="fill"):
        make_specs([m], scens=[sc], agents=[4], planners=["hybrid"], time_limit=1, robot_fill=0)


def test_import_names_a_bad_fill(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    m, sc = write_instance(tmp_path, agents=3)
    for bad in ("0", "1.5", "nan"):
        assert main(["import", str(m), "--scen", str(sc), "--robot-fill", bad]) == 2
        assert "--robot-fill must be in (0, 1]" in capsys.readouterr().err
    assert main(["import", str(m), "--scen", str(sc), "--robot-fill", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "robot_size 10" in out and "grid 20" in out and "robots 0.5 of a cell" in out
