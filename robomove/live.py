"""Changing a scenario while it plays: the changes, the replanning and the recording.

A live change is an ``at T`` event (robomove.model.Event) like those a file may hold: add a
robot, remove a robot, add a wall or a block, remove a wall or a block. `LiveSession` keeps
the scenario's text and the event lines added so far. A change at playback time ``t`` is
made at ``T = event_time(t)`` (rounded to `TIME_STEP`, so that the recorded text parses back
to the very time that was applied): its line is appended to the text, the whole text is
parsed and checked as ``robomove check`` would (a refused change gets check's message and
leaves the session as it was), and the scenario is run again from time 0 through
robomove.run.execute with the same planner, seed and limits. The planners are deterministic
for a given problem, seed and memory of the plan before (the any-angle wrapper keeps the
improved tracks of the robots a change does not touch, by a rule that reads only the plans,
robomove.anyangle.reuse), so the new run agrees with the old one before T (`same_before`
tests it on every replan and the session reports it). The new run is
replayed exactly by ``robomove run`` on the recorded text (`LiveSession.record_text`).

The replanning runs in a background thread (`Replan`); the caller keeps showing the old run
and calls `LiveSession.poll` until the new one is ready. Changes asked for meanwhile wait in
order and are run one after the other. Nothing here prints, reads keys or draws.
"""

from __future__ import annotations

import math
import re
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robomove import geometry
from robomove.errors import RobomoveError
from robomove.fmt import format_event, format_number, format_text
from robomove.model import (
    Action,
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Event,
    Point,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
)
from robomove.planners.base import Planner, PlanResult, Problem
from robomove.progress import ProgressSink
from robomove.run import Run
from robomove.trajectory import Trajectory

TIME_STEP = 0.01
"""Live changes happen at playback times rounded to this many seconds."""

SAME_TOL = 1e-6
"""Positions closer than this are the same place when two runs are compared."""

RECORD_NOTE = "# changes made while the scenario played (robomove play)"

_NUMBERED = re.compile(r"[0-9]+")


def event_time(t: float) -> float:
    """`t` rounded to `TIME_STEP` (0.01 s), never negative; its canonical text parses back to
    the same float.

    >>> event_time(6.004), event_time(-0.2), event_time(2.346)
    (6.0, 0.0, 2.35)
    """
    return float(format_number(round(max(0.0, t), 2)))


# --------------------------------------------------------------------------- the options


@dataclass(frozen=True)
class RunOptions:
    """How every run of a session is made (the options of ``robomove run``)."""

    planner: str | None = None
    refine: float | None = None
    seed: int = 0
    time_limit: float = 60.0
    horizon: float | None = None

    def command_options(self) -> list[str]:
        """The ``robomove run`` options that differ from its defaults, as words.

        >>> RunOptions(planner="paper", seed=3).command_options()
        ['--planner', 'paper', '--seed', '3']
        """
        out: list[str] = []
        if self.planner is not None:
            out += ["--planner", self.planner]
        if self.refine is not None:
            out += ["--refine", f"{self.refine:g}"]
        if self.seed != 0:
            out += ["--seed", str(self.seed)]
        if self.time_limit != 60.0:
            out += ["--time-limit", f"{self.time_limit:g}"]
        if self.horizon is not None:
            out += ["--horizon", f"{self.horizon:g}"]
        return out


REUSABLE_PLANNERS = frozenset({"prioritized", "lacam", "hybrid"})
"""Planners whose answer depends only on the problem, the random generator's state and what
they report of their own memory (`state_key`: the any-angle wrapper's tracks handed back
last, robomove.anyangle.reuse). The paper's method remembers each robot's virtual path from
plan to plan without saying so, so it is not one."""


@dataclass(frozen=True)
class _Answer:
    """A plan made once: what the random generator was after it, the answer, the horizon it
    was made for and the latest time in it."""

    rng_after: object
    result: PlanResult
    horizon: float
    latest: float
    # what the planner's layers that remember their answers held after it (`_layers`)
    memos: tuple[object, ...] = ()


def _layers(planner: object) -> list[object]:
    """The planner and the planners it wraps (its `inner`, theirs, ...), outermost first."""
    out: list[object] = []
    while planner is not None:
        out.append(planner)
        planner = getattr(planner, "inner", None)
    return out


def _problem_key(problem: Problem, rng: np.random.Generator) -> tuple[object, ...]:
    """What a stateless planner's answer can depend on, besides the deadline and horizon: the
    time, the robots' states, the walls and blocks standing, the workspace and its settings,
    and the random generator's state."""
    sc = problem.scenario
    settings = (sc.workspace, sc.robot_size, sc.grid, sc.speed)
    return (
        problem.time,
        problem.robots,
        problem.walls,
        problem.blocks,
        settings,
        repr(rng.bit_generator.state),
    )


def _latest(result: PlanResult) -> float:
    ends = [float(times[-1]) for times, _xy in result.tracks.values() if len(times)]
    return max(ends, default=-math.inf)


class PlanMemory:
    """The plans of the latest run of a session, to answer the same problems again.

    A rerun after a change at T meets, before T, exactly the problems the run before it met
    (the same events, the same robots, the same random generator), so their answers are
    taken from here instead of being planned again (`ReusingPlanner`). An answer is kept only
    when the plan ended by itself: solved or not, but not stopped by the time limit nor by
    its refinement's time budget; it is reused for the same problem when it ends before both
    runs' horizons (the default horizon grows with the events).
    """

    def __init__(self) -> None:
        self.answers: dict[tuple[object, ...], _Answer] = {}
        self.reused = 0
        self.planned = 0

    @staticmethod
    def keeps(result: PlanResult) -> bool:
        return result.status != "timeout" and result.stats.get("refine_stop") != "deadline"


class ReusingPlanner:
    """A planner that answers from `memory` the problems it has answered before and records
    every answer into `record` (the memory of the run being made)."""

    def __init__(self, inner: Planner, memory: PlanMemory, record: PlanMemory) -> None:
        self.inner = inner
        self.name = inner.name
        self.memory = memory
        self.record = record

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        # the layers that remember their last answer (the any-angle wrapper, the diagonal
        # attempt) say what of it the next answer depends on (`state_key`), and hear of an
        # answer taken from the memory (`observe`, or `recall` of what `memo` gave)
        layers = _layers(self.inner)
        states = tuple(x.state_key() for x in layers if hasattr(x, "state_key"))
        key = (*_problem_key(problem, rng), states)
        known = self.memory.answers.get(key)
        if known is not None and (
            known.horizon == problem.horizon
            or known.latest < min(known.horizon, problem.horizon) - 1e-9
        ):
            rng.bit_generator.state = known.rng_after  # type: ignore[assignment]
            self.record.answers[key] = known
            self.record.reused += 1
            memos = iter(known.memos)
            for layer in layers:
                if hasattr(layer, "observe"):
                    layer.observe(problem, known.result)
                if hasattr(layer, "memo"):
                    memo = next(memos, None)
                    if hasattr(layer, "recall"):
                        layer.recall(problem, memo)
            return known.result
        result = self.inner.plan(problem, deadline=deadline, rng=rng)
        self.record.planned += 1
        if PlanMemory.keeps(result):
            after = rng.bit_generator.state
            memos_after = tuple(x.memo() for x in layers if hasattr(x, "memo"))
            self.record.answers[key] = _Answer(
                after, result, problem.horizon, _latest(result), memos_after
            )
        return result


def execute(
    scenario: Scenario,
    source: str,
    options: RunOptions,
    memory: PlanMemory | None = None,
    progress: ProgressSink | None = None,
) -> tuple[Run, PlanMemory]:
    """One run of `scenario` through robomove.run with `options`, and the memory of its
    plans. With `memory` (the plans of an earlier run), the plans it holds are reused when
    the planner is one of `REUSABLE_PLANNERS`; `progress` hears of the run's progress
    (robomove.progress)."""
    from robomove.run import execute as run_execute

    record = PlanMemory()
    name = options.planner or scenario.planner

    def wrap(planner: Planner) -> Planner:
        return ReusingPlanner(planner, memory or PlanMemory(), record)

    run = run_execute(
        scenario,
        source=source,
        planner=options.planner,
        refine=options.refine,
        seed=options.seed,
        time_limit=options.time_limit,
        horizon=options.horizon,
        wrap=wrap if name in REUSABLE_PLANNERS else None,
        progress=progress,
    )
    if name not in REUSABLE_PLANNERS:
        record.planned = run.results.replans or 0
    return run, record


# --------------------------------------------------------------------------- the changes


def add_robot(scenario: Scenario, start: Point, goal: Point) -> AddRobot:
    """An ``add robot`` with the next free name (see `next_robot_name`), priority 0."""
    return AddRobot(Robot(next_robot_name(scenario), start, goal))


def next_robot_name(scenario: Scenario) -> str:
    """The smallest number above every numbered robot's name that no robot has.

    >>> from robomove.model import Robot, Scenario
    >>> next_robot_name(Scenario(((0, 0), (9, 0), (9, 9)), robots=(Robot("4", (0, 0), (0, 0)),)))
    '5'
    """
    names = {r.name for r in scenario.all_robots()}
    numbers = [int(n) for n in names if _NUMBERED.fullmatch(n)]
    k = max(numbers, default=-1) + 1
    while str(k) in names:
        k += 1  # pragma: no cover - only when a name is both numbered and not
    return str(k)


def obstacle_names(scenario: Scenario) -> dict[str, str]:
    """Every named wall and block, declared or added, to its keyword ("wall" or "block")."""
    out: dict[str, str] = {w.name: "wall" for w in scenario.walls if w.name is not None}
    out.update({b.name: "block" for b in scenario.blocks if b.name is not None})
    for e in scenario.events:
        a = e.action
        if isinstance(a, AddWall) and a.wall.name is not None:
            out.setdefault(a.wall.name, "wall")
        elif isinstance(a, AddBlock) and a.block.name is not None:
            out.setdefault(a.block.name, "block")
    return out


def next_obstacle_name(scenario: Scenario, prefix: str) -> str:
    """`prefix` followed by the smallest number from 1 that no wall or block is named."""
    used = obstacle_names(scenario)
    k = 1
    while f"{prefix}{k}" in used:
        k += 1
    return f"{prefix}{k}"


def add_wall(scenario: Scenario, a: Point, b: Point) -> AddWall:
    """An ``add wall`` from `a` to `b`, named ``w1``, ``w2``, ... (the first free)."""
    return AddWall(Wall(next_obstacle_name(scenario, "w"), (a, b)))


def add_block(scenario: Scenario, a: Point, b: Point) -> AddBlock:
    """An ``add block`` with opposite corners `a` and `b`, named ``b1``, ``b2``, ...

    >>> from robomove.model import Scenario
    >>> add_block(Scenario(((0, 0), (9, 0), (9, 9))), (60, 40), (20, 80)).block.bounds
    (20, 40, 60, 80)
    """
    corner = (min(a[0], b[0]), min(a[1], b[1]))
    size = (abs(a[0] - b[0]), abs(a[1] - b[1]))
    return AddBlock(Block(next_obstacle_name(scenario, "b"), corner, size))


def remove_obstacle(scenario: Scenario, name: str) -> RemoveObstacle:
    """A ``remove wall NAME`` or ``remove block NAME``, as the name is (walls when unknown)."""
    keyword = obstacle_names(scenario).get(name, "wall")
    return RemoveObstacle(name, "block" if keyword == "block" else "wall")


def parse_points(text: str) -> list[Point]:
    """The points of a typed ``x,y x,y`` (brackets and extra spaces allowed).

    >>> parse_points("(40,60) 100, 20")
    [(40.0, 60.0), (100.0, 20.0)]
    >>> parse_points("4,x")
    Traceback (most recent call last):
    ...
    robomove.errors.RobomoveError: type points as x,y x,y (numbers), not '4,x'
    """
    numbers = text.replace("(", " ").replace(")", " ").replace(",", " ").split()
    try:
        values = [float(v) for v in numbers]
    except ValueError:
        raise RobomoveError(f"type points as x,y x,y (numbers), not {text!r}") from None
    if len(values) % 2 or not values or not all(math.isfinite(v) for v in values):
        raise RobomoveError(f"type points as x,y x,y (numbers), not {text!r}")
    return [(values[i], values[i + 1]) for i in range(0, len(values), 2)]


# --------------------------------------------------------------------------- the cursor


@dataclass
class Cursor:
    """A point on the workspace's lattice picked with the arrow keys.

    It moves by `step` (the scenario's grid) and stays inside `bounds` (x0, y0, x1, y1).

    >>> c = Cursor((0.0, 0.0, 100.0, 60.0), 20.0)
    >>> c.point
    (40.0, 20.0)
    >>> c.move(5, -5); c.point
    (100.0, 0.0)
    """

    bounds: tuple[float, float, float, float]
    step: float
    x: float = math.nan
    y: float = math.nan

    def __post_init__(self) -> None:
        if math.isnan(self.x) or math.isnan(self.y):
            x0, y0, x1, y1 = self.bounds
            self.x = x0 + (x1 - x0) // 2 // self.step * self.step
            self.y = y0 + (y1 - y0) // 2 // self.step * self.step

    @classmethod
    def of(cls, scenario: Scenario) -> Cursor:
        """A cursor in the middle of `scenario`'s workspace, moving by its grid."""
        return cls(scenario.bounds(), scenario.grid)

    @property
    def point(self) -> Point:
        return (self.x, self.y)

    def move(self, dx: int, dy: int) -> None:
        """Move `dx` steps right and `dy` steps down (negative: left, up), within bounds."""
        x0, y0, x1, y1 = self.bounds
        self.x = min(max(self.x + dx * self.step, x0), x1)
        self.y = min(max(self.y + dy * self.step, y0), y1)


# --------------------------------------------------------------------------- the world at T


def robots_at(run: Run, t: float) -> dict[str, Point]:
    """Where each robot in the workspace is at time `t`."""
    out: dict[str, Point] = {}
    for name, track in run.trajectory.tracks.items():
        p = track.position(t)
        if p is not None:
            out[name] = p
    return out


def robot_under(run: Run, point: Point, t: float) -> str | None:
    """The robot whose square covers `point` at time `t` (the first in the robot order)."""
    size = run.scenario.robot_size
    for name, (x, y) in robots_at(run, t).items():
        if x <= point[0] <= x + size and y <= point[1] <= y + size:
            return name
    return None


def standing_obstacles(run: Run, t: float) -> tuple[list[Wall], list[Block]]:
    """The walls and blocks standing at time `t` in `run` (as its trajectory records them:
    a declared one never removed has no entry there)."""
    from robomove.simulate import obstacle_key

    sc = run.scenario
    spans = run.trajectory.obstacles

    def up(key: str) -> bool:
        return key not in spans or any(a <= t and (b is None or t < b) for a, b in spans[key])

    walls = [w for w in sc.walls if w.name is None or up(w.name)]
    blocks = [b for b in sc.blocks if b.name is None or up(b.name)]
    for i, e in enumerate(sc.events):
        a = e.action
        if isinstance(a, AddWall | AddBlock):
            key = obstacle_key(sc, i)
            if key in spans and up(key):
                if isinstance(a, AddWall):
                    walls.append(a.wall)
                else:
                    blocks.append(a.block)
    return walls, blocks


def free_squares(run: Run, t: float) -> list[Point]:
    """Lattice points where a robot's square fits at time `t`: inside the workspace, clear of
    the walls and blocks standing and of every robot's square, start and goal."""
    sc = run.scenario
    size, step = sc.robot_size, sc.grid
    x0, y0, x1, y1 = sc.bounds()
    xs = np.arange(x0, x1 - size + 1e-9, step)
    ys = np.arange(y0, y1 - size + 1e-9, step)
    if not len(xs) or not len(ys):
        return []
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    ok = geometry.squares_in_polygon(pts, size, sc.workspace)
    walls, blocks = standing_obstacles(run, t)
    segs = [(a[0], a[1], b[0], b[1]) for w in walls for a, b in w.segments()]
    if segs:
        ok &= ~geometry.squares_meet_segments(pts, size, np.asarray(segs, dtype=np.float64))
    if blocks:
        rects = np.asarray([b.bounds for b in blocks], dtype=np.float64)
        ok &= ~geometry.squares_meet_rects(pts, size, rects)
    taken = list(robots_at(run, t).values())
    for r in sc.all_robots():
        taken += [r.start, r.goal]
    if taken:
        q = np.asarray(taken, dtype=np.float64)
        for k in range(0, len(q), 256):
            part = q[k : k + 256]
            dx = np.abs(pts[:, None, 0] - part[None, :, 0])
            dy = np.abs(pts[:, None, 1] - part[None, :, 1])
            ok &= ~np.any((dx < size) & (dy < size), axis=1)
    return [(float(x), float(y)) for x, y in pts[ok]]


def random_pair(run: Run, t: float, rng: np.random.Generator) -> tuple[Point, Point] | None:
    """A start and a goal drawn from `free_squares` at `t` (two different ones), or None."""
    free = free_squares(run, t)
    if len(free) < 2:
        return None
    i, j = rng.choice(len(free), size=2, replace=False).tolist()
    return free[i], free[j]


# --------------------------------------------------------------------------- comparing runs


def same_before(old: Trajectory, new: Trajectory, t: float, *, tol: float = SAME_TOL) -> bool:
    """Whether every robot moves the same in `old` and `new` before time `t`: the same robots
    have entered, each at the same time, none has left in one and not the other, and each is
    at the same place at every breakpoint of either track before `t` and just before `t`
    (tracks are linear between breakpoints).

    >>> from robomove.trajectory import Track, Trajectory
    >>> a = Trajectory({"r": Track("r", [0, 4], [(0, 0), (40, 0)])}, {}, 4)
    >>> b = Trajectory({"r": Track("r", [0, 2, 3], [(0, 0), (20, 0), (20, 20)])}, {}, 3)
    >>> same_before(a, b, 2.0), same_before(a, b, 2.5)
    (True, False)
    """
    names = {n for n, tr in old.tracks.items() if tr.entered is not None and tr.entered < t}
    names |= {n for n, tr in new.tracks.items() if tr.entered is not None and tr.entered < t}
    just_before = math.nextafter(t, -math.inf)
    for name in names:
        a, b = old.tracks.get(name), new.tracks.get(name)
        if a is None or b is None or a.entered != b.entered:
            return False
        left_a = a.left is not None and a.left < t
        left_b = b.left is not None and b.left < t
        if left_a != left_b or (left_a and a.left != b.left):
            return False
        stop = min(t, a.left) if left_a and a.left is not None else t
        times = np.concatenate([a.times[a.times < stop], b.times[b.times < stop]])
        times = np.append(times, min(just_before, math.nextafter(stop, -math.inf)))
        times = times[times >= a.times[0]]
        for axis in (0, 1):
            pa = np.interp(times, a.times, a.xy[:, axis])
            pb = np.interp(times, b.times, b.xy[:, axis])
            if np.any(np.abs(pa - pb) > tol):
                return False
    return True


Arrival = tuple[str, float | None, float | None, str]
"""(robot, arrival before, arrival now, status now: robomove.results.RobotStatus)."""


def arrival_changes(old: Run, new: Run) -> list[Arrival]:
    """Each robot that is new or whose arrival time changed, in the new run's robot order:
    (robot, arrival before, arrival now, its status now)."""
    before = {r.name: r.arrived for r in old.results.robots}
    out: list[Arrival] = []
    for r in new.results.robots:
        if r.name in before:
            was = before[r.name]
            if was is None and r.arrived is None:
                continue
            if was is not None and r.arrived is not None and abs(was - r.arrived) <= 1e-6:
                continue
            out.append((r.name, was, r.arrived, r.status))
        else:
            out.append((r.name, None, r.arrived, r.status))
    return out


# --------------------------------------------------------------------------- replanning


@dataclass(frozen=True)
class Change:
    """One live change: its event, the event line of the recorded text and when it was asked
    for (a time.perf_counter() value)."""

    event: Event
    line: str
    asked_at: float = field(default_factory=time.perf_counter, compare=False)


def with_event(scenario: Scenario, event: Event) -> Scenario:
    """`scenario` with `event` after every event at its time or before: where the parser puts
    an event line appended at the end of the file (events in time order, file order within a
    time).

    >>> from robomove.model import RemoveRobot, Robot, Scenario
    >>> sc = Scenario(((0, 0), (9, 0), (9, 9)), events=(Event(1, RemoveRobot("a")),
    ...     Event(3, RemoveRobot("b"))))
    >>> [e.time for e in with_event(sc, Event(1, RemoveRobot("c"))).events]
    [1, 1, 3]
    """
    from dataclasses import replace

    k = sum(1 for e in scenario.events if e.time <= event.time)
    return replace(scenario, events=(*scenario.events[:k], event, *scenario.events[k:]))


def problems(scenario: Scenario) -> list[str]:
    """What ``robomove check`` says is wrong with `scenario` (its messages and hints)."""
    from robomove.validate import check

    return [_said(d.message, d.hint) for d in check(scenario)]


@dataclass
class Replan:
    """A change being checked and run in a background thread.

    The change's event is added to `scenario` (`with_event`) and the result checked as
    ``robomove check`` would; a scenario with problems is `refused` with check's messages.
    Otherwise it is run from time 0 (`execute`, reusing the plans in `memory`) and compared
    with the `before` trajectory up to the change's time (`same_before`).

    `start()` begins; `done` tells whether it ended. Then either `run` holds the new run, or
    `refused` the reason (check's messages, or the planner's error). `wall_seconds` and
    `cpu_seconds` (the thread's own CPU time) cover check, simulation, checker and the
    comparison; the planner's share is the new run's `plan_seconds`.
    """

    change: Change
    scenario: Scenario
    before: Trajectory
    options: RunOptions
    memory: PlanMemory | None = None
    record: PlanMemory | None = None
    run: Run | None = None
    same: bool = True
    refused: str | None = None
    wall_seconds: float = 0.0
    cpu_seconds: float = 0.0
    _thread: threading.Thread | None = field(default=None, repr=False)
    _finished: threading.Event = field(default_factory=threading.Event, repr=False)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._work, name="robomove-replan", daemon=True)
        self._thread.start()

    def work(self) -> None:
        """Do the whole replan in the calling thread (what `start` runs in the background)."""
        self._work()

    @property
    def done(self) -> bool:
        return self._finished.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the replan ends (at most `timeout` seconds); whether it did."""
        return self._finished.wait(timeout)

    def _work(self) -> None:
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            scenario = with_event(self.scenario, self.change.event)
            found = problems(scenario)
            if found:
                self.refused = "; ".join(found)
                return
            self.run, self.record = execute(scenario, scenario.source, self.options, self.memory)
            self.same = same_before(self.before, self.run.trajectory, self.change.event.time)
        except RobomoveError as exc:
            self.refused = str(exc)
        except Exception as exc:  # a planner's own failure must not end the playback
            self.refused = f"the replan failed: {type(exc).__name__}: {exc}"
        finally:
            self.wall_seconds = time.perf_counter() - t0
            self.cpu_seconds = time.thread_time() - c0
            self._finished.set()


def _said(message: str, hint: str | None) -> str:
    return f"{message} (hint: {hint})" if hint else message


@dataclass(frozen=True)
class Applied:
    """What the last accepted change did: the change, its figures (the replan's seconds, the
    planner's, how many plans were reused from the run before and how many made), whether
    the plan before its time stayed the same, and the arrivals that changed."""

    change: Change
    wall_seconds: float
    cpu_seconds: float
    plan_seconds: float | None
    same_before: bool
    arrivals: tuple[Arrival, ...]
    plans_reused: int = 0
    plans_made: int = 0


class LiveSession:
    """A scenario's text, the changes made to it while it plays, and the current run.

    `run` is the run being shown. `propose(action, t)` asks for a change at playback time
    `t`; it is checked and run by a `Replan` in the background (started at once, or after the
    changes asked for before it). `poll()` takes in a finished replan: it returns the new
    `Run` when there is one (and sets `applied`), else None; a refused change sets `refused`
    and changes nothing. `record_text()` is the scenario with the accepted changes. With
    `background` False a replan runs in the calling thread; with `reuse` False every replan
    plans from 0 (no `PlanMemory`). `progress` hears of the first run's progress
    (robomove.progress).
    """

    def __init__(
        self,
        text: str,
        source: str,
        *,
        options: RunOptions | None = None,
        run: Run | None = None,
        background: bool = True,
        reuse: bool = True,
        progress: ProgressSink | None = None,
    ) -> None:
        from robomove.run import parse_text

        self.base_text = text
        self.source = source
        self.options = options or RunOptions()
        self.background = background
        self.reuse = reuse
        self.memory = PlanMemory()
        if run is None:
            first = parse_text(text, source)
            run, self.memory = execute(first, source, self.options, progress=progress)
        self.run: Run = run
        self.changes: list[Change] = []
        self.pending: Replan | None = None
        self.queued: list[Change] = []
        self.applied: Applied | None = None
        self.refused: str | None = None
        self.rng = np.random.default_rng(self.options.seed)

    @property
    def scenario(self) -> Scenario:
        return self.run.scenario

    @property
    def busy(self) -> bool:
        """Whether a change is being replanned or waits to be."""
        return self.pending is not None or bool(self.queued)

    # ----- asking for changes

    def propose(self, action: Action, t: float) -> Change:
        """Ask for `action` at playback time `t` (made at `event_time(t)`)."""
        event = Event(event_time(t), action)
        change = Change(event, format_event(event))
        self.refused = None
        self.queued.append(change)
        self._next()
        return change

    def add_robot(self, start: Point, goal: Point, t: float) -> Change:
        return self.propose(add_robot(self._latest(), start, goal), t)

    def add_random_robot(self, t: float) -> Change | None:
        """Add a robot between a random free start and goal at `t` (None: no room)."""
        pair = random_pair(self.run, t, self.rng)
        if pair is None:
            self.refused = "there is no free place for another robot"
            return None
        return self.add_robot(pair[0], pair[1], t)

    def remove_robot(self, name: str, t: float) -> Change:
        return self.propose(RemoveRobot(name), t)

    def add_wall(self, a: Point, b: Point, t: float) -> Change:
        return self.propose(add_wall(self._latest(), a, b), t)

    def add_block(self, a: Point, b: Point, t: float) -> Change:
        return self.propose(add_block(self._latest(), a, b), t)

    def remove_obstacle(self, name: str, t: float) -> Change:
        return self.propose(remove_obstacle(self._latest(), name), t)

    def _latest(self) -> Scenario:
        """The scenario the next change builds on: the current one with the waiting adds, so
        that names given meanwhile stay different."""
        sc = self.run.scenario
        waiting = [c.event for c in ([self.pending.change] if self.pending else []) + self.queued]
        if not waiting:
            return sc
        from dataclasses import replace

        return replace(sc, events=sc.events + tuple(waiting))

    # ----- replanning

    def _next(self) -> None:
        if self.pending is not None or not self.queued:
            return
        change = self.queued.pop(0)
        memory = self.memory if self.reuse else None
        self.pending = Replan(change, self.run.scenario, self.run.trajectory, self.options, memory)
        if self.background:
            self.pending.start()
        else:
            self.pending.work()

    def poll(self) -> Run | None:
        """Take in the replan that finished, if any; the new run, or None."""
        job = self.pending
        if job is None or not job.done:
            return None
        self.pending = None
        new = job.run
        if new is None:
            self.refused = f"refused {job.change.line}: {job.refused}"
            self._next()
            return None
        old = self.run
        self.applied = Applied(
            change=job.change,
            wall_seconds=job.wall_seconds,
            cpu_seconds=job.cpu_seconds,
            plan_seconds=new.results.plan_seconds,
            same_before=job.same,
            arrivals=tuple(arrival_changes(old, new)),
            plans_reused=0 if job.record is None else job.record.reused,
            plans_made=0 if job.record is None else job.record.planned,
        )
        self.changes.append(job.change)
        self.run = new
        if job.record is not None:
            self.memory = job.record
        self._next()
        return new

    def wait(self, timeout: float | None = None) -> Run | None:
        """Wait for every change asked for so far; the last new run (None: none accepted)."""
        last: Run | None = None
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.pending is not None:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not self.pending.wait(left):
                break
            last = self.poll() or last
        return last

    # ----- the recording

    def text_with(self, changes: Sequence[Change]) -> str:
        """The scenario's text with the lines of `changes`, formatted canonically (comments
        kept, robomove.fmt.format_text)."""

        text = self.base_text.rstrip("\n")
        if changes:
            # a recording played again gets its new lines under the same comment
            head = [] if RECORD_NOTE in self.base_text else ["", RECORD_NOTE]
            opts = self.options.command_options()
            replay = f"# replay with: robomove run FILE {' '.join(opts)}"
            if opts and replay not in self.base_text:
                head.append(replay)
            text += "\n" + "\n".join(head + [c.line for c in changes])
        return format_text(text + "\n", file=self.source)

    def record_text(self) -> str:
        """The scenario with every accepted change as an ``at T`` line."""
        return self.text_with(self.changes)

    def save(self, path: str) -> None:
        """Write `record_text()` to `path` atomically (robomove.fileio), once it is known to
        read back as the scenario being played."""
        from robomove.fileio import atomic_write_text
        from robomove.run import parse_text

        text = self.record_text()
        if parse_text(text, path) != self.run.scenario:
            raise RobomoveError(f"{path}: the recording does not read back as the scenario played")
        atomic_write_text(path, text)


__all__ = [
    "TIME_STEP",
    "Applied",
    "Arrival",
    "Change",
    "Cursor",
    "LiveSession",
    "Replan",
    "RunOptions",
    "add_block",
    "add_robot",
    "add_wall",
    "arrival_changes",
    "event_time",
    "free_squares",
    "next_obstacle_name",
    "next_robot_name",
    "parse_points",
    "random_pair",
    "remove_obstacle",
    "robot_under",
    "same_before",
]
