"""The run loop every planner shares: the clock, the events, replanning and the Trajectory.

`simulate` owns simulated time. At time 0 and whenever the world changes (an event takes
effect, a deferred robot enters, a deferred wall or block is raised) it builds a
`robomove.planners.base.Problem` snapshot and asks the planner for every present robot's
motion from then on, then splices the answer into the Trajectory. The semantics are written
down in docs/simulation.md; in short:

- a robot in the middle of a move finishes it: its state is the end of the linear piece it is
  on (``ready`` is the event time when it is at rest or exactly at a breakpoint);
- ``remove robot`` cuts its track at the event time;
- ``add robot`` enters at the first moment its start square is clear of every present robot,
  including the rest of their in-progress moves;
- ``add wall`` / ``add block`` is raised at the first moment no present robot overlaps it, now
  or during the rest of its in-progress move; ``remove`` takes effect at once;
- the run ends when nothing can change any more (every track has ended and no event or
  deferred entry/raise is due), at the horizon, or when the computing time limit runs out.
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from robomove import geometry
from robomove.model import (
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Point,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
)
from robomove.planners.base import Planner, PlanResult, Problem, RobotState, Status
from robomove.progress import ProgressSink
from robomove.trajectory import Interval, Track, Trajectory

EPS = 1e-9
"""Times closer than this are the same moment; positions closer than this are the same place."""

_BISECT_STEPS = 60


@dataclass
class RunOutcome:
    """What one simulated run produced.

    `status` is the honest outcome (see `simulate`); `plan_seconds` the wall-clock time spent
    inside the planner over all (re)plans; `entered` maps each robot that entered to its
    entry time; `raised` maps each event wall or block that was raised to its raise time
    (keyed like ``trajectory.obstacles``); `messages` state facts of the run in words (late
    entries and raises, robots that never entered or did not arrive); `planner_messages` are
    what each plan said, with the time of that plan (a later plan replaces what an earlier one
    foresaw); `stats` are the figures of the last plan, made at `last_plan_at`;
    `priority` lists every robot name, higher priority first, then declaration order.
    """

    scenario: Scenario
    planner: str
    trajectory: Trajectory
    status: Status
    plan_seconds: float
    horizon: float
    stats: dict[str, float | int | str] = field(default_factory=dict)
    messages: list[str] = field(default_factory=list)
    entered: dict[str, float] = field(default_factory=dict)
    raised: dict[str, float] = field(default_factory=dict)
    never_entered: dict[str, str] = field(default_factory=dict)
    priority: tuple[str, ...] = ()
    not_arrived: tuple[str, ...] = ()
    replans: int = 0
    planner_messages: list[tuple[float, str]] = field(default_factory=list)
    last_plan_at: float | None = None


def obstacle_key(scenario: Scenario, event_index: int) -> str:
    """The name under which an event's wall or block appears in ``trajectory.obstacles``.

    A named obstacle uses its name; an unnamed one added by an event is keyed
    ``"@<index of the event in scenario.events>"``.
    """
    action = scenario.events[event_index].action
    if isinstance(action, AddWall):
        name = action.wall.name
    elif isinstance(action, AddBlock):
        name = action.block.name
    else:
        raise ValueError(f"event {event_index} adds no wall or block")
    return name if name is not None else f"@{event_index}"


def default_horizon(scenario: Scenario) -> float:
    """A generous simulated-time bound for a run of `scenario`.

    The last event time plus, for every robot and two more, the time the slowest robot needs
    to cross the workspace's bounding box along both axes: ``T_last + (n + 2) * (W + H) / v``.
    Planners that finish earlier end the run earlier; the horizon only stops runs that cannot.
    """
    x0, y0, x1, y1 = scenario.bounds()
    robots = scenario.all_robots()
    speeds = [scenario.speed_of(r) for r in robots] or [scenario.speed]
    last_event = max((e.time for e in scenario.events), default=0.0)
    crossing = ((x1 - x0) + (y1 - y0)) / min(speeds)
    return float(last_event + (len(robots) + 2) * crossing)


# --------------------------------------------------------------------------- track building


class _TrackBuilder:
    """A robot's breakpoints while the run is being built (plain lists, spliced in place)."""

    def __init__(self, name: str, t: float, p: Point) -> None:
        self.name = name
        self.times: list[float] = [t]
        self.xy: list[Point] = [p]
        self.left: float | None = None

    @property
    def end(self) -> float:
        return self.times[-1]

    def position(self, t: float) -> Point:
        """Where the robot is at `t` (held at the last breakpoint afterwards)."""
        times = self.times
        if t <= times[0]:
            return self.xy[0]
        if t >= times[-1]:
            return self.xy[-1]
        k = bisect.bisect_right(times, t) - 1
        t0, t1 = times[k], times[k + 1]
        (x0, y0), (x1, y1) = self.xy[k], self.xy[k + 1]
        if t1 - t0 <= 0:
            return (x1, y1)
        u = (t - t0) / (t1 - t0)
        return (x0 + u * (x1 - x0), y0 + u * (y1 - y0))

    def ready(self, t: float) -> tuple[float, Point]:
        """The end of the piece the robot is on at `t`: (time, position).

        At rest (after the last breakpoint or in the middle of a wait, a piece of zero
        velocity), or exactly at a breakpoint, that is `t` itself: only a moving robot has a
        move to finish.
        """
        times = self.times
        if t >= times[-1] - EPS:
            return (max(t, times[-1]), self.xy[-1])
        k = bisect.bisect_right(times, t + EPS) - 1
        if k >= 0 and abs(times[k] - t) <= EPS:
            return (t, self.xy[k])
        if k >= 0 and self.xy[k] == self.xy[k + 1]:
            return (t, self.xy[k])
        return (times[k + 1], self.xy[k + 1])

    def cut(self, t: float) -> None:
        """Drop everything after `t`, ending the track with a breakpoint at `t`."""
        if t >= self.times[-1]:
            if t > self.times[-1] + EPS:
                self.times.append(t)
                self.xy.append(self.xy[-1])
            return
        p = self.position(t)
        k = bisect.bisect_right(self.times, t)
        del self.times[k:]
        del self.xy[k:]
        if self.times[-1] < t - EPS:
            self.times.append(t)
            self.xy.append(p)
        else:
            self.xy[-1] = p

    def splice(self, t: float, times: Sequence[float], xy: Sequence[Point]) -> None:
        """Replace the motion from `t` on by the breakpoints (`times`, `xy`); times[0] == t."""
        self.cut(t)
        for tt, pp in zip(times[1:], xy[1:], strict=True):
            if tt < self.times[-1] - EPS:
                raise ValueError(f"robot {self.name}: plan times go backwards at {tt}")
            self.times.append(max(tt, self.times[-1]))
            self.xy.append(pp)

    def to_track(self) -> Track:
        return Track(self.name, np.asarray(self.times), np.asarray(self.xy), self.left)


# --------------------------------------------------------------------------- clearance in time


def _earliest_clear(
    track: _TrackBuilder,
    t: float,
    static_hit: Callable[[Point], bool],
    swept_hit: Callable[[Point, Point], bool],
) -> float:
    """The first moment s >= t at which the robot neither overlaps an object now nor will
    during the rest of the move it is in (``math.inf`` if that never happens on its track).

    On a linear piece the set of moments whose remaining motion hits a convex object is an
    initial stretch of the piece, so its end is found by bisection on the swept test.
    """
    times, xy = track.times, track.xy
    s = t
    while True:
        if s >= times[-1] - EPS:
            return s if not static_hit(xy[-1]) else math.inf
        k = bisect.bisect_right(times, s + EPS) - 1
        if k >= 0 and abs(times[k] - s) <= EPS:
            # at a breakpoint nothing is in progress: only where it stands counts
            if not static_hit(xy[k]):
                return s
        elif not swept_hit(track.position(s), xy[k + 1]):
            return s
        b, q = times[k + 1], xy[k + 1]
        if static_hit(q):
            s = b  # still overlapping when the piece ends: go on from the breakpoint
            continue
        lo, hi = s, b  # the remaining motion hits from lo, is clean from hi (it is at q)
        for _ in range(_BISECT_STEPS):
            if hi - lo <= EPS * 0.1:
                break
            mid = 0.5 * (lo + hi)
            if swept_hit(track.position(mid), q):
                lo = mid
            else:
                hi = mid
        return hi


def _robot_square_tests(
    square: Point, size: float
) -> tuple[Callable[[Point], bool], Callable[[Point, Point], bool]]:
    def static(p: Point) -> bool:
        return geometry.square_overlaps_square(p, square, size)

    def swept(p: Point, q: Point) -> bool:
        return geometry.moving_squares_overlap(p, q, square, square, size) is not None

    return static, swept


def _obstacle_tests(
    obstacle: Wall | Block, size: float
) -> tuple[Callable[[Point], bool], Callable[[Point, Point], bool]]:
    if isinstance(obstacle, Block):
        rect = obstacle.bounds

        def static_b(p: Point) -> bool:
            return geometry.square_meets_rect(p, size, rect)

        def swept_b(p: Point, q: Point) -> bool:
            return geometry.swept_square_meets_rect(p, q, size, rect)

        return static_b, swept_b
    segments = obstacle.segments()

    def static_w(p: Point) -> bool:
        return any(geometry.square_meets_segment(p, size, a, b) for a, b in segments)

    def swept_w(p: Point, q: Point) -> bool:
        return any(geometry.swept_square_meets_segment(p, q, size, a, b) for a, b in segments)

    return static_w, swept_w


# --------------------------------------------------------------------------- the loop


@dataclass
class _Pending:
    """A deferred entry or raise, in file order."""

    index: int
    due: float
    robot: Robot | None = None
    obstacle: Wall | Block | None = None
    key: str = ""


class _Run:
    """The mutable state of one simulation; `simulate` is its only user."""

    def __init__(
        self,
        scenario: Scenario,
        planner: Planner,
        horizon: float,
        deadline: float,
        rng: np.random.Generator,
        *,
        cut_plans: bool = True,
    ) -> None:
        self.sc = scenario
        self.planner = planner
        self.progress: ProgressSink | None = None
        self.horizon = horizon
        # whether a plan that runs past the horizon is cut there (an explicit horizon) or kept
        # (the default one, which is only there to stop planners that never finish)
        self.cut_plans = cut_plans
        self.deadline = deadline
        self.rng = rng
        self.size = scenario.robot_size
        order = scenario.priority_order()
        self.rank = {r.name: i for i, r in enumerate(order)}
        self.priority = tuple(r.name for r in order)
        self.tracks: dict[str, _TrackBuilder] = {}
        self.present: dict[str, Robot] = {}
        self.walls: list[tuple[str | None, Wall]] = [(w.name, w) for w in scenario.walls]
        self.blocks: list[tuple[str | None, Block]] = [(b.name, b) for b in scenario.blocks]
        self.obstacles: dict[str, list[Interval]] = {}
        self.pending: list[_Pending] = []
        self.messages: list[str] = []
        self.planner_messages: list[tuple[float, str]] = []
        self.last_plan_at: float | None = None
        self.entered: dict[str, float] = {}
        self.raised: dict[str, float] = {}
        self.plan_seconds = 0.0
        self.replans = 0
        self.last_status: Status = "solved"
        self.timed_out = False
        self.stats: dict[str, float | int | str] = {}

    # ----- world changes

    def enter(self, robot: Robot, t: float) -> None:
        self.present[robot.name] = robot
        self.tracks[robot.name] = _TrackBuilder(robot.name, t, robot.start)
        self.entered[robot.name] = t

    def apply(self, index: int, t: float) -> bool:
        """Apply event `index` at `t`; return whether the world changed now."""
        action = self.sc.events[index].action
        if isinstance(action, AddRobot):
            self.pending.append(_Pending(index, t, robot=action.robot))
            return False
        if isinstance(action, AddWall | AddBlock):
            obstacle: Wall | Block = action.wall if isinstance(action, AddWall) else action.block
            key = obstacle_key(self.sc, index)
            self.obstacles.setdefault(key, [])
            self.pending.append(_Pending(index, t, obstacle=obstacle, key=key))
            return False
        if isinstance(action, RemoveRobot):
            name = action.name
            if name in self.present:
                self.tracks[name].cut(t)
                self.tracks[name].left = t
                del self.present[name]
                return True
            for p in self.pending:
                if p.robot is not None and p.robot.name == name:
                    self.pending.remove(p)
                    self.messages.append(f"robot {name} was removed at {t:g} before it could enter")
                    return False
            self.messages.append(f"remove robot {name} at {t:g}: it is not in the workspace")
            return False
        if isinstance(action, RemoveObstacle):
            return self.remove_obstacle(action.name, t)
        raise TypeError(f"unknown event action {action!r}")  # pragma: no cover

    def remove_obstacle(self, name: str, t: float) -> bool:
        for lst in (self.walls, self.blocks):
            for i, (n, _obj) in enumerate(lst):
                if n == name:
                    del lst[i]
                    spans = self.obstacles.setdefault(name, [(0.0, None)])
                    a, _b = spans[-1]
                    spans[-1] = (a, t)
                    return True
        for p in self.pending:
            if p.obstacle is not None and p.key == name:
                self.pending.remove(p)
                self.messages.append(f"{name} was removed at {t:g} before it could be raised")
                return False
        self.messages.append(f"remove {name} at {t:g}: it is not standing")
        return False

    def clear_time(self, p: _Pending, t: float) -> float:
        """The first moment >= t at which the deferred entry or raise `p` may happen."""
        s = t
        if p.robot is not None:
            start = p.robot.start
            standing: list[Wall | Block] = [w for _n, w in self.walls]
            standing += [b for _n, b in self.blocks]
            for obstacle in standing:
                if _obstacle_tests(obstacle, self.size)[0](start):
                    return math.inf  # a standing wall or block covers the start
            static, swept = _robot_square_tests(start, self.size)
        else:
            assert p.obstacle is not None
            static, swept = _obstacle_tests(p.obstacle, self.size)
        # fixed point over the present robots: each pushes s to its own earliest clear moment
        for _ in range(10_000):
            latest = s
            for name in self.present:
                c = _earliest_clear(self.tracks[name], s, static, swept)
                if c == math.inf:
                    return math.inf
                latest = max(latest, c)
            if latest <= s:
                return s
            s = latest
        return math.inf  # pragma: no cover - the pieces are finite

    def do_pending(self, p: _Pending, t: float) -> None:
        self.pending.remove(p)
        if p.robot is not None:
            self.enter(p.robot, t)
            if t > p.due + EPS:
                self.messages.append(
                    f"robot {p.robot.name} entered at {t:g} instead of {p.due:g}: "
                    "its start square was occupied"
                )
        else:
            assert p.obstacle is not None
            if isinstance(p.obstacle, Block):
                self.blocks.append((p.key, p.obstacle))
            else:
                self.walls.append((p.key, p.obstacle))
            self.obstacles.setdefault(p.key, []).append((t, None))
            self.raised[p.key] = t
            if t > p.due + EPS:
                self.messages.append(
                    f"{p.key} was raised at {t:g} instead of {p.due:g}: a robot overlapped it"
                )

    # ----- planning

    def problem(self, t: float) -> Problem:
        states = []
        for name in sorted(self.present, key=self.rank.__getitem__):
            robot = self.present[name]
            ready, pos = self.tracks[name].ready(t)
            states.append(RobotState(robot, pos, ready, self.sc.speed_of(robot)))
        return Problem(
            scenario=self.sc,
            time=t,
            robots=tuple(states),
            walls=tuple(w for _n, w in self.walls),
            blocks=tuple(b for _n, b in self.blocks),
            horizon=self.horizon,
            progress=self.progress,
        )

    def replan(self, t: float) -> bool:
        """Ask the planner and splice its answer; return False when the time limit ran out."""
        if time.monotonic() >= self.deadline:
            self.timed_out = True
            self.messages.append(f"the computing time limit ran out before the plan at {t:g}")
            self.finish_moves(t)
            return False
        problem = self.problem(t)
        started = time.monotonic()
        result = self.planner.plan(problem, deadline=self.deadline, rng=self.rng)
        self.plan_seconds += time.monotonic() - started
        self.replans += 1
        self.last_status = result.status
        self.stats = dict(result.stats)
        self.last_plan_at = t
        if result.message:
            self.planner_messages.append((t, result.message))
        if result.status == "timeout":
            self.timed_out = True
            self.finish_moves(t)
            return False
        self.splice(problem, result)
        return True

    def splice(self, problem: Problem, result: PlanResult) -> None:
        for state in problem.robots:
            name = state.robot.name
            tb = self.tracks[name]
            if name not in result.tracks:
                tb.cut(state.ready)
                continue
            times, xy = result.tracks[name]
            ts = [float(v) for v in np.asarray(times, dtype=np.float64).reshape(-1)]
            ps = [(float(a), float(b)) for a, b in np.asarray(xy, dtype=np.float64).reshape(-1, 2)]
            if not ts or abs(ts[0] - state.ready) > 1e-6:
                raise ValueError(
                    f"planner {self.planner.name}: track of robot {name} must start at its "
                    f"ready time {state.ready:g}"
                )
            ts[0] = state.ready
            tb.splice(state.ready, ts, ps)

    def finish_moves(self, t: float) -> None:
        """Stop every present robot at the end of its in-progress move."""
        for name in self.present:
            tb = self.tracks[name]
            ready, _p = tb.ready(t)
            tb.cut(ready)

    # ----- the clock

    def run(self) -> float:
        """Run to the end; return the end time."""
        events = self.sc.events
        ev = 0
        t = 0.0
        for robot in self.sc.robots:
            self.enter(robot, 0.0)
        first = True
        while True:
            changed = first
            first = False
            while ev < len(events) and events[ev].time <= t + EPS:
                changed = self.apply(ev, t) or changed
                ev += 1
            for p in list(self.pending):
                if self.clear_time(p, t) <= t + EPS:
                    self.do_pending(p, t)
                    changed = True
            if changed and not self.replan(t):
                return max([t] + [self.tracks[n].end for n in self.present])
            nxt = events[ev].time if ev < len(events) else math.inf
            for p in self.pending:
                nxt = min(nxt, self.clear_time(p, t))
            if nxt == math.inf:
                end = max([t] + [self.tracks[n].end for n in self.present])
                if end > self.horizon and self.cut_plans:
                    self.messages.append(
                        f"the horizon ({self.horizon:g} s) ended the run; the plan went on to "
                        f"{end:g} s (give a longer --horizon)"
                    )
                    return self.horizon
                return end
            if nxt > self.horizon:
                return self.horizon
            t = max(nxt, t)


def simulate(
    scenario: Scenario,
    planner: Planner,
    *,
    horizon: float | None = None,
    time_limit: float = 60.0,
    rng: np.random.Generator | None = None,
    progress: ProgressSink | None = None,
) -> RunOutcome:
    """Run `scenario` through time with `planner`; never hangs.

    `horizon` bounds simulated time: a plan is cut there. Without it `default_horizon` bounds
    what planners that may never finish (the paper's method) simulate, and a finished plan
    that runs longer is kept whole. `time_limit` bounds the
    wall-clock seconds spent planning, over all replans together. The status is
    ``timeout`` when the time limit ended the run, ``solved`` when every robot that entered
    arrived (at its goal at the end) or was removed, otherwise the last planner's
    ``infeasible`` if it said so, else ``incomplete``. `progress`, when given, is handed to the
    planner on every Problem (robomove.progress).
    """
    explicit = horizon is not None
    if horizon is None:
        horizon = default_horizon(scenario)
    if rng is None:
        rng = np.random.default_rng(0)
    run = _Run(
        scenario, planner, float(horizon), time.monotonic() + time_limit, rng, cut_plans=explicit
    )
    run.progress = progress
    end = run.run()
    for tb in run.tracks.values():
        if tb.left is None and tb.end > end:
            tb.cut(end)
    trajectory = Trajectory(
        {name: tb.to_track() for name, tb in run.tracks.items()},
        {k: list(v) for k, v in run.obstacles.items()},
        end,
    )
    never: dict[str, str] = {}
    for p in run.pending:
        if p.robot is not None:
            why = f"its start square was never clear from {p.due:g} until the run ended at {end:g}"
            never[p.robot.name] = why
            run.messages.append(f"robot {p.robot.name} never entered: {why}")
        else:
            run.messages.append(
                f"{p.key} was never raised: a robot overlapped it from {p.due:g} to the end"
            )
    goals = {r.name: r.goal for r in scenario.all_robots()}
    not_arrived = [
        name
        for name, tr in trajectory.tracks.items()
        if tr.left is None and tr.arrival(goals[name]) is None
    ]
    not_arrived.sort(key=run.rank.__getitem__)
    status: Status
    if run.timed_out and not_arrived:
        status = "timeout"
    elif not not_arrived:
        status = "solved"
    elif run.last_status == "infeasible":
        status = "infeasible"
    else:
        status = "incomplete"
    if not_arrived:
        run.messages.append(f"not arrived: {', '.join(not_arrived)}")
    return RunOutcome(
        scenario=scenario,
        planner=planner.name,
        trajectory=trajectory,
        status=status,
        plan_seconds=run.plan_seconds,
        horizon=float(horizon),
        stats=run.stats,
        messages=run.messages,
        entered=run.entered,
        raised=run.raised,
        never_entered=never,
        priority=run.priority,
        not_arrived=tuple(not_arrived),
        replans=run.replans,
        planner_messages=run.planner_messages,
        last_plan_at=run.last_plan_at,
    )
