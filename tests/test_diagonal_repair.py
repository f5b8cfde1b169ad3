"""The diagonal plan repaired at events (robomove.planners.diagonal_repair): robots whose plan
still holds keep it, the others are planned around them, priorities honoured, the run clean by
the independent checker, and a recorded live session replays track by track."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import event, given, settings
from strategies_mapf import Generated, solvable_scenarios

from robomove.dsl import parse
from robomove.live import LiveSession, RunOptions
from robomove.model import Scenario
from robomove.planners import get_planner, lattice
from robomove.planners.base import Planner, PlanResult, Problem
from robomove.planners.diagonal import DiagonalFirst
from robomove.planners.diagonal_repair import DiagonalAnswer, RobotPlan
from robomove.run import execute, parse_text
from robomove.simulate import RunOutcome, simulate
from robomove.verify import verify

ROOM = """\
workspace 400 x 400
robot_size 20
speed 20
robot a (0,0) -> (200,200)
robot b (380,0) -> (180,200)
robot c (0,380) -> (200,180)
robot d (380,380) -> (180,180)
"""


class _Watched:
    """A `DiagonalFirst` whose answers before and after each plan are recorded."""

    def __init__(self) -> None:
        self.inner = DiagonalFirst(lattice.HybridPlanner(refine=0.0))
        self.name = self.inner.name
        self.steps: list[tuple[Problem, DiagonalAnswer | None, DiagonalAnswer | None]] = []
        self.results: list[PlanResult] = []

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        before = self.inner.memo()
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        self.steps.append((problem, before, self.inner.memo()))
        self.results.append(result)
        return result

    def repairs(self) -> list[tuple[Problem, DiagonalAnswer, DiagonalAnswer, PlanResult]]:
        """The plans that were repairs: problem, answer before and after, result."""
        return [
            (p, b, a, r)
            for (p, b, a), r in zip(self.steps, self.results, strict=True)
            if b is not None and a is not None and "diagonal_kept" in r.stats
        ]


def _kept(before: DiagonalAnswer, after: DiagonalAnswer) -> set[str]:
    """The robots that kept their plans: their rows, or their tracks handed back (a plan
    without rows after the repair)."""
    return {n for n, plan in after.robots.items() if before.robots.get(n) is plan or not plan.cells}


def _run(sc: Scenario, planner: object) -> RunOutcome:
    return simulate(sc, planner, time_limit=20.0, rng=np.random.default_rng(3))


def _same_after(plan: RobotPlan, times: np.ndarray, xy: np.ndarray, t: float) -> bool:
    """Whether the track (`times`, `xy`) follows `plan`'s track from `t` on."""
    old_t, old_xy = plan.track
    sample = np.concatenate([[t], old_t[old_t > t], times[times > t]])
    for axis in (0, 1):
        a = np.interp(sample, old_t, old_xy[:, axis])
        b = np.interp(sample, times, xy[:, axis])
        if np.abs(a - b).max() > 1e-6:
            return False
    return True


def test_a_robot_added_far_away_leaves_the_others_their_plans() -> None:
    sc = parse(ROOM + "at 3 add robot e (380,200) -> (300,200)\n")
    watched = _Watched()
    out = _run(sc, watched)
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory, goals=True) == []
    [(problem, before, after, result)] = watched.repairs()
    assert problem.time == 3.0
    assert _kept(before, after) == {"a", "b", "c", "d"}
    assert result.stats["diagonal_replanned"] == 1
    for name in "abcd":
        track = out.trajectory.tracks[name]
        assert _same_after(before.robots[name], track.times, track.xy, 3.0)


def test_a_new_block_in_a_robots_way_replans_that_robot_only() -> None:
    # a's diagonal runs through (100,100); the block goes there before a reaches it
    sc = parse(ROOM + "at 1 add block nb (100,100) 20 x 20\n")
    watched = _Watched()
    out = _run(sc, watched)
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory, goals=True) == []
    [(_problem, before, after, _result)] = watched.repairs()
    kept = _kept(before, after)
    assert "a" not in kept and {"b", "d"} <= kept


def test_a_robot_of_higher_priority_added_replans_every_robot_below_it() -> None:
    sc = parse(
        ROOM.replace("robot b (380,0) -> (180,200)", "robot b (380,0) -> (180,200) priority 2")
        + "at 3 add robot e (380,200) -> (300,200) priority 1\n"
    )
    watched = _Watched()
    out = _run(sc, watched)
    assert out.status == "solved", out.messages
    assert verify(sc, out.trajectory, goals=True) == []
    for _problem, before, after, _result in watched.repairs():
        assert _kept(before, after) <= {"b"}


def _check_priorities(watched: _Watched) -> None:
    """In every repair nobody of lower priority than a replanned robot kept its plan."""
    for problem, before, after, _result in watched.repairs():
        kept = _kept(before, after)
        prio = {st.robot.name: st.robot.priority for st in problem.robots}
        fresh = [prio[n] for n in prio if n not in kept]
        if fresh:
            assert all(prio[n] >= max(fresh) for n in kept)


def _check(generated: Generated) -> None:
    sc = dataclasses.replace(generated.scenario, motion_setting="any-angle")
    watched = _Watched()
    out = _run(sc, watched)
    event(f"repairs: {min(len(watched.repairs()), 2)}")
    assert verify(sc, out.trajectory) == [], out.messages
    _check_priorities(watched)
    for problem, before, after, result in watched.repairs():
        for name in _kept(before, after):
            st = next(s for s in problem.robots if s.robot.name == name)
            times, xy = result.tracks[name]
            handed = before.handed or {}
            plan = before.robots.get(name)
            if after.robots[name] is not plan:
                plan = RobotPlan(0, (), handed[name])
            assert plan is not None and _same_after(plan, times, xy, st.ready)
    full = _run(sc, get_planner("hybrid", refine=0.0))
    assert verify(sc, full.trajectory) == [], full.messages


@pytest.mark.slow
@settings(max_examples=15)
@given(solvable_scenarios(max_robots=8, speeds=False, off_lattice=False, events="add"))
def test_generated_repairs_with_added_robots_are_clean(generated: Generated) -> None:
    _check(generated)


@pytest.mark.slow
@settings(max_examples=40)
@given(solvable_scenarios(max_robots=8, speeds=False, off_lattice=False, events="remove"))
def test_generated_repairs_with_removals_are_clean(generated: Generated) -> None:
    _check(generated)


@pytest.mark.slow
@settings(max_examples=40)
@given(solvable_scenarios(max_robots=8, speeds=False, events="any"))
def test_generated_repairs_with_new_walls_and_blocks_are_clean(generated: Generated) -> None:
    _check(generated)


def test_a_live_session_of_two_changes_replays_track_by_track() -> None:
    text = ROOM + "robot f (0,200) -> (380,120)\nrobot g (200,0) -> (120,380)\n"
    session = LiveSession(text, "room.rmv", options=RunOptions(refine=0.0), background=False)
    session.add_robot((380.0, 200.0), (300.0, 220.0), 2.0)
    session.poll()
    session.add_block((100.0, 300.0), (120.0, 320.0), 4.0)
    live = session.poll()
    assert live is not None and session.applied is not None and session.applied.same_before
    assert session.applied.plans_reused == 2  # the plans at 0 and 2 s
    assert live.solved and live.violations == ()
    replay = execute(parse_text(session.record_text(), "recorded.rmv"), refine=0.0)
    for name, track in replay.trajectory.tracks.items():
        seen = live.trajectory.tracks[name]
        assert track.times.tolist() == seen.times.tolist()
        assert track.xy.tolist() == seen.xy.tolist()


@pytest.mark.slow
def test_a_robot_boxed_in_at_the_repair_takes_its_neighbours_with_it() -> None:
    from pathlib import Path

    from robomove.dsl import load

    # 300 robots; at 4.1 s one is added across the floor: a replanned robot finds every move
    # and the wait blocked by kept robots as the plan starts, and the repair replans those
    # robots with it in a second round instead of giving up
    sc = load(Path(__file__).parent / "data" / "warehouse_early_change.rmv")
    out = simulate(sc, get_planner("hybrid"), time_limit=60.0, rng=np.random.default_rng(0))
    assert out.status == "solved" and verify(sc, out.trajectory) == []
    assert out.last_plan_at == pytest.approx(4.1)
    assert "diagonal_repair" not in out.stats  # the repair was made
    kept, replanned = int(out.stats["diagonal_kept"]), int(out.stats["diagonal_replanned"])
    assert kept + replanned == 301 and kept > replanned > 1
    assert int(out.stats["diagonal_rounds"]) > 1


class _Recorded:
    """A planner whose problems and answers (the tracks handed back) are recorded."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = "recorded"
        self.plans: list[tuple[Problem, PlanResult]] = []

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        self.plans.append((problem, result))
        return result


def test_robots_the_any_angle_step_moved_off_their_rows_keep_their_tracks() -> None:
    from pathlib import Path

    from robomove.dsl import load

    # the paper's floor: the any-angle step takes every robot off its diagonal rows, and at 6 s
    # robot 5 is added (lowest priority): robots 0-4 keep the tracks handed back at 0 s, and
    # only robot 5 is planned, around them
    sc = load(Path(__file__).parent.parent / "scenarios" / "paper.rmv")
    recorded = _Recorded(get_planner("hybrid", refine=0.0))
    out = _run(sc, recorded)
    assert out.status == "solved" and verify(sc, out.trajectory, goals=True) == []
    [(_p0, first), (problem, event_plan)] = recorded.plans
    assert problem.time == 6.0
    stats = event_plan.stats
    assert stats["diagonal_kept"] == 5 and stats["diagonal_replanned"] == 1
    assert int(stats["diagonal_followed"]) >= 1  # kept off its rows
    for st in problem.robots:
        if st.robot.name == "5":
            continue
        handed = RobotPlan(0, (), first.tracks[st.robot.name])
        assert _same_after(handed, *event_plan.tracks[st.robot.name], st.ready)


def test_a_new_block_on_a_track_kept_off_the_rows_replans_that_robot() -> None:
    from pathlib import Path

    # on the paper's floor robot 3 is off its rows at 6 s and goes from (300,200) to
    # (340,200) after 10 s; a block put between them at 6 s must not be run through
    text = (Path(__file__).parent.parent / "scenarios" / "paper.rmv").read_text()
    sc = parse(text + "at 6 add block nb (320,200) 20 x 20\n")
    planner = get_planner("hybrid", refine=0.0)
    recorded = _Recorded(planner)
    out = _run(sc, recorded)
    assert out.status == "solved" and verify(sc, out.trajectory, goals=True) == []
    [(_p0, first), (problem, event_plan)] = recorded.plans
    times, xy = first.tracks["3"]
    later = xy[times > 6.0]
    assert any(tuple(p) == (300.0, 200.0) for p in later)
    assert any(tuple(p) == (340.0, 200.0) for p in later)
    st = next(s for s in problem.robots if s.robot.name == "3")
    handed = RobotPlan(0, (), first.tracks["3"])
    assert not _same_after(handed, *event_plan.tracks["3"], st.ready)
    assert int(event_plan.stats["diagonal_replanned"]) >= 2  # robot 5 and robot 3


def _arrivals(sc: Scenario, out: RunOutcome) -> dict[str, float]:
    """Each robot's arrival time (every robot arrived)."""
    goals = {r.name: r.goal for r in sc.all_robots()}
    arrived: dict[str, float] = {}
    for name, track in out.trajectory.tracks.items():
        t = track.arrival(goals[name])
        assert t is not None, name
        arrived[name] = t
    return arrived


@pytest.mark.slow
def test_a_kept_robot_crossing_a_replanned_robots_goal_later_is_replanned_with_it() -> None:
    from pathlib import Path
    from unittest import mock

    from robomove.dsl import load
    from robomove.planners.diagonal_repair import _Repair

    # r18, added at 8 s, reaches its goal (120,340) at 13 s; r17, kept from the plan of 4 s,
    # passes over that goal at about 21 s, so with r17 kept r18 steps aside and comes back at
    # 22 s; replanned with r18, r17 goes round and r18 stays
    sc = load(Path(__file__).parent / "data" / "gate_opens.rmv")
    out = simulate(sc, get_planner(sc.planner), time_limit=20.0, rng=np.random.default_rng(0))
    assert out.status == "solved" and verify(sc, out.trajectory, goals=True) == []
    with mock.patch.object(_Repair, "_goal_passers", return_value=set()):
        alone = simulate(sc, get_planner(sc.planner), time_limit=20.0, rng=np.random.default_rng(0))
    assert alone.status == "solved" and verify(sc, alone.trajectory, goals=True) == []
    new, old = _arrivals(sc, out), _arrivals(sc, alone)
    assert old["r18"] == pytest.approx(22.0)
    assert new["r18"] < old["r18"]
    assert sum(new.values()) < sum(old.values())
