"""`AnyAnglePlanner`: a lattice planner's plan, then straight moves at any angle where clear.

The inner planner (prioritized, lacam or hybrid) answers the simulator's `Problem` on the
4-connected lattice. Its tracks are then improved robot by robot, in priority order, with
every other robot's track fixed (robomove.anyangle.shortcut): straight moves at full speed
under the per-axis speed rule replace runs of breakpoints, and the rest is taken earlier,
wherever that is clean against the standing world and every other robot's motion. A change
is kept only when it is clean and brings no milestone later, so completeness, infeasibility
proofs and priorities carry over from the inner planner and no arrival gets later. Passes
repeat while each brings the arrivals earlier by at least 1 % of their sum (at most four).
The work is counted, never timed: candidate motions checked against the other robots, at
most `_ROBOT_WORK` per robot and pass and `plan_work` (or `_EVENT_WORK` at an event) per
plan, so a scenario and a seed give the same plan on any machine; only the run's own time
limit (the planner's deadline) stops it earlier.

At an event the robots whose earlier improved track still holds keep it and only the others
are improved again (robomove.anyangle.reuse); the wrapper remembers the tracks it handed back
last for that.

Nothing before T1 (the latest `ready` of the problem) changes: before then a robot may still
be finishing a move the problem does not describe. Every piece handed back ends on a lattice
position and lasts at most `PIECE_STEPS` lattice steps (robomove.anyangle.pieces), and every
change is safe when an event stops each robot at the end of its piece
(robomove.anyangle.motions.MotionTable.stop_unsafe), so the replan at an event starts from a
clean configuration the lattice planner can take up.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from robomove.anyangle.clearance import StaticWorld
from robomove.anyangle.motions import MotionTable
from robomove.anyangle.reuse import keep_tracks
from robomove.anyangle.shortcut import Shortcutter
from robomove.lowerbound import VisibilityGraph
from robomove.model import Block, Point, Scenario, Wall
from robomove.planners.base import Planner, PlanResult, Problem
from robomove.progress import ProgressEvent, tell

FloatArray = npt.NDArray[np.float64]
Track = tuple[FloatArray, FloatArray]

__all__ = ["PIECE_STEPS", "AnyAnglePlanner", "improve_plan", "plan_work", "standing_world"]

# the most passes over the robots
_PASSES = 4
# a pass that brings the arrivals earlier by less than this part of their sum is the last
_MIN_GAIN = 0.01
# the work of one plan, in candidate motions checked against the other robots: at most
# `_ROBOT_WORK` for one robot in one pass; in all at most `_PLAN_WORK` for a first plan, less
# in proportion above `_CROWD` robots (each check costs more there and gains less), and
# `_EVENT_WORK` for a plan at an event (most robots keep their tracks there, see
# robomove.anyangle.reuse, and the replan of a live change must be quick)
_ROBOT_WORK = 400
_PLAN_WORK = 12000
_CROWD = 150
_EVENT_WORK = 300
# up to this many robots each one tries several ways round the obstacles
_FEW = 20
PIECE_STEPS = 2
"""The longest piece handed back, in lattice steps per axis (robomove.anyangle.pieces)."""


class AnyAnglePlanner:
    """Wraps a lattice planner; its name is the inner planner's. Scenarios with
    ``motion grid`` get the inner planner's answer unchanged.

    It remembers the tracks it handed back last: at the next plan the robots whose lattice
    plan does not need to change keep them (robomove.anyangle.reuse). A caller that answers a
    plan for it from a memory of earlier answers tells it with `observe`; `state_key` is what
    that memory must match besides the problem."""

    def __init__(self, inner: Planner, *, budget: float | None = None) -> None:
        """`budget`: the work each plan is improved with, as a multiple of the default count
        (`plan_work`, `_EVENT_WORK`; None: 1; 0: no improvement)."""
        self.inner = inner
        self.name = inner.name
        self.budget = budget
        self._before: dict[str, Track] = {}
        # the problem the remembered tracks answered (a later one of the same run can keep them)
        self._before_of: tuple[Scenario, float] | None = None
        # the walls and blocks that stood then
        self._before_world: tuple[frozenset[Wall], frozenset[Block]] = (frozenset(), frozenset())

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        """The inner planner's answer with its tracks improved (module docstring)."""
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        if problem.scenario.motion == "grid":
            return result
        if not result.tracks or result.status == "timeout":
            self.observe(problem, result)
            return result
        scale = 1.0 if self.budget is None else max(0.0, self.budget)
        tell(problem.progress, ProgressEvent("smoothing", problem.time, deadline=deadline))
        started, started_cpu = time.monotonic(), time.thread_time()
        sc = problem.scenario
        world = standing_world(sc, problem.walls, problem.blocks)
        before = self._before if self._follows(problem) else {}
        tracks, changed = keep_tracks(problem, result.tracks, before, world)
        work = _EVENT_WORK if before else plan_work(len(problem.robots))
        improved, stats = improve_plan(
            problem, tracks, deadline=deadline, work=int(scale * work), only=changed
        )
        # the figures cover the reuse rule too
        stats["anyangle_seconds"] = time.monotonic() - started
        stats["anyangle_cpu_seconds"] = time.thread_time() - started_cpu
        stats["anyangle_kept"] = len(tracks) - len(changed)
        result.tracks = improved
        result.stats.update(stats)
        self.observe(problem, result)
        # the layer below hears what the robots follow (robomove.planners.diagonal)
        handed_back = getattr(self.inner, "handed_back", None)
        if handed_back is not None:
            handed_back(problem, improved)
        return result

    def observe(self, problem: Problem, result: PlanResult) -> None:
        """Remember `result` as the plan handed back for `problem` (a plan cut by the time
        limit ends the run, so nothing is remembered of it)."""
        if problem.scenario.motion != "grid" and result.status != "timeout":
            self._before = dict(result.tracks)
            self._before_of = (problem.scenario, problem.time)
            self._before_world = (frozenset(problem.walls), frozenset(problem.blocks))

    def _follows(self, problem: Problem) -> bool:
        """Whether `problem` comes later in the run whose plan is remembered (a planner used
        for another run, or again from the start, remembers nothing) in a world that did not
        open up since: when a wall or block is gone, the tracks planned round it are no longer
        worth keeping, and every robot is improved again."""
        if self._before_of is None:
            return False
        scenario, at = self._before_of
        walls, blocks = self._before_world
        standing = walls <= set(problem.walls) and blocks <= set(problem.blocks)
        return problem.scenario is scenario and problem.time > at and standing

    def state_key(self) -> str:
        """A digest of what the next plan depends on besides its problem and the random
        generator: the tracks handed back last."""
        h = hashlib.sha256()
        if self._before_of is not None:
            h.update(repr(self._before_of[1]).encode())
            for obstacles in self._before_world:
                h.update(repr(sorted(repr(o) for o in obstacles)).encode())
        for name in sorted(self._before):
            t, xy = self._before[name]
            h.update(name.encode())
            h.update(np.ascontiguousarray(t, dtype=np.float64).tobytes())
            h.update(np.ascontiguousarray(xy, dtype=np.float64).tobytes())
        return h.hexdigest()


def plan_work(robots: int) -> int:
    """The work count of a first plan of `robots` robots (module constants).

    >>> plan_work(40), plan_work(150), plan_work(300)
    (12000, 12000, 6000)
    """
    return _PLAN_WORK if robots <= _CROWD else _PLAN_WORK * _CROWD // robots


def improve_plan(
    problem: Problem,
    tracks: dict[str, tuple[FloatArray, FloatArray]],
    *,
    deadline: float,
    passes: int = _PASSES,
    work: int = _PLAN_WORK,
    only: set[str] | None = None,
) -> tuple[dict[str, tuple[FloatArray, FloatArray]], dict[str, float | int | str]]:
    """`tracks` (a plan for `problem`) with straight moves and earlier times where clean.

    Robots missing from `tracks` stand still at their positions and are obstacles too; with
    `only`, just those robots are improved (the others are obstacles). The work is counted in
    candidate motions checked against the others: at most `work` in all and `_ROBOT_WORK` for
    one robot in one pass; `deadline` (the run's time limit) stops it too. Returns the new
    tracks and figures: ``anyangle_seconds`` (and ``anyangle_cpu_seconds``, this thread's),
    ``anyangle_passes``, ``anyangle_work`` (the
    candidate motions checked) and ``anyangle_gain`` (seconds of arrival time saved, summed
    over robots).
    """
    started, started_cpu = time.monotonic(), time.thread_time()
    sc = problem.scenario
    names = [st.robot.name for st in problem.robots]
    current: list[tuple[FloatArray, FloatArray]] = []
    for st in problem.robots:
        if st.robot.name in tracks:
            t, xy = tracks[st.robot.name]
            current.append((np.asarray(t, dtype=np.float64), np.asarray(xy, dtype=np.float64)))
        else:
            current.append((np.array([st.ready]), np.array([st.position], dtype=np.float64)))
    world = standing_world(sc, problem.walls, problem.blocks)
    table = MotionTable(current, sc.robot_size)
    graph = _graph(sc, problem.walls, problem.blocks)
    # ways round through the free space cost most; in a crowd they mostly meet someone
    few = len(problem.robots) <= _FEW
    cutter = Shortcutter(
        world,
        table,
        graph=graph,
        pitch=sc.grid,
        piece_steps=PIECE_STEPS,
        window=40 if few else 16 if len(problem.robots) > 150 else 24,
        tries=6 if few else 2 if len(problem.robots) > 150 else 3,
        routes=3 if few else 0 if len(problem.robots) > 100 else 1,
        vias=4 if few else 0,
        delays=(0.0, 1.0, 2.0, 4.0),
    )
    t1 = max([problem.time, *(st.ready for st in problem.robots)])
    before = _arrival_sum(current)
    done = 0
    left = work
    for _ in range(passes):
        gained = 0.0
        for i, st in enumerate(problem.robots):
            if left <= 0 or time.monotonic() >= deadline:
                break
            name = st.robot.name
            if name not in tracks or (only is not None and name not in only):
                continue
            t, xy = current[i]
            old_end = _arrival(t, xy)
            share = min(_ROBOT_WORK, left)
            nt, nxy = cutter.improve(
                i,
                t,
                xy,
                speed=st.speed,
                t_from=t1,
                deadline=deadline,
                work=share,
                step_time=sc.grid / st.speed,
            )
            left -= share - cutter.work_left
            gained += old_end - _arrival(nt, nxy)
            current[i] = (nt, nxy)
            table.replace(i, nt, nxy)
        done += 1
        if gained <= _MIN_GAIN * before or left <= 0 or time.monotonic() >= deadline:
            break
    out = {name: current[i] for i, name in enumerate(names) if name in tracks}
    stats: dict[str, float | int | str] = {
        "anyangle_seconds": time.monotonic() - started,
        "anyangle_cpu_seconds": time.thread_time() - started_cpu,
        "anyangle_passes": done,
        "anyangle_work": work - left,
        "anyangle_gain": before - _arrival_sum(current),
    }
    return out, stats


@lru_cache(maxsize=8)
def _world_cached(
    polygon: tuple[Point, ...], walls: tuple[Wall, ...], blocks: tuple[Block, ...], size: float
) -> StaticWorld:
    return StaticWorld(polygon, walls, blocks, size)


def standing_world(
    scenario: Scenario, walls: Sequence[Wall], blocks: Sequence[Block]
) -> StaticWorld:
    """The standing world of a problem, cached per world with the moves judged in it."""
    return _world_cached(
        tuple(scenario.workspace), tuple(walls), tuple(blocks), scenario.robot_size
    )


@lru_cache(maxsize=8)
def _graph_cached(
    polygon: tuple[Point, ...], walls: tuple[Wall, ...], blocks: tuple[Block, ...], size: float
) -> VisibilityGraph | None:
    graph = VisibilityGraph(polygon, walls, blocks, size)
    return None if graph.too_big else graph


def _graph(
    scenario: Scenario, walls: Sequence[Wall], blocks: Sequence[Block]
) -> VisibilityGraph | None:
    """The visibility graph of the standing world (None when too big), cached per world."""
    return _graph_cached(
        tuple(scenario.workspace), tuple(walls), tuple(blocks), scenario.robot_size
    )


def _arrival(times: FloatArray, xy: FloatArray) -> float:
    """When the track reaches its final point to stay."""
    away = np.flatnonzero(np.any(xy != xy[-1], axis=1))
    return float(times[int(away[-1]) + 1]) if len(away) else float(times[0])


def _arrival_sum(tracks: list[tuple[FloatArray, FloatArray]]) -> float:
    return math.fsum(_arrival(t, xy) for t, xy in tracks)
