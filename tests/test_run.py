"""robomove.run: one run record, honest statuses, failures named after the rule that failed,
messages about the run as it ended, one robot order, and the results contract."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from schema_check import results_json, validate_results, validate_verification

from robomove import dsl, resources
from robomove.cli import main
from robomove.run import Run, execute, run_file

# The two robots of scenarios/paper-deadlock.rmv that cross diagonally: the two-corner DC check
# lets robot 1 step into robot 0, both arrive (docs/paper.md).
DC_MISS = """\
workspace 320 x 240
robot 0 (60,60) -> (160,80) priority 4
robot 1 (140,120) -> (80,40) priority 3
"""

# The paper's waypoint for a wall met head-on puts the robot right at the wall's top end; the
# next diagonal step clips it.
WALL_CLIP = """\
workspace 320 x 240
wall w (160,100) -> (160,240)
robot a (20,150) -> (280,150)
"""

HEAD_ON = """\
workspace 640 x 480
robot A (0,0) -> (200,0)
robot B (200,0) -> (0,0)
"""

# The first plan foresees the head-on deadlock at 5 s; B is removed at 3 s and A goes home.
DEADLOCK_AVERTED = HEAD_ON + "at 3 remove robot B\n"

# Declared c, a, then b added by an event, d by a later one; priorities in another order.
ORDER = """\
workspace 640 x 480
robot c (20,20) -> (200,20) priority 1
robot a (20,60) -> (200,60) priority 5
at 2 add robot d (20,140) -> (200,140) priority 9
at 1 add robot b (20,100) -> (200,100) priority 3
"""


def paper(text: str, **kw: object) -> Run:
    return execute(dsl.parse(text), planner="paper", **kw)  # type: ignore[arg-type]


def write(tmp_path: Path, text: str) -> str:
    path = tmp_path / "s.rmv"
    path.write_text(text, encoding="utf-8")
    return str(path)


def rules(run: Run) -> list[str]:
    return [f.rule for f in run.results.failures]


# --------------------------------------------------------------------------- statuses


def test_a_clean_run_is_solved_with_no_failures() -> None:
    run = execute(dsl.parse(ORDER), planner="paper")
    assert run.status == "solved" and run.solved and run.verified
    assert run.results.failures == () and run.results.messages == ()


def test_an_overlap_the_dc_check_misses_is_collided_not_solved() -> None:
    run = paper(DC_MISS)
    assert {r.status for r in run.results.robots} == {"arrived"}  # both arrive ...
    assert run.status == "collided"  # ... through each other
    [failure] = run.results.failures
    assert failure.rule == "dc-check" and failure.robots == ("0", "1")
    assert failure.time == pytest.approx(2.5)
    assert "DC check" in failure.message


def test_a_wall_the_virtual_path_clips_is_collided_and_names_the_rule() -> None:
    run = paper(WALL_CLIP)
    assert run.status == "collided"
    [failure] = run.results.failures
    assert failure.rule == "virtual-path" and failure.robots == ("a",)
    assert "wall w" in failure.message and "virtual path" in failure.message


def test_a_head_on_deadlock_has_its_own_status() -> None:
    run = paper(HEAD_ON)
    assert run.status == "deadlock"
    [failure] = run.results.failures
    assert failure.rule == "deadlock" and failure.robots == ("A", "B")
    assert failure.time == run.results.end_time == 5.0


def test_the_bundled_deadlock_scenario_names_both_failures() -> None:
    run = run_file(str(resources.scenario_path("paper-deadlock.rmv")), planner="paper")
    assert run.status == "collided"  # the overlap outranks the deadlock
    assert rules(run) == ["dc-check", "deadlock"]
    deadlock = run.results.failures[1]
    assert deadlock.robots == ("2", "3") and deadlock.time == 8.0


@pytest.mark.parametrize(
    ("text", "status"),
    [(DC_MISS, "collided"), (WALL_CLIP, "collided"), (HEAD_ON, "deadlock"), (ORDER, "solved")],
)
def test_exit_code_is_0_only_when_solved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, status: str
) -> None:
    code = main(["run", write(tmp_path, text), "--planner", "paper", "--json"])
    data = results_json(capsys.readouterr().out)
    assert data["status"] == status
    assert code == (0 if status == "solved" else 1)


def test_a_run_out_of_computing_time_is_timeout_and_names_the_limit() -> None:
    run = execute(dsl.parse(HEAD_ON), planner="lacam", time_limit=1e-9)
    assert run.status == "timeout"
    [failure] = run.results.failures
    assert failure.rule == "time-limit" and failure.robots == ("A", "B")


# --------------------------------------------------------------------------- messages


def test_a_foreseen_deadlock_that_did_not_happen_is_not_reported() -> None:
    run = paper(DEADLOCK_AVERTED)
    assert run.status == "solved"
    assert [(r.name, r.status) for r in run.results.robots] == [("A", "arrived"), ("B", "removed")]
    text = " ".join(run.results.messages) + " ".join(f.message for f in run.results.failures)
    assert "deadlock" not in text


def test_a_deadlock_after_the_horizon_is_not_reported() -> None:
    run = paper(HEAD_ON, horizon=3.0)
    assert run.results.end_time == 3.0
    assert run.status == "incomplete" and rules(run) == ["horizon"]
    assert all(f.time is None or f.time <= 3.0 for f in run.results.failures)


def test_failures_never_name_a_robot_that_arrived() -> None:
    for name in ("paper-deadlock.rmv", "doors.rmv", "warehouse.rmv"):
        run = run_file(str(resources.scenario_path(name)), planner="paper", time_limit=10)
        arrived = {r.name for r in run.results.robots if r.status == "arrived"}
        end = run.results.end_time
        for f in run.results.failures:
            if f.rule in ("deadlock", "not-arrived"):
                assert not arrived & set(f.robots), (name, f)
            assert f.time is None or f.time <= end + 1e-9, (name, f)


# --------------------------------------------------------------------------- the record


def test_the_run_records_its_settings_and_timings() -> None:
    run = execute(dsl.parse(HEAD_ON), planner="paper", seed=7, time_limit=5.0, horizon=30.0)
    res = run.results
    assert (run.seed, run.time_limit, run.horizon) == (7, 5.0, 30.0)
    assert (res.seed, res.time_limit, res.horizon) == (7, 5.0, 30.0)
    assert res.planner_options == {"refine": None} == run.planner_options
    t = run.timings
    assert t.simulate is not None and t.verify is not None and t.results is not None
    assert t.plan is not None and 0.0 <= t.plan <= t.simulate
    with pytest.raises(AttributeError):
        run.seed = 1  # type: ignore[misc]  # frozen


def test_one_robot_order_everywhere(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Declaration order, then robots added by events in event order: in the Run's results,
    the JSON, the table, report.md and the picture's result box (all from the results)."""
    from robomove.render.raster import Rasterizer
    from robomove.report import markdown

    expected = ["c", "a", "b", "d"]
    run = execute(dsl.parse(ORDER), planner="paper")
    assert list(run.results.robot_order) == expected
    path = write(tmp_path, ORDER)
    main(["run", path, "--planner", "paper", "--json"])
    assert [r["name"] for r in results_json(capsys.readouterr().out)["robots"]] == expected
    main(["run", path, "--planner", "paper"])
    assert listed_in_order(capsys.readouterr().out, expected, "│ {} ")
    assert listed_in_order(markdown(run), expected, "| {} |")
    raster = Rasterizer(run.scenario, run.trajectory, results=run.results)
    assert [a.name for a in raster.arrivals] == expected
    main(["play", path, "--planner", "paper"])  # no terminal: prints the table
    assert listed_in_order(capsys.readouterr().out, expected, "│ {} ")


def listed_in_order(text: str, names: list[str], cell: str) -> bool:
    """Whether each name's `cell` appears in `text`, in the order of `names`."""
    at = [text.index(cell.format(n)) for n in names]
    return at == sorted(at)


# --------------------------------------------------------------------------- the contract


@pytest.mark.parametrize("name", ["paper.rmv", "paper-deadlock.rmv", "tour.rmv", "polygon.rmv"])
def test_results_of_bundled_scenarios_keep_the_schema(name: str) -> None:
    run = run_file(str(resources.scenario_path(name)), planner="paper", time_limit=10)
    validate_results(json.loads(json.dumps(run.results.to_json())))


def test_verify_json_keeps_the_schema(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, DC_MISS)
    traj = tmp_path / "t.json"
    main(["run", path, "--planner", "paper", "--trajectory", str(traj)])
    capsys.readouterr()
    assert main(["verify", path, str(traj), "--json"]) == 1
    data = validate_verification(json.loads(capsys.readouterr().out))
    assert [v["kind"] for v in data["violations"]] == ["robot-robot"]


def test_the_schema_rejects_a_missing_key() -> None:
    from jsonschema import ValidationError

    data = paper(HEAD_ON).results.to_json()
    del data["messages"]
    with pytest.raises(ValidationError, match="messages"):
        validate_results(data)


def test_every_document_the_docs_and_code_name_exists() -> None:
    """Links and ``docs/NAME.md`` mentions in the README, the docs and the code point at files
    of the project (no page a user of it does not have)."""
    import re

    root = Path(__file__).resolve().parent.parent
    texts = [root / "README.md", *(root / "docs").glob("*.md"), *(root / "robomove").rglob("*.py")]
    missing = []
    for path in texts:
        text = path.read_text(encoding="utf-8")
        links = re.findall(r"\]\(([^)#:]+)\)", text) if path.suffix == ".md" else []
        for target in links:
            if not (path.parent / target).exists():
                missing.append((path.name, target))
        pages = re.findall(r"(?<![\w.:/-])((?:[\w.-]+/)*[\w-]+\.md)\b", text)
        for name in [*pages, *re.findall(r"\bdocs/[\w.-]+\.json", text)]:
            # a page named alone is one of docs/; report.md (and DIR/report.md) is an output
            where = (root / name, root / "docs" / name)
            if not name.endswith("report.md") and not any(p.exists() for p in where):
                missing.append((path.name, name))
    assert missing == []
