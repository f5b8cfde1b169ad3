"""The diagonal plan repaired at events (robomove.planners.diagonal_repair): robots whose plan
still holds keep it, the others are planned around them, priorities honoured, the run clean by
the independent checker, and a recorded live session replays track by track."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from strategies_mapf import Generated, solvable_scenarios

from robomove.dsl import parse
from robomove.live import LiveSession, RunOptions
from robomove.mapf.footprints import NEVER, FootprintTable
from robomove.model import Scenario
from robomove.planners import get_planner, lattice
from robomove.planners.base import Planner, PlanResult, Problem
from robomove.planners.diagonal import DiagonalFirst
from robomove.planners.diagonal_repair import DiagonalAnswer, RobotPlan, _Repair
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


def _run(sc: Scenario, planner: Planner) -> RunOutcome:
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
    """A planner whose problems and answers (the tracks handed back) are recorded, with the
    diagonal answer remembered before each plan (the any-angle wrapper's `DiagonalFirst`)."""

    def __init__(self, inner: Planner) -> None:
        self.inner = inner
        self.name = "recorded"
        self.plans: list[tuple[Problem, PlanResult]] = []
        self.memos: list[DiagonalAnswer | None] = []

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        diagonal = getattr(self.inner, "inner", None)
        assert isinstance(diagonal, DiagonalFirst)
        self.memos.append(diagonal.memo())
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
    # the premise: at 6 s robot 3 follows its track handed back, which is not its rows
    answer = recorded.memos[1]
    assert answer is not None and answer.handed is not None
    assert answer.handed["3"] is first.tracks["3"] or _same_after(
        RobotPlan(0, (), answer.handed["3"]), times, xy, 0.0
    )
    assert not _same_after(answer.robots["3"], times, xy, st.ready)
    handed = RobotPlan(0, (), first.tracks["3"])
    assert not _same_after(handed, *event_plan.tracks["3"], st.ready)
    assert int(event_plan.stats["diagonal_replanned"]) >= 2  # robot 5 and robot 3


# grid pitch above the robot size, both goals off the lattice: a's square at (62,80) and b's
# at (100,80) both reach the tile of the node (80,80), a arriving long before b
SHARED_TILE = """\
workspace 400 x 200
robot_size 20
grid 40
speed 20
robot a (0,0) -> (62,80)
robot b (360,0) -> (100,80)
at 2 add robot e (360,160) -> (300,160)
"""


def _repairs_made(watched: _Watched) -> list[tuple[Problem, DiagonalAnswer]]:
    """The problems a repair was tried on (an answer was remembered) and that answer."""
    return [(p, b) for p, b, _a in watched.steps if b is not None]


def _protections_hold(
    repair: _Repair, table: FootprintTable, kept: dict[int, list[int] | None]
) -> None:
    """Every kept robot's own goal protection holds in `table`: each tile it parks on stays
    parked from its step on (or earlier), by the exact rule only when its own is exact."""
    _goals, _here, _targets, held = _frame(repair)
    for j, path in kept.items():
        _entries, parks, _tops = repair._entered(j, path, held[j])
        for tile, (owner, step, exact) in parks:
            assert owner == j and j in table.parked_by(tile)
            _who, merged_step, merged_exact = table.parked[tile]
            assert merged_step <= step and (exact or not merged_exact)


def _frame(repair: _Repair) -> tuple[list[int], list[int], list[object], list[tuple[int, ...]]]:
    frame = repair.frame()
    assert not isinstance(frame, str), frame
    goals, here, targets, held = frame
    return goals, here, list(targets), held


def test_two_kept_goals_on_one_tile_keep_both_protections() -> None:
    sc = parse(SHARED_TILE)
    watched = _Watched()
    out = _run(sc, watched)
    assert out.status == "solved" and verify(sc, out.trajectory, goals=True) == []
    [(problem, before)] = _repairs_made(watched)
    repair = _Repair(problem, before, math.inf)
    _goals, here, _targets, held = _frame(repair)
    kept = repair.kept()
    assert set(kept) == {0, 1}
    shared = set(held[0]) & set(held[1])
    assert shared  # the premise: both goals reach one tile
    for _round in range(2):  # the first table, then one built again as a later round does
        table = repair.table(kept, here, held)
        _protections_hold(repair, table, kept)
        for tile in shared:
            assert set(table.parked_by(tile)) == {0, 1}
            # a step onto the tile from the earlier robot's arrival on is refused
            step = min(table.parked[tile][1], NEVER)
            u = next(w for _d, w, tiles in table.moves[tile] if w != tile)
            d, tiles = table.move(2, u, tile)
            assert table.blocked(2, u, d, tiles, step)


def _repair_at_three() -> _Repair:
    """The repair of ROOM at 3 s (a robot added far away), to try `_closures` on."""
    watched = _Watched()
    _run(parse(ROOM + "at 3 add robot e (380,200) -> (300,200)\n"), watched)
    [(problem, before, _after, _result)] = watched.repairs()
    return _Repair(problem, before, math.inf)


Closed = tuple[set[tuple[tuple[float, float], int, int]], set[tuple[float, float]], int]


def _closures_of(repair: _Repair, times: list[float], xy: list[tuple[float, float]]) -> Closed:
    """`_closures` of a track handed to robot 0, with the tiles as positions."""
    repair.closed.pop(0, None)
    repair.whole[0] = (np.asarray(times), np.asarray(xy, dtype=np.float64))
    spans, ends, end = repair._closures(0)
    pos = repair.lattice.position
    return {(pos(t), lo, hi) for t, lo, hi in spans}, {pos(t) for t in ends}, end


def test_a_piece_ending_on_a_row_boundary_closes_only_the_rows_it_overlaps() -> None:
    repair = _repair_at_three()
    t0 = repair.before.origin + repair.k0 * repair.before.row
    r = repair.before.row
    spans, ends, end = _closures_of(repair, [t0 + r, t0 + 3 * r], [(200, 200), (240, 200)])
    assert spans == {((x, 200.0), 1, 2) for x in (200.0, 220.0, 240.0)}  # rows 1 and 2, not 3
    assert ends == {(240.0, 200.0)} and end == 3  # parked from the row it arrives at


def test_the_end_square_is_parked_from_the_row_the_robot_gets_there_in() -> None:
    repair = _repair_at_three()
    t0 = repair.before.origin + repair.k0 * repair.before.row
    r = repair.before.row
    spans, _ends, end = _closures_of(repair, [t0 + r, t0 + 2.5 * r], [(200, 200), (230, 200)])
    assert end == 2  # in the middle of row 2, which the piece closes too
    assert {(lo, hi) for _p, lo, hi in spans} == {(1, 2)}
    # an off-lattice end square reaches both tiles it overlaps
    assert {p for p, _lo, _hi in spans} == {(200.0, 200.0), (220.0, 200.0), (240.0, 200.0)}


def test_a_piece_begun_before_the_event_closes_from_the_row_of_the_event() -> None:
    repair = _repair_at_three()
    t0 = repair.before.origin + repair.k0 * repair.before.row
    now, r = repair.problem.time, repair.before.row
    times = [now - 3 * r, now - 2 * r, t0 + 2 * r]  # the first piece ends before the event
    spans, ends, end = _closures_of(repair, times, [(0, 0), (200, 200), (260, 200)])
    assert {(lo, hi) for _p, lo, hi in spans} == {(0, 1)}
    assert (0.0, 0.0) not in {p for p, _lo, _hi in spans}
    assert ends == {(260.0, 200.0)} and end == 2


@pytest.mark.slow
@settings(max_examples=30)
@given(solvable_scenarios(max_robots=8, speeds=False, events="any"))
def test_generated_events_on_the_default_stack_are_clean(generated: Generated) -> None:
    # any-angle round the diagonal attempt, as get_planner builds it: kept robots off their
    # rows (the any-angle step moved them) and replanned ones together
    sc = dataclasses.replace(generated.scenario, motion_setting="any-angle")
    recorded = _Recorded(get_planner(sc.planner))
    out = _run(sc, recorded)
    followed = any(int(r.stats.get("diagonal_followed", 0)) > 0 for _p, r in recorded.plans)
    event(f"diagonal_followed: {followed}")
    assert verify(sc, out.trajectory) == [], out.messages


# at 2.5 s (a0 enters) r7 is still on a long any-angle piece from (0,40) to (20,0) until
# 4.2 s, and r4, replanned, stands on its goal's node (0,0) until the plan starts: its last
# leg to (8,8) must wait for that row, not start at once into r7's sweep
FINISHING_MOVE = """\
workspace 100 x 140
robot_size 10
grid 20
speed 20
robot r0 (60,100) -> (6,60) priority 1
robot r1 (80,100) -> (0,40) priority 2
robot r2 (0,60) -> (20,60) priority 2
robot r3 (83,41) -> (40,0) priority 1
robot r4 (20,40) -> (8,8)
robot r5 (80,0) -> (60,100)
robot r6 (40,80) -> (20,40)
robot r7 (9,84) -> (40,20) priority 1
robot r8 (24,86) -> (85,64)
at 1.5 add robot a0 (20,100) -> (60,0)
"""


def test_a_replanned_last_leg_waits_for_the_plan_while_others_finish_their_moves() -> None:
    sc = parse(FINISHING_MOVE)
    recorded = _Recorded(get_planner("hybrid"))
    out = _run(sc, recorded)
    [_first, (problem, plan)] = recorded.plans
    r7 = next(st for st in problem.robots if st.robot.name == "r7")
    assert r7.ready > problem.time + 1.0  # the premise: r7 finishes a long move
    assert int(plan.stats["diagonal_replanned"]) >= 1
    assert verify(sc, out.trajectory) == [], out.messages


def _finishing(standing: tuple[float, float], ready: float, *, known: bool = True) -> str:
    """`_flights_meet` of robot a finishing a move from (100,100) to (160,100) over the
    event's 3 s to 5 s (a piece begun at 2 s) and robot b standing at `standing` from `ready`
    (coming from below, its move `known` to the answer or not), both replanned."""
    from robomove.model import Robot
    from robomove.planners.base import RobotState

    repair = _repair_at_three()
    now = repair.problem.time
    a = Robot("a", (80.0, 100.0), (300.0, 100.0))
    b = Robot("b", standing, (300.0, 300.0))
    states = (RobotState(a, (160.0, 100.0), now + 2.0, 20.0), RobotState(b, standing, ready, 20.0))
    track = (np.asarray([now - 1.0, now + 2.0]), np.asarray([[100.0, 100.0], [160.0, 100.0]]))
    robots = {"a": RobotPlan(0, (), track)}
    if known:
        come = np.asarray([[standing[0], 300.0], list(standing)])
        robots["b"] = RobotPlan(0, (), (np.asarray([now - 1.0, ready]), come))
    repair.problem = dataclasses.replace(repair.problem, robots=states)
    repair.states = states
    repair.before = dataclasses.replace(repair.before, robots=robots, handed=None)
    return repair._flights_meet([0, 1])


def test_a_replanned_robot_finishing_its_move_must_not_sweep_over_one_standing() -> None:
    now = 3.0
    assert "meets another standing" in _finishing((140.0, 100.0), now)
    assert "meets another standing" in _finishing((150.0, 100.0), now + 1.0)  # stands later
    assert _finishing((140.0, 120.0), now) == ""  # beside the sweep, edge to edge
    assert _finishing((140.0, 100.0), now + 2.0) == ""  # it gets there as the move ends
    assert _finishing((115.0, 100.0), now + 1.0) == ""  # a has passed by then (at 140)
    assert "does not know" in _finishing((115.0, 100.0), now + 1.0, known=False)


def test_a_replanned_robot_off_the_lattice_is_refused_before_its_standing_is_judged() -> None:
    from robomove.model import Robot
    from robomove.planners.base import RobotState

    repair = _repair_at_three()
    now = repair.problem.time
    z = Robot("z", (305.0, 300.0), (300.0, 300.0))  # 5 px off its node
    states = (*repair.states, RobotState(z, (305.0, 300.0), now, 20.0))
    repair.problem = dataclasses.replace(repair.problem, robots=states)
    repair.states, repair.n = states, len(states)
    _goals, here, _targets, held = _frame(repair)
    assert here[-1] < 0
    judged: list[int] = []
    standing = repair._standing_meets

    def watched(table: FootprintTable, i: int, v: int) -> set[int]:
        judged.append(v)
        return standing(table, i, v)

    repair._standing_meets = watched  # type: ignore[method-assign]
    assert repair._settle(repair.kept(), here, held) == "no repair: a robot off the lattice"
    assert -1 not in judged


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
