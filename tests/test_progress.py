"""A run tells its progress to a callback (robomove.progress), the command line shows it only
on a terminal, and Ctrl-C during refinement keeps the best plan found so far."""

from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from robomove.cli import Terminated, main
from robomove.dsl import parse
from robomove.mapf.conflict import fast_plan_violations
from robomove.mapf.graph import GridGraph
from robomove.mapf.lacam import sum_of_costs
from robomove.mapf.refine import RefineOptions, refine_plan
from robomove.progress import PHASES, ProgressEvent
from robomove.run import execute

# four robots crossing a small hall with a pillar: a first plan that refinement can improve
CROSSING = """\
title "crossing"
workspace 200 x 200
grid 20
block pillar (80,80) 40 x 40
robot a (0,0) -> (180,180)
robot b (180,0) -> (0,180)
robot c (0,180) -> (180,0)
robot d (180,180) -> (0,0)
"""

# ten robots swapping sides of a hall between two walls, on the lattice only: the first plan
# (222) is above its lower bound (214) and refinement takes dozens of iterations
SWAP = """\
title "swap"
workspace 300 x 200
grid 20
motion grid
block w1 (100,40) 20 x 120
block w2 (180,40) 20 x 120
robot a0 (0,0) -> (280,180)
robot a1 (0,40) -> (280,140)
robot a2 (0,80) -> (280,100)
robot a3 (0,120) -> (280,60)
robot a4 (0,160) -> (280,20)
robot b0 (280,0) -> (0,180)
robot b1 (280,40) -> (0,140)
robot b2 (280,80) -> (0,100)
robot b3 (280,120) -> (0,60)
robot b4 (280,160) -> (0,20)
"""


@pytest.mark.parametrize(
    ("motion", "expected"),
    [
        ("grid", ["roadmap", "planning", "refining", "checking"]),
        # the diagonal plan is below any 4-connected one: no 4-connected plan to refine
        ("any-angle", ["roadmap", "planning", "smoothing", "checking"]),
    ],
)
def test_a_run_tells_the_phases_in_order(motion: str, expected: list[str]) -> None:
    """roadmap, planning, refining (with the best sum of costs, never rising), smoothing,
    checking: each phase after the ones before it, and checking last."""
    events: list[ProgressEvent] = []
    sc = parse(CROSSING + f"motion {motion}\n")
    run = execute(sc, planner="hybrid", progress=events.append)
    assert run.results.status == "solved"
    phases = [e.phase for e in events]
    firsts = [p for k, p in enumerate(phases) if p not in phases[:k]]
    assert firsts == expected
    assert [PHASES.index(p) for p in phases] == sorted(PHASES.index(p) for p in phases)
    best = [e.best for e in events if e.phase == "refining"]
    assert all(b is not None for b in best)
    assert best == sorted(best, reverse=True)  # type: ignore[type-var]
    assert all(e.deadline is not None for e in events if e.phase == "refining")


def test_without_a_callback_nothing_is_told_and_the_run_is_the_same() -> None:
    """The callback only listens: with refinement off the plan is the same either way."""
    sc = parse(CROSSING)
    told = execute(sc, planner="hybrid", refine=0.0, progress=lambda e: None)
    plain = execute(sc, planner="hybrid", refine=0.0)
    assert told.results.to_json()["robots"] == plain.results.to_json()["robots"]


def test_no_progress_output_when_stderr_is_not_a_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "crossing.rmv"
    path.write_text(CROSSING)
    assert main(["run", str(path)]) == 0
    assert capsys.readouterr().err == ""


def _walk_plan() -> tuple[GridGraph, np.ndarray, np.ndarray]:
    """Twelve robots wandering on an open 8 x 8 grid before going home: much to refine."""
    rng = np.random.default_rng(3)
    g = GridGraph.from_free(np.ones((8, 8), dtype=bool))
    q = rng.permutation(g.num_nodes)[:12].tolist()
    rows = [list(q)]
    for _ in range(200):
        i = int(rng.integers(12))
        options = [int(w) for w in g.neighbors[q[i]] if w >= 0 and w not in q]
        if options:
            q[i] = options[int(rng.integers(len(options)))]
        rows.append(list(q))
    paths = np.array(rows, dtype=np.int64)
    return g, paths, paths[-1].copy()


class _CtrlC:
    """A progress callback that raises KeyboardInterrupt (as Ctrl-C does) at its `at`-th call
    (the first comes before the first iteration, then one after each), and remembers the sums
    of costs it was told."""

    def __init__(self, at: int, error: type[KeyboardInterrupt] = KeyboardInterrupt) -> None:
        self.at, self.error = at, error
        self.seen: list[int] = []

    def __call__(self, soc: int) -> None:
        self.seen.append(soc)
        if len(self.seen) == self.at:
            raise self.error


def _refine(progress: _CtrlC) -> tuple[np.ndarray, np.ndarray, GridGraph, object]:
    g, paths, goals = _walk_plan()
    res = refine_plan(
        g,
        paths,
        goals,
        deadline=time.monotonic() + 60.0,
        rng=np.random.default_rng(0),
        options=RefineOptions(min_gain=0.0),
        progress=progress,
    )
    return res.paths, goals, g, res.stats


def test_ctrl_c_during_refinement_keeps_the_best_plan_so_far() -> None:
    """The search ends at the interrupt with the plan of the last finished iteration: valid,
    as cheap as the last sum of costs told, cheaper than the input."""
    stop = _CtrlC(at=40)
    out, goals, g, stats = _refine(stop)
    assert stats.stop_reason == "interrupted"  # type: ignore[attr-defined]
    assert stats.iterations == 39  # type: ignore[attr-defined]
    assert fast_plan_violations(g, out) == []
    assert sum_of_costs(out, goals) == stop.seen[-2] < stop.seen[0]


def test_a_termination_request_is_not_taken_for_ctrl_c() -> None:
    """SIGTERM (robomove.cli.Terminated, a KeyboardInterrupt) stops the search at once."""
    with pytest.raises(Terminated):
        _refine(_CtrlC(at=5, error=Terminated))


def test_a_run_interrupted_while_refining_is_reported_with_its_plan() -> None:
    """Ctrl-C in the first refinement (after its second iteration): the run goes on with the
    plan it has, is solved and checked, and its stats say the refinement was interrupted."""
    calls = [0]

    def ctrl_c(event: ProgressEvent) -> None:
        if event.phase == "refining":
            calls[0] += 1
            if calls[0] == 3:
                raise KeyboardInterrupt

    run = execute(parse(SWAP), planner="hybrid", progress=ctrl_c)
    assert run.results.status == "solved" and not run.violations
    stats = run.results.stats
    assert stats["refine_stop"] == "interrupted" and stats["refine_iterations"] == 2


def test_ctrl_c_inside_an_iteration_restores_the_last_complete_plan(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Ctrl-C while a neighbourhood is taken back and half replanned (inside a single-agent
    search): the search hands out the plan of the last finished iteration, complete, valid and
    as cheap as the last sum of costs told."""
    from robomove.mapf import refine as refine_module

    real = refine_module.sipp  # type: ignore[attr-defined]
    calls = [0]

    def sipp_then_ctrl_c(*args: object, **kwargs: object) -> object:
        calls[0] += 1
        if calls[0] == 60:
            raise KeyboardInterrupt
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(refine_module, "sipp", sipp_then_ctrl_c)
    seen = _CtrlC(at=10**9)
    out, goals, g, stats = _refine(seen)
    assert stats.stop_reason == "interrupted"  # type: ignore[attr-defined]
    assert fast_plan_violations(g, out) == []
    assert np.array_equal(out[-1], goals)
    assert sum_of_costs(out, goals) == seen.seen[-1] <= seen.seen[0]


def test_on_a_terminal_the_line_shows_phase_best_bound_and_time_left(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """What the command line shows of an event, and that it listens only on a terminal."""
    from rich.console import Console
    from rich.progress import Progress

    from robomove.cli import progress as cli_progress

    column = cli_progress._RunColumn()
    bar = Progress(column, console=Console(file=io.StringIO()))
    task = bar.add_task("run", total=None, event=None)
    assert column.render(bar.tasks[0]).plain == "starting"
    event = ProgressEvent("refining", 4.0, 11454, 9838, time.monotonic() + 2.0)
    bar.update(task, event=event)
    text = column.render(bar.tasks[0]).plain
    assert text.startswith("refining (plan at t = 4 s) · best sum of costs 11454")
    assert "(lower bound 9838)" in text and "s left" in text
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    with cli_progress.run_progress() as sink:
        assert sink is None
