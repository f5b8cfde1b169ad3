"""The lattice planners: `prioritized`, `lacam` and `hybrid` on the simulator's snapshots.

Each `Problem` is the world at one moment (the start, or an event). The adapter builds the
lattice for the walls and blocks present then (robomove.planners.roadmap, cached per obstacle
set), joins every robot's position and goal to a node, runs a discrete solver (robomove.mapf),
and times the plan (robomove.planners.execute) from T1 = the latest `ready` of all robots: a
robot that finished its move earlier waits on its node until then, which is safe because the
snapshot configuration is conflict-free. Tracks start at (ready, position) as
robomove.planners.base requires.

`hybrid` plans everyone with the complete LaCAM search first, so its first plan is LaCAM's
and comes as early (`hybrid_first_plan`). Its improvement phase then tries the decoupled solver
as a candidate (`hybrid_candidate`): where a cheap outlook promises it (`prioritized_outlook`),
prioritized planning runs with a cap on its search states counted from the lower bound and
from how far LaCAM's plan lies above it, and its plan replaces LaCAM's when its sum of costs
is lower; ``stats["path"]`` says which plan was kept. The kept plan is refined by large
neighbourhood search (robomove.mapf.refine) until it stops paying (`refine_options`,
`_refine_budget`): by default once a window of iterations gained less than 0.5 % or once its
counted work reaches a multiple of the first plan's sum of costs (so that a seed gives the same
plan on any machine), a clock cap of ten times the first plan's time staying only as a safety;
a given `refine` budget runs to its end or the lower bound, and the candidate spends from it.
"""

from __future__ import annotations

import contextlib
import time
from collections import deque
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from robomove.errors import PlanningError
from robomove.mapf.distances import DistanceTimeout, distance_table, lower_bound, path_visits
from robomove.mapf.graph import (
    NODE_CHUNK,
    GraphTimeout,
    GridGraph,
    IntArray,
    MapfResult,
    arrivals,
)
from robomove.mapf.prioritized import PrioritizedOptions, solve_prioritized
from robomove.planners.base import PlanResult, Problem, Status
from robomove.planners.execute import execute_plan
from robomove.planners.roadmap import Lattice, LatticeTimeout, build_lattice
from robomove.progress import ProgressEvent, ProgressSink, tell

if TYPE_CHECKING:
    from robomove.mapf.refine import RefineOptions

__all__ = [
    "Candidate",
    "HybridPlanner",
    "LacamPlanner",
    "Outlook",
    "PrioritizedPlanner",
    "candidate_cap",
    "hybrid_candidate",
    "hybrid_first_plan",
    "prioritized_outlook",
    "solve_on_lattice",
]

PathName = Literal["prioritized", "lacam"]

# the part of the time left that hybrid's prioritized candidate may take at most (a safety:
# its counted caps below end it first), and at most `_CANDIDATE_FLOOR` seconds plus
# `_CANDIDATE_PER_ROBOT` per robot; with a given refinement budget, this part of that budget
# at most. Most of what is left: where it solves, the candidate's plan is 7-36 % shorter than
# LaCAM's, far more than the refinement gains in that time (docs/benchmarks.md)
_SHARE = 0.9
_CANDIDATE_FLOOR = 0.5
_CANDIDATE_PER_ROBOT = 0.025
# the candidate's prioritized attempts: shortest trips first (retried while the failures
# fall), then the order that keeps goals out of the way, retried likewise
# (robomove.mapf.prioritized.solve_prioritized)
ATTEMPTS = 4
# the candidate's attempts expand at most this many search states per step of the lower bound
# together (a count: the same on every machine); a solving run on an open map needs about 2,
# a crowded 32 x 32 map about 8
EFFORT = 10
# ... and at most this many per step that LaCAM's plan lies above the lower bound (what the
# candidate could save at best): measured, 8-17 where prioritized paid on the reference and the
# larger maps, 53-132 where it saved little (Paris_1_256 500: 1.4 %, Berlin_1_256 500: nothing),
# 77 where it took 12.4 CPU s (Berlin_1_256 1000; docs/planners.md)
GAIN_EFFORT = 25
# hybrid tries the candidate only when the robots' shortest paths cross fewer goals on
# narrow nodes than this per robot (`prioritized_outlook`): measured, about 1-2 where it solves
# the reference instances, 3-9 where it fails
BLOCKING = 2.5
# no polishing of a prioritized solution (robomove.mapf.polish): the refinement that follows
# does that work
# hybrid refines its first plan for at most this part of the time left, shared with the
# replans of the events still to come
_REFINE_SHARE = 0.5
# hybrid's default refinement stops once the last `_STOP_PER_AGENT` iterations per agent (at
# least `_STOP_MIN`) lowered the sum of costs by less than `_STOP_GAIN` of it (counted: where
# it ends the search, the same seed gives the same plan on any machine) ...
_STOP_GAIN = 0.005
_STOP_PER_AGENT = 1
_STOP_MIN = 50
# ... or once its counted effort (robomove.mapf.refine: expansions plus path steps) reaches
# `_EFFORT_PER_STEP` per step of the sum of costs of the plan it starts from, at least
# `_EFFORT_FLOOR`: on the 300-robot warehouse floor about twice the work of a prioritized
# first plan, and the floor about the 0.5 s the smallest clock budget bought
# (docs/benchmarks.md)
_EFFORT_PER_STEP = 10
_EFFORT_FLOOR = 100_000
# the clock stays a safety only: the refinement ends at the latest after `_REFINE_TIMES` times
# the seconds its first plan took (at least `_REFINE_FLOOR`), which the count reaches first
# unless the machine got several times slower since the first plan
_REFINE_TIMES = 10.0
_REFINE_FLOOR = 2.5


def _lacam(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    deadline: float,
    rng: np.random.Generator,
    dist: npt.NDArray[np.int32] | None = None,
) -> MapfResult:
    from robomove.mapf.lacam import solve_lacam  # the centralized core, imported when used

    return solve_lacam(graph, starts, goals, deadline=deadline, rng=rng, distances=dist)


def _first_solver(method: str) -> PathName:
    """The solver that makes `method`'s first plan (hybrid's is LaCAM's)."""
    return "prioritized" if method == "prioritized" else "lacam"


def _solve(
    method: str,
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    deadline: float,
    rng: np.random.Generator,
    dist: npt.NDArray[np.int32] | None,
    priorities: list[int] | None = None,
) -> tuple[MapfResult, PathName]:
    """Run the discrete solver(s) of `method`; returns the result and which one produced it.

    `priorities` are the robots' own: the decoupled planner plans higher priorities first.
    """
    if method == "prioritized":
        res = solve_prioritized(
            graph,
            starts,
            goals,
            deadline=deadline,
            rng=rng,
            distances=dist,
            options=PrioritizedOptions(priorities=priorities),
        )
        return res, "prioritized"
    if method == "lacam":
        return _lacam(graph, starts, goals, deadline, rng), "lacam"
    return hybrid_first_plan(
        graph, starts, goals, deadline=deadline, rng=rng, distances=dist, priorities=priorities
    )


def hybrid_first_plan(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32] | None,
    priorities: list[int] | None = None,
) -> tuple[MapfResult, PathName]:
    """Hybrid's first plan of all agents and which solver produced it: LaCAM's, the same search
    `lacam` runs (so it comes no later), with `distances` (``distance_table(graph, goals)``)
    when known already. `priorities` are for the candidate (`hybrid_candidate`); LaCAM plans
    every robot alike."""
    del priorities  # the complete search has no order of robots
    return _lacam(graph, starts, goals, deadline, rng, distances), "lacam"


Verdict = Literal["better", "worse", "failed", "skipped"]


class Candidate(NamedTuple):
    """What hybrid's prioritized candidate made of a first plan (see `hybrid_candidate`)."""

    paths: IntArray  # the kept plan: the candidate's when `verdict` is "better", else the first
    verdict: Verdict  # "skipped" when the outlook or the caps ruled it out before any search
    cap: int  # the search states its attempts could expand together (0 when skipped)
    expanded: int  # the search states they expanded


def candidate_cap(outlook: Outlook, first_soc: int) -> int:
    """The most search states the candidate's attempts may expand together: `EFFORT` per step
    of the lower bound, and `GAIN_EFFORT` per step that the first plan's sum of costs
    `first_soc` lies above it; 0 (no candidate) when the outlook is not promising or the first
    plan is optimal already.

    >>> candidate_cap(Outlook(1.0, 1000, True), 1200)  # 200 steps to save: 25 each
    5000
    >>> candidate_cap(Outlook(1.0, 1000, True), 9000)  # the lower bound caps it
    10000
    >>> candidate_cap(Outlook(1.0, 1000, True), 1000)  # optimal already
    0
    >>> candidate_cap(Outlook(3.0, 1000, False), 2000)  # not promising
    0
    """
    if not outlook.promising:
        return 0
    gap = max(0, first_soc - outlook.lower_bound)
    return min(EFFORT * max(1, outlook.lower_bound), GAIN_EFFORT * gap)


def hybrid_candidate(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    first: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32],
    priorities: list[int] | None = None,
) -> Candidate:
    """Hybrid's prioritized candidate for the first plan `first` (paths (T+1, n), solved).

    Where `prioritized_outlook` promises and `candidate_cap` leaves room, prioritized planning
    runs: `ATTEMPTS` attempts (each ends early when it goes badly; the retries end when an
    attempt in the last order fails many robots, no fewer than the one before), together at
    most `candidate_cap` search states (a count, so the verdict is the same on every machine),
    and before `deadline` (a time.monotonic() value, the safety). Its plan is kept when its sum
    of costs is lower than the first plan's ("better"; ties keep the first); `distances` is
    ``distance_table(graph, goals)``, `priorities` the robots' own (higher planned first).

    >>> g = GridGraph.from_free(np.ones((3, 3), dtype=bool))
    >>> s, t = np.array([0, 6]), np.array([2, 8])  # two rows, side by side
    >>> slow = np.array([[0, 6], [0, 6], [1, 7], [2, 8]])  # both wait a step first
    >>> d = distance_table(g, t)
    >>> out = hybrid_candidate(g, s, t, slow, deadline=1e18, rng=np.random.default_rng(0),
    ...                        distances=d)
    >>> out.verdict, _soc(out.paths, t), 0 < out.expanded <= out.cap
    ('better', 4, True)
    >>> hybrid_candidate(g, s, t, out.paths, deadline=1e18, rng=np.random.default_rng(0),
    ...                  distances=d).verdict  # optimal already: no search at all
    'skipped'
    """
    first_soc = _soc(first, goals)
    cap = candidate_cap(prioritized_outlook(graph, starts, goals, distances), first_soc)
    if cap <= 0:
        return Candidate(first, "skipped", 0, 0)
    res = solve_prioritized(
        graph,
        starts,
        goals,
        deadline=deadline,
        rng=rng,
        distances=distances,
        options=PrioritizedOptions(
            partial=False,
            max_attempts=ATTEMPTS,
            priorities=priorities,
            stop_when_stuck=True,
            max_expanded=cap,
        ),
    )
    expanded = _int(res.stats.get("expanded")) or 0
    if res.status != "solved" or res.paths is None:
        return Candidate(first, "failed", cap, expanded)
    if _soc(res.paths, goals) < first_soc:
        return Candidate(res.paths, "better", cap, expanded)
    return Candidate(first, "worse", cap, expanded)


class Outlook(NamedTuple):
    """Cheap signals of whether prioritized planning will solve an instance (see
    `prioritized_outlook`)."""

    blocking: float  # crossings of goals on narrow nodes per robot
    lower_bound: int  # the sum of the robots' shortest trips
    promising: bool


def prioritized_outlook(
    graph: GridGraph, starts: IntArray, goals: IntArray, dist: npt.NDArray[np.int32]
) -> Outlook:
    """Whether hybrid tries prioritized planning as a candidate after LaCAM's first plan
    (`hybrid_candidate`), from signals that cost a few array operations (one greedy shortest
    path per robot, robomove.mapf.distances.path_visits).

    Prioritized planning parks each robot at its goal for good. A goal on a narrow node (fewer
    than four free neighbours: a corridor, a doorway, a wall side) cannot be passed on both
    sides, so a robot parked there blocks the robots planned after it whose shortest paths
    cross it. `blocking` counts, per robot, the other robots' shortest paths that cross a goal
    on a narrow node; prioritized planning is tried when it is below `BLOCKING`.

    >>> g = GridGraph.from_free(np.ones((1, 6), dtype=bool))
    >>> d = distance_table(g, np.array([2, 5]))
    >>> prioritized_outlook(g, np.array([0, 1]), np.array([2, 5]), d)  # b crosses a's goal
    Outlook(blocking=0.5, lower_bound=6, promising=True)
    >>> g = GridGraph.from_free(np.ones((1, 14), dtype=bool))  # seven in a row pass seven goals
    >>> d = distance_table(g, np.arange(7, 14))
    >>> prioritized_outlook(g, np.arange(7), np.arange(7, 14), d)
    Outlook(blocking=3.0, lower_bound=49, promising=False)
    """
    n = len(starts)
    if n == 0:
        return Outlook(0.0, 0, True)
    degree = (graph.neighbors >= 0).sum(axis=1)
    through = path_visits(graph, starts, dist)
    narrow = degree[goals] < 4
    blocking = float(((through[goals] - 1) * narrow).sum()) / n
    lb = int(dist[np.arange(n), starts].sum())
    return Outlook(blocking, lb, blocking < BLOCKING)


def _stand_aside(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    holders: list[int],
    *,
    deadline: float | None = None,
) -> IntArray:
    """`goals` with a new target for each robot of `holders` (which cannot reach its own).

    A holder keeps its position unless that is another robot's goal. Then it goes to the
    nearest node (breadth-first from its position) that is nobody's goal or target and, if
    there is one, also not another robot's start nor on one shortest path of another robot
    (a spot on the way of the robot it makes room for would block that one instead). Without
    any such node it keeps its position, and the robot whose goal that is cannot arrive
    either (the solver then reports the two agents with one goal as infeasible).

    With `deadline` (a time.monotonic() value), DistanceTimeout while the others' shortest
    paths are computed and GraphTimeout while a place is searched, once it has passed (looked
    at every `NODE_CHUNK` nodes visited).
    """
    out = goals.copy()
    holder_set = set(holders)
    others = [j for j in range(len(goals)) if j not in holder_set]
    taken = {int(goals[j]) for j in others}
    moving = [i for i in holders if int(starts[i]) in taken]
    for i in holders:
        if i not in moving:
            out[i] = starts[i]
            taken.add(int(starts[i]))
    if not moving:
        return out
    nbr = graph.neighbors
    avoid: set[int] = set()
    if others:  # the other robots' starts and one shortest path of each
        table = distance_table(graph, goals[others], deadline=deadline)
        avoid = set(np.nonzero(path_visits(graph, starts[others], table))[0].tolist())
    for i in moving:
        here = int(starts[i])
        seen = {here}
        queue = deque([here])
        best = fallback = -1
        popped = 0
        while queue and best < 0:
            popped += 1
            if popped % NODE_CHUNK == 0 and deadline is not None and time.monotonic() > deadline:
                raise GraphTimeout("a place to stand aside was searched", graph.num_nodes)
            v = queue.popleft()
            if v not in taken:
                if v not in avoid:
                    best = v
                elif fallback < 0:
                    fallback = v
            for w in nbr[v].tolist():
                if w >= 0 and w not in seen:
                    seen.add(w)
                    queue.append(w)
        target = best if best >= 0 else fallback if fallback >= 0 else here
        out[i] = target
        taken.add(target)
    return out


def _refine_budget(problem: Problem, deadline: float, first_seconds: float) -> float:
    """Hybrid's default refinement time cap (a safety: the count of `refine_options` ends the
    search first) for the plan of `problem`, whose first plan took `first_seconds`:
    `_REFINE_TIMES` times that (at least `_REFINE_FLOOR`), and never more
    than `_REFINE_SHARE` of the time left shared with the replans of the events still to come
    (one per distinct event time after now), so that a run with many events keeps time for
    their first plans."""
    later = {e.time for e in problem.scenario.events if e.time > problem.time}
    left = max(0.0, deadline - time.monotonic())
    own = max(_REFINE_FLOOR, _REFINE_TIMES * first_seconds)
    return min(own, _REFINE_SHARE * left / (1 + len(later)))


def refine_options(agents: int, *, forced: bool, first_soc: int = 0) -> RefineOptions:
    """The refinement's stopping rule: a forced budget (`refine` given) runs to its deadline
    or the lower bound; the default stops once the last max(`_STOP_PER_AGENT` * `agents`,
    `_STOP_MIN`) iterations gained less than `_STOP_GAIN` of the sum of costs, or once its
    effort reaches `_EFFORT_PER_STEP` times `first_soc` (the first plan's sum of costs), at
    least `_EFFORT_FLOOR`.

    >>> refine_options(300, forced=False).stall_iterations, refine_options(3, forced=False).min_gain
    (300, 0.005)
    >>> refine_options(300, forced=False, first_soc=11459).max_effort
    114590
    >>> refine_options(30, forced=False, first_soc=1136).max_effort
    100000
    >>> refine_options(300, forced=True).min_gain, refine_options(300, forced=True).max_effort
    (0.0, None)
    """
    from robomove.mapf.refine import RefineOptions  # imported when used

    if forced:
        return RefineOptions(min_gain=0.0)
    window = max(_STOP_PER_AGENT * agents, _STOP_MIN)
    work = max(_EFFORT_FLOOR, _EFFORT_PER_STEP * first_soc)
    return RefineOptions(min_gain=_STOP_GAIN, stall_iterations=window, max_effort=work)


def _refine(
    graph: GridGraph,
    paths: IntArray,
    goals: IntArray,
    budget: float,
    deadline: float,
    rng: np.random.Generator,
    dist: npt.NDArray[np.int32] | None,
    stats: dict[str, float | int | str],
    *,
    forced: bool,
    progress: _RefineProgress | None = None,
) -> IntArray:
    """`paths` refined for at most `budget` seconds (never past `deadline`) under
    `refine_options`; what the refinement did goes into `stats` (refine_seconds,
    refine_iterations, refine_effort, refine_stop: ``interrupted`` after a Ctrl-C, which keeps
    the best plan so far; ``deadline`` when a clock ended it, and then refine_clock says which:
    ``budget`` for `budget`, ``time_limit`` for `deadline`); `progress` hears of every
    iteration."""
    from robomove.mapf.lacam import sum_of_costs
    from robomove.mapf.refine import refine_plan  # imported when used

    t0 = time.monotonic()
    until = min(deadline, t0 + budget)
    if until <= t0:
        return paths
    options = refine_options(len(goals), forced=forced, first_soc=sum_of_costs(paths, goals))
    if progress is not None:
        progress.deadline = until
    out = refine_plan(
        graph,
        paths,
        goals,
        deadline=until,
        rng=rng,
        distances=dist,
        options=options,
        progress=progress,
    )
    stats["refine_seconds"] = time.monotonic() - t0
    stats["refine_iterations"] = out.stats.iterations
    stats["refine_stop"] = out.stats.stop_reason
    stats["refine_effort"] = out.stats.effort
    if out.stats.stop_reason == "deadline":
        stats["refine_clock"] = "time_limit" if until >= deadline else "budget"
    return out.paths


class _RefineProgress:
    """Tells `sink` the refinement's best sum of costs after every iteration."""

    def __init__(self, sink: ProgressSink, at: float, lower_bound: int | None) -> None:
        self.sink, self.at, self.lower_bound = sink, at, lower_bound
        self.deadline: float | None = None

    def __call__(self, soc: int) -> None:
        event = ProgressEvent("refining", self.at, soc, self.lower_bound, self.deadline)
        self.sink(event)


def components(graph: GridGraph, *, deadline: float | None = None) -> IntArray:
    """Connected-component label of every node (moves are symmetric), cached on the graph.

    Min-label propagation with pointer jumping, all in numpy: a few dozen passes on a large map.
    With `deadline` (a time.monotonic() value), LatticeTimeout once it has passed (looked at
    before every pass and every direction of a pass: a pass over 9 million nodes takes about
    half a second).
    """
    cached = graph._cache.get("components")
    if isinstance(cached, np.ndarray):
        return cached
    nbr = graph.neighbors
    labels = np.arange(graph.num_nodes, dtype=np.int64)
    while True:
        new = labels.copy()
        for d in range(nbr.shape[1]):
            if deadline is not None and time.monotonic() > deadline:
                raise LatticeTimeout(graph.num_nodes, "split into its connected parts")
            ok = nbr[:, d] >= 0
            np.minimum.at(new, np.nonzero(ok)[0], new[nbr[ok, d]])
        new = new[new]  # pointer jumping: follow labels to their own labels
        if np.array_equal(new, labels):
            break
        labels = new
    graph._cache["components"] = labels
    return labels


def solve_on_lattice(
    problem: Problem,
    method: str,
    *,
    deadline: float,
    rng: np.random.Generator,
    refine: float | None = None,
) -> PlanResult:
    """Plan `problem` on its lattice with `method` ("prioritized", "lacam" or "hybrid").

    `refine` is the seconds spent refining a complete plan (robomove.mapf.refine), stopping
    early only at the lower bound; None means hybrid's default rule (`refine_options`,
    `_refine_budget`) and no refinement for the others; 0 never.
    """
    t_begin = time.monotonic()
    states = problem.robots
    if not states:
        return PlanResult("solved", {}, stats={"path": _first_solver(method)})
    tell(problem.progress, ProgressEvent("roadmap", problem.time, deadline=deadline))
    try:
        lattice = build_lattice(problem.scenario, problem.walls, problem.blocks, deadline=deadline)
        comp = components(lattice.graph, deadline=deadline)
    except LatticeTimeout as exc:
        return _timed_out(problem, str(exc), {"lattice_positions": exc.cells})
    tell(problem.progress, ProgressEvent("planning", problem.time, deadline=deadline))
    names = [st.robot.name for st in states]
    starts, goals, covered = _anchors(lattice, problem)
    graph = lattice.graph
    # a robot that cannot reach its goal even alone (a closed door, a sealed room) stays out
    # of the way: it holds its place, or steps to the nearest node nobody needs when its place
    # is another robot's goal, and the others are planned around it; the answer says it is
    # infeasible
    unreachable = sorted(set(np.nonzero(comp[starts] != comp[goals])[0].tolist()) | set(covered))
    if unreachable:
        try:
            goals = _stand_aside(graph, starts, goals, unreachable, deadline=deadline)
        except (DistanceTimeout, GraphTimeout) as exc:
            return _timed_out(problem, _with_hint(str(exc)), {"lattice_nodes": graph.num_nodes})
    # the decoupled solver needs the distance tables; LaCAM computes its own
    priorities = [st.robot.priority for st in states]
    try:
        dist = distance_table(graph, goals, deadline=deadline) if method != "lacam" else None
    except DistanceTimeout as exc:
        message = str(exc)
        result, dist = MapfResult("timeout", None, message=message), None
        path = _first_solver(method)
    else:
        result, path = _solve(method, graph, starts, goals, deadline, rng, dist, priorities)
    stats: dict[str, float | int | str] = {"path": path, "lattice_nodes": graph.num_nodes}
    _bound_stats(stats, result, graph, starts, goals, dist, deadline)
    if unreachable:
        stats["unreachable"] = len(unreachable)
    if result.paths is None:
        return _no_plan(result, names, [names[i] for i in unreachable], stats)
    paths = result.paths
    stats["sum_of_costs"] = _soc(paths, goals)
    if result.status == "solved":
        stats["first_plan_seconds"] = time.monotonic() - t_begin
        stats["first_sum_of_costs"] = stats["sum_of_costs"]
        step = _Improvement(problem, method, graph, starts, goals, deadline, rng, dist, stats)
        paths = step.run(paths, priorities, refine)
    stats["makespan"] = len(paths) - 1
    return _answer(problem, lattice, paths, result, unreachable, stats)


def _anchors(lattice: Lattice, problem: Problem) -> tuple[IntArray, IntArray, list[int]]:
    """The robots' lattice nodes: where they are, their goals, and the robots whose goal the
    lattice cannot hold (only after an event, a wall or block raised over it: their goal node
    is their start, and they are reported infeasible); a clear error for two robots joining one
    node, or an unreachable goal before the run starts."""
    states = problem.robots
    names = [st.robot.name for st in states]
    starts = np.asarray(
        [
            lattice.anchor(
                st.robot.name, st.position, "start" if st.position == st.robot.start else "position"
            )
            for st in states
        ],
        dtype=np.int64,
    )
    covered: list[int] = []
    goal_nodes: list[int] = []
    for i, st in enumerate(states):
        try:
            goal_nodes.append(lattice.anchor(st.robot.name, st.robot.goal, "goal"))
        except PlanningError:
            if problem.time <= 0.0:
                raise
            covered.append(i)
            goal_nodes.append(int(starts[i]))
    goals = np.asarray(goal_nodes, dtype=np.int64)
    for arr, what in ((starts, "positions"), (goals, "goals")):
        seen: dict[int, str] = {}
        for i, (name, v) in enumerate(zip(names, arr.tolist(), strict=True)):
            if what == "goals" and i in covered:
                continue
            if v in seen:
                raise PlanningError(
                    f"robots {seen[v]} and {name}: their {what} join the same lattice position "
                    f"{lattice.position(v)}; hint: move one of them, or make `grid` smaller"
                )
            seen[v] = name
    return starts, goals, covered


def _bound_stats(
    stats: dict[str, float | int | str],
    result: MapfResult,
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    dist: npt.NDArray[np.int32] | None,
    deadline: float,
) -> None:
    """``stats["lower_bound"]``: the sum of the robots' distances, from the tables at hand,
    else from the search's figures, else computed (not after a timeout: another table would
    only overrun more)."""
    if dist is not None:
        stats["lower_bound"] = int(dist[np.arange(len(starts)), starts].sum())
    elif "lower_bound" in result.stats:
        stats["lower_bound"] = result.stats["lower_bound"]
    elif result.status != "timeout":
        with contextlib.suppress(DistanceTimeout):
            stats["lower_bound"] = lower_bound(graph, starts, goals, deadline=deadline)


def _no_plan(
    result: MapfResult,
    names: list[str],
    unreachable: list[str],
    stats: dict[str, float | int | str],
) -> PlanResult:
    """The answer when the search found no plan: its status and message, `infeasible` when
    some goal cannot be reached at all (known before the search ran out)."""
    failed = [names[a] for a in result.failed] if result.failed else names
    status = _status(result.status)
    message = _named(result.message, result.failed, names)
    if result.status == "timeout":
        message = _with_hint(message)
    if unreachable:
        status = "infeasible"
        message = _unreachable_message(message, unreachable)
    return PlanResult(status, {}, unplanned=tuple(failed), message=message, stats=stats)


class _Improvement:
    """What follows a complete first plan: hybrid's prioritized candidate, then the
    refinement (its budget from `refine` or the default rule), both writing their figures
    into `stats`."""

    def __init__(
        self,
        problem: Problem,
        method: str,
        graph: GridGraph,
        starts: IntArray,
        goals: IntArray,
        deadline: float,
        rng: np.random.Generator,
        dist: npt.NDArray[np.int32] | None,
        stats: dict[str, float | int | str],
    ) -> None:
        self.problem, self.method, self.graph = problem, method, graph
        self.starts, self.goals, self.deadline = starts, goals, deadline
        self.rng, self.dist, self.stats = rng, dist, stats

    def run(self, paths: IntArray, priorities: list[int], refine: float | None) -> IntArray:
        """`paths` improved by the candidate (hybrid) and the refinement."""
        if self.method == "hybrid" and len(self.starts) > 1 and (refine is None or refine > 0.0):
            paths = self._candidate(paths, priorities, refine)
        budget = self._budget(refine)
        if budget > 0.0 and len(self.starts) > 1:
            paths = self._refined(paths, budget, forced=refine is not None)
        return paths

    def _candidate(self, paths: IntArray, priorities: list[int], refine: float | None) -> IntArray:
        """`paths` (hybrid's first plan), or the prioritized candidate's plan where that is
        better (`hybrid_candidate`), within the seconds of `_candidate_share`; `stats` get
        ``prioritized`` (the verdict), ``prioritized_seconds``, ``prioritized_expanded`` and,
        for a better plan, ``path`` ``prioritized`` and ``candidate_sum_of_costs``."""
        if self.dist is None:
            return paths
        problem, stats, goals = self.problem, self.stats, self.goals
        later = len({e.time for e in problem.scenario.events if e.time > problem.time})
        share = _candidate_share(len(self.starts), self.deadline, refine, later)
        now = time.monotonic()
        out = hybrid_candidate(
            self.graph,
            self.starts,
            goals,
            paths,
            deadline=now + share,
            rng=self.rng,
            distances=self.dist,
            priorities=priorities,
        )
        stats["prioritized"] = out.verdict
        stats["prioritized_seconds"] = time.monotonic() - now
        stats["prioritized_expanded"] = out.expanded
        if out.verdict == "better":
            stats["path"] = "prioritized"
            stats["candidate_sum_of_costs"] = _soc(out.paths, goals)
        stats["sum_of_costs"] = _soc(out.paths, goals)
        return out.paths

    def _budget(self, refine: float | None) -> float:
        """The refinement's seconds: a given budget less what the candidate spent of it, else
        hybrid's default (`_refine_budget`), else none."""
        stats = self.stats
        if refine is not None:
            return max(0.0, refine - float(stats.get("prioritized_seconds", 0.0)))
        if self.method != "hybrid":
            return 0.0
        return _refine_budget(self.problem, self.deadline, float(stats["first_plan_seconds"]))

    def _refined(self, paths: IntArray, budget: float, *, forced: bool) -> IntArray:
        """`paths` refined for at most `budget` seconds (`_refine`), progress told."""
        problem, stats = self.problem, self.stats
        sink = problem.progress
        lb = stats.get("lower_bound")
        told = None if sink is None else _RefineProgress(sink, problem.time, _int(lb))
        paths = _refine(
            self.graph,
            paths,
            self.goals,
            budget,
            self.deadline,
            self.rng,
            self.dist,
            stats,
            forced=forced,
            progress=told,
        )
        stats["sum_of_costs"] = _soc(paths, self.goals)
        return paths


def _answer(
    problem: Problem,
    lattice: Lattice,
    paths: IntArray,
    result: MapfResult,
    unreachable: list[int],
    stats: dict[str, float | int | str],
) -> PlanResult:
    """The plan carried out in the plane (`execute_plan`): tracks from each robot's ready
    time, the robots not planned or stuck before an off-lattice goal, status and message."""
    states = problem.robots
    names = [st.robot.name for st in states]
    failed_set = set(result.failed) | set(unreachable)
    targets = [
        None if i in failed_set or lattice.node_at(st.robot.goal) >= 0 else st.robot.goal
        for i, st in enumerate(states)
    ]
    t1 = max([problem.time, *(st.ready for st in states)])
    run = execute_plan(
        lattice,
        paths,
        start_time=t1,
        speeds=[st.speed for st in states],
        origins=[st.position for st in states],
        targets=targets,
        names=names,
    )
    tracks = {}
    for st, (times, xy) in zip(states, run.tracks, strict=True):
        if st.ready < times[0]:
            times = np.concatenate([[st.ready], times])
            xy = np.concatenate([np.asarray([st.position], dtype=np.float64), xy])
        tracks[st.robot.name] = (times, xy)
    unplanned = sorted(failed_set | set(run.stuck))
    status: Status = "solved" if result.status == "solved" and not run.stuck else "incomplete"
    message = _named(result.message, result.failed, names)
    if unreachable:
        status = "infeasible"
        message = _unreachable_message(message, [names[i] for i in unreachable])
    if run.stuck:
        message = (message + "; " if message else "") + (
            "could not take the last leg to an off-lattice goal safely for robot(s) "
            + ", ".join(names[i] for i in run.stuck)
        )
    return PlanResult(
        status, tracks, unplanned=tuple(names[i] for i in unplanned), message=message, stats=stats
    )


def _candidate_share(agents: int, deadline: float, refine: float | None, later: int) -> float:
    """The seconds hybrid's prioritized candidate may take at most (a safety; its counted cap
    ends it first): `_SHARE` of the time left until `deadline`, shared with the replans of the
    `later` event times still to come, at most `_CANDIDATE_FLOOR` plus `_CANDIDATE_PER_ROBOT`
    seconds per robot, and at most `_SHARE` of a given refinement budget `refine`.

    >>> now = time.monotonic()
    >>> round(_candidate_share(100, now + 1e6, None, 0), 6)  # 0.5 s + 25 ms per robot
    3.0
    >>> round(_candidate_share(100, now + 1e6, 2.0, 0), 6)  # of the given budget
    1.8
    >>> _candidate_share(100, now + 4.0, None, 3) <= 0.9  # a quarter of 0.9 of 4 s
    True
    """
    left = max(0.0, deadline - time.monotonic())
    share = min(_SHARE * left / (1 + later), _CANDIDATE_FLOOR + _CANDIDATE_PER_ROBOT * agents)
    return share if refine is None else min(share, _SHARE * refine)


def _timed_out(problem: Problem, message: str, stats: dict[str, float | int | str]) -> PlanResult:
    """Status ``timeout`` for every robot of `problem`, before any plan: `message` says which
    phase the time limit cut."""
    names = tuple(st.robot.name for st in problem.robots)
    return PlanResult("timeout", {}, unplanned=names, message=message, stats=stats)


def _with_hint(message: str) -> str:
    """A timeout's `message` with the hint to give more time, unless it has a hint already.

    >>> _with_hint("the deadline passed")
    'the deadline passed; hint: give more time (--time-limit)'
    """
    return message if "hint:" in message else f"{message}; hint: give more time (--time-limit)"


def _soc(paths: IntArray, goals: IntArray) -> int:
    """The sum of costs of `paths` (robomove.mapf.lacam.sum_of_costs, without loading LaCAM)."""
    return int(arrivals(paths, goals).sum())


def _int(value: float | int | str | None) -> int | None:
    return value if isinstance(value, int) else None


def _status(status: str) -> Status:
    if status in ("solved", "incomplete", "infeasible", "timeout"):
        return status  # type: ignore[return-value]
    return "incomplete"


def _unreachable_message(message: str, who: list[str]) -> str:
    """`message` extended by the robots whose goals cannot be reached (they stay out of the way)."""
    return (message + "; " if message else "") + (
        f"goal unreachable from the current position for robot(s) {', '.join(who)}"
        " (they stay out of the others' way)"
    )


def _named(message: str, failed: tuple[int, ...], names: list[str]) -> str:
    """The solver's message with agent indices replaced by robot names."""
    if not failed:
        return message
    who = ", ".join(names[a] for a in failed)
    if "unreachable" in message:
        return f"goal unreachable from the current position for robot(s) {who}"
    return f"could not plan robot(s) {who}" + (f" ({message})" if message else "")


class _LatticePlanner:
    name = "hybrid"

    def __init__(self, refine: float | None = None) -> None:
        """`refine`: the most seconds each plan is refined for (see `solve_on_lattice`)."""
        self.refine = refine
        # set once a Ctrl-C cut a refinement short: the later plans of the run are not refined
        self.interrupted = False

    def plan(self, problem: Problem, *, deadline: float, rng: np.random.Generator) -> PlanResult:
        """Plan every present robot from the snapshot `problem` (see the module docstring)."""
        refine = 0.0 if self.interrupted else self.refine
        out = solve_on_lattice(problem, self.name, deadline=deadline, rng=rng, refine=refine)
        if self.interrupted:  # the plans after the interrupt say so too (not refined)
            out.stats["refine_stop"] = "interrupted"
        self.interrupted = out.stats.get("refine_stop") == "interrupted"
        return out


class PrioritizedPlanner(_LatticePlanner):
    """Decoupled: space-time A* in priority order with reservations (incomplete, fast)."""

    name = "prioritized"


class LacamPlanner(_LatticePlanner):
    """Centralized and complete: LaCAM over joint configurations."""

    name = "lacam"


class HybridPlanner(_LatticePlanner):
    """LaCAM first; then prioritized planning as a candidate that replaces LaCAM's plan when
    shorter, and the plan kept refined (large neighbourhood search) while it keeps improving."""

    name = "hybrid"
