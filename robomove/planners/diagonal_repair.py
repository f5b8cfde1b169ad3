"""Repairing the diagonal plan at an event: keep the robots whose plan still holds, plan the
others around them.

`DiagonalFirst` (robomove.planners.diagonal) remembers its last diagonal answer as a
`DiagonalAnswer`: the time of its row 0, the seconds of a row, and each robot's lattice cells
row by row with its track. At a later plan of the same run (time T) robot r keeps its
remaining plan when

- it was in the answer before, every robot moves one row per move (one speed) and the row
  lasts as long as before,
- the problem's state of r lies on its earlier track (its position at its ``ready``, a lattice
  position, at T or at a row's time), and
- every cell of its remaining plan is a node of the lattice standing now, each step a move of
  its octile graph and the last leg to an off-lattice goal clear (so it meets no wall or block
  added meanwhile).

The answer also holds the tracks handed back for it (`DiagonalAnswer.handed`: its own, or
the ones a wrapper improved, robomove.anyangle), which are what the robots follow. When they
are known a robot keeps only what it follows: its rows as above when they are its handed-back
track from its ``ready`` on, else that track itself when it still holds (it passes through
the problem's state and its swept square meets no wall or block standing now). A robot kept
off its rows closes to every other robot's step the tiles each piece of its track (between
two breakpoints) sweeps, over every row the piece overlaps, and the tiles of its square at
its end from the row it gets there on (`_Repair._reserve_track`), so a replanned robot can
neither meet it nor be met when an event stops each robot at the end of its piece. Two
robots' goal protections on one tile merge (robomove.mapf.footprints.FootprintTable.park).

The others (added robots, robots whose plan meets a new wall or block, robots that left the
plan before and whose track no longer holds) are replanned; so is every kept robot of lower
priority than one of them, so that priorities stay honoured. The replanned robots stand where
they are until the first row at or after the latest ``ready``, then are planned one after
another (priorities first, then the shortest trips) by the space-time search of
robomove.mapf.octile_search around the kept robots' remaining steps (robomove.mapf.footprints),
under one count of work as in robomove.mapf.octile_prioritized; a last leg to an off-lattice
goal starts at the row the table holds its tiles from. Until their ready the robots finish
the piece they are on: a kept robot's steps must not meet a replanned one standing, and a
replanned robot finishing its move must not sweep over another replanned one standing
(`_Repair._flights_meet`); the moves until the readies are the earlier plan's, clean. When a
replanned robot finds no path, the kept robots with a step over a tile of its first moves
(from the plan's start to the end of its guard) are replanned with it, at most `_ROUNDS`
times. When a replanned robot gets to its goal and must leave it again for kept robots
whose steps cross its goal later, a second repair replans those robots too, from the robots
the first kept, and the one with the lower sum of arrival times is taken (`_Repair.run`).
The repair gives up (the caller plans from scratch) when no robot keeps its plan, the rows
changed, a replanned robot cannot stand where it is (what meets it there is no kept robot's
step, or another replanned robot finishing its move, or a move the answer does not know), a
replanned robot is off the lattice or a search still finds no path.

The rule reads only the problem and the answer before, so a run from scratch, where the same
answers come one after another, reaches the same plan.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from robomove.errors import PlanningError
from robomove.geometry import swept_square_meets_rect
from robomove.mapf.distances import DistanceTimeout
from robomove.mapf.footprints import FootprintTable
from robomove.mapf.octile import WAIT
from robomove.mapf.octile_conflict import ratio_of
from robomove.mapf.octile_prioritized import OctileOptions
from robomove.mapf.octile_search import SearchTimeout, Work, octile_path
from robomove.mapf.orders import shortest_first
from robomove.model import Point
from robomove.planners.base import PlanResult, Problem
from robomove.planners.execute import compress
from robomove.planners.roadmap import Lattice, build_lattice

FloatArray = npt.NDArray[np.float64]
Track = tuple[FloatArray, FloatArray]
Cell = tuple[int, int]
# a reserved step of robomove.mapf.footprints.FootprintTable (agent, node, direction, first
# tick, ticks), and a parked tile's (agent, from step, exact rule)
Entry = tuple[int, int, int, int, int]
Park = tuple[int, int, bool]
# each robot's goal node, node at its ready, off-lattice goal and tiles held (`_Repair.frame`)
_Frame = tuple[list[int], list[int], list[Point | None], list[tuple[int, ...]]]

__all__ = ["DiagonalAnswer", "RobotPlan", "answer_from_tracks", "answer_of", "repair_diagonal"]

# how far (px, s, rows) a state may be from the earlier plan and still be on it
_ON = 1e-6
# how many times a failed repair lets the kept robots round the robot that found no path be
# replanned with it before it gives up
_ROUNDS = 8


@dataclass(frozen=True, eq=False)
class RobotPlan:
    """One robot's diagonal plan: its lattice cell (multiples of the pitch) at each row from
    row `first` on, ending on its goal for good, and its track (a kept plan is the same
    object in the answer after)."""

    first: int
    cells: tuple[Cell, ...]
    track: Track

    def cell_at(self, row: int) -> Cell:
        """The robot's cell at `row` (its first before, its last after the end); a plan
        without rows (`cells` empty: a kept track off the rows) has none."""
        k = min(max(row - self.first, 0), len(self.cells) - 1)
        return self.cells[k]


@dataclass(frozen=True)
class DiagonalAnswer:
    """A diagonal plan made with one speed for everyone: row k at ``origin + k * row``;
    `handed` the tracks handed back for that plan (what the robots follow: a wrapper may
    have improved them, robomove.anyangle; None: unknown, the robots' own tracks)."""

    origin: float
    row: float
    robots: dict[str, RobotPlan]
    handed: dict[str, Track] | None = None


def _row_of(answer: DiagonalAnswer, t: float) -> float:
    return (t - answer.origin) / answer.row


def _cells(lattice: Lattice, path: list[int]) -> tuple[Cell, ...]:
    """The lattice multiples of `path`'s nodes, the repeats at its end dropped."""
    end = len(path)
    while end > 1 and path[end - 1] == path[end - 2]:
        end -= 1
    out = []
    for v in path[:end]:
        out.append(lattice.nearest_cell(lattice.position(v)))
    return tuple(out)


def answer_of(
    lattice: Lattice,
    names: list[str],
    paths: npt.NDArray[np.int64],
    tracks: dict[str, Track],
    origin: float,
    row: float,
) -> DiagonalAnswer:
    """The `DiagonalAnswer` of a plan whose rows `paths` start at `origin`."""
    robots = {
        name: RobotPlan(0, _cells(lattice, paths[:, i].tolist()), tracks[name])
        for i, name in enumerate(names)
    }
    return DiagonalAnswer(origin, row, robots)


def answer_from_tracks(
    problem: Problem, tracks: dict[str, Track], lattice: Lattice, row: float
) -> DiagonalAnswer:
    """The answer of a plan given only as tracks (the wrapped 4-connected planner's), for the
    robots whose track is a lattice plan in rows of `row` seconds from the latest ``ready``:
    standing until then, every breakpoint at a row's time on a lattice position, but for a
    last leg to an off-lattice goal. The other robots are left out (a repair replans them)."""
    t1 = max([problem.time, *(st.ready for st in problem.robots)])
    robots: dict[str, RobotPlan] = {}
    for st in problem.robots:
        track = tracks.get(st.robot.name)
        if track is None:
            continue
        cells = _rows_of(track, lattice, t1, row, st.robot.goal)
        if cells is not None:
            robots[st.robot.name] = RobotPlan(0, cells, track)
    return DiagonalAnswer(t1, row, robots)


def _rows_of(
    track: Track, lattice: Lattice, t1: float, row: float, goal: Point
) -> tuple[Cell, ...] | None:
    """The cells of `track` row by row from `t1` (`answer_from_tracks`), or None."""
    times, xy = track
    if len(times) and lattice.node_at(goal) < 0 and tuple(xy[-1]) == tuple(goal):
        times, xy = times[:-1], xy[:-1]  # the last leg off the lattice
    if not len(times):
        return None
    before = times < t1 - _ON
    if np.any(xy[before] != xy[0]):
        return None
    rows = (times[~before] - t1) / row
    if np.any(np.abs(rows - np.round(rows)) > _ON):
        return None
    end = round(float(rows[-1])) if len(rows) else 0
    cells: list[Cell] = []
    for k in range(end + 1):
        p = _position((times, xy), t1 + k * row)
        v = lattice.node_at(p)
        if v < 0:
            return None
        cells.append(lattice.nearest_cell(lattice.position(v)))
    while len(cells) > 1 and cells[-1] == cells[-2]:
        cells.pop()
    return tuple(cells)


def _position(track: Track, t: float) -> Point:
    times, xy = track
    return (float(np.interp(t, times, xy[:, 0])), float(np.interp(t, times, xy[:, 1])))


def _track_from(track: Track, t: float) -> Track:
    """The track from `t` on (t at or after its start), with a breakpoint at t."""
    times, xy = track
    k = int(np.searchsorted(times, t + _ON, side="right"))
    p = np.asarray([_position(track, t)], dtype=np.float64)
    return np.concatenate([[t], times[k:]]), np.concatenate([p, xy[k:]])


class _Repaired(NamedTuple):
    """A repair made: the answer `_Repair.run` gives, and the other robots whose steps made a
    replanned robot leave its goal (`_Repair._goal_passers`)."""

    answer: tuple[PlanResult, str, DiagonalAnswer]
    passers: set[int]


class _Repair:
    """The state of one repair (module docstring); `run` does it."""

    def __init__(self, problem: Problem, before: DiagonalAnswer, deadline: float) -> None:
        self.problem = problem
        self.before = before
        self.deadline = deadline
        sc = problem.scenario
        self.lattice = build_lattice(sc, problem.walls, problem.blocks)
        from robomove.planners.diagonal import _octile

        self.graph = _octile(self.lattice)
        self.states = problem.robots
        self.n = len(self.states)
        # the frame: row 0 of the repair is the answer's row at or before T
        self.k0 = math.floor(_row_of(before, problem.time) + _ON)
        t1 = max([problem.time, *(st.ready for st in self.states)])
        self.start = math.ceil(_row_of(before, t1) - _ON) - self.k0
        # the robots kept off their rows: their tracks handed back, whole and from their ready
        self.whole: dict[int, Track] = {}
        self.follow: dict[int, Track] = {}
        self.closed: dict[int, tuple[list[tuple[int, int, int]], list[int], int]] = {}
        # what each kept robot enters in a table (`_entered`), and the table it is worked
        # out in
        self.entered: dict[
            int, tuple[list[tuple[int, Entry]], list[tuple[int, Park]], list[tuple[int, int]]]
        ] = {}
        self.scratch: FootprintTable | None = None
        self.built = False
        self.rounds = 0

    def node(self, cell: Cell) -> int:
        """The node at lattice multiples `cell`, or -1 (`Lattice.node_of_cell`)."""
        index, lat = self._index(), self.lattice
        r, c = cell[1] - lat.ky0, cell[0] - lat.kx0
        if 0 <= r < len(index) and 0 <= c < len(index[r]):
            return index[r][c]
        return -1

    def kept_path(self, i: int) -> list[int] | None:
        """Robot i's remaining plan as nodes from row 0 of the frame, when it still holds."""
        st = self.states[i]
        plan = self.before.robots.get(st.robot.name)
        if plan is None or not plan.cells:
            return None
        ready_row = _row_of(self.before, st.ready)
        resting = st.ready <= self.problem.time + _ON
        if not resting and abs(ready_row - round(ready_row)) > _ON:
            return None
        if math.dist(_position(plan.track, st.ready), st.position) > _ON:
            return None
        end = max(plan.first + len(plan.cells) - 1, self.k0)
        path = [self.node(plan.cell_at(k)) for k in range(self.k0, end + 1)]
        if min(path) < 0:
            return None
        if path[-1] != self.lattice.node_at(st.robot.goal) and not self._last_leg_clear(i, path):
            return None
        nbr = self._neighbors()
        for u, w in itertools.pairwise(path):
            if u != w and w not in nbr[u]:
                return None
        return path

    def _neighbors(self) -> list[list[int]]:
        """The octile graph's neighbour rows as lists, cached on the graph."""
        graph = self.graph
        rows: list[list[int]] = graph.cached("neighbors_list", list, graph.neighbors.tolist)
        return rows

    def _last_leg_clear(self, i: int, path: list[int]) -> bool:
        goal = self.states[i].robot.goal
        if self.lattice.node_at(goal) >= 0:
            return False  # a goal on the lattice the plan does not end on
        return self.lattice.leg_clear(self.lattice.position(path[-1]), goal)

    def kept(self) -> dict[int, list[int] | None]:
        """The robots that keep their plans: their remaining rows as nodes from row 0, or
        None for a robot that follows its track handed back (`followed`) off its rows. When
        the tracks handed back are known, a robot keeps only what it follows: its rows when
        they are its track from its ready on, else that track when it holds."""
        if self.before.handed is None:
            return {i: p for i in range(self.n) if (p := self.kept_path(i)) is not None}
        kept: dict[int, list[int] | None] = {}
        for i, rest in self._followed().items():
            path = self.kept_path(i) if self._on_rows(i, rest) else None
            kept[i] = path
            if path is None:
                self.follow[i] = rest
        return kept

    def _followed(self) -> dict[int, Track]:
        """Each robot's track handed back before, from its ready on, where it still holds:
        it passes through the problem's state and its sweep meets no wall or block standing
        now (all judged in one go)."""
        from robomove.anyangle.planner import standing_world

        handed = self.before.handed
        assert handed is not None
        out: dict[int, Track] = {}
        for i, st in enumerate(self.states):
            track = handed.get(st.robot.name)
            if track is None or float(track[0][0]) > st.ready + _ON:
                continue
            rest = _track_from(track, st.ready)
            if math.dist((float(rest[1][0][0]), float(rest[1][0][1])), st.position) > _ON:
                continue
            out[i] = rest
            self.whole[i] = track
        if out:
            # each move, and the square where the track ends (a robot at rest has no move)
            pb = self.problem
            world = standing_world(pb.scenario, pb.walls, pb.blocks)
            ids = list(out)
            p0 = np.concatenate([out[i][1] for i in ids])
            p1 = np.concatenate([np.concatenate([out[i][1][1:], out[i][1][-1:]]) for i in ids])
            ends = np.cumsum([len(out[i][1]) for i in ids])
            clear = np.split(world.clear(p0, p1), ends[:-1])
            for i, ok in zip(ids, clear, strict=True):
                if not bool(ok.all()):
                    del out[i]
        return out

    def _on_rows(self, i: int, rest: Track) -> bool:
        """Whether robot i's track `rest` (handed back, from its ready on) is its rows'."""
        st = self.states[i]
        plan = self.before.robots.get(st.robot.name)
        if plan is None or not plan.cells:
            return False
        handed = self.before.handed
        if handed is not None and handed.get(st.robot.name) is plan.track:
            return True
        rows = _track_from(plan.track, st.ready)
        return bool(np.array_equal(rows[0], rest[0]) and np.array_equal(rows[1], rest[1]))

    def frame(self) -> _Frame | str:
        """Each robot's goal node, the node it stands on at its ready (-1: off the lattice),
        its off-lattice goal (None: on the lattice) and the tiles its last leg holds; or why
        there is no repair."""
        from robomove.planners.diagonal import _base_speed, leg_tiles, tick_counts

        states, lattice = self.states, self.lattice
        speeds = [st.speed for st in states]
        if max(tick_counts(speeds)) != 1:
            return "no repair: robots of several speeds"
        if abs(lattice.pitch / _base_speed(speeds) - self.before.row) > _ON or self.k0 < 0:
            return "no repair: the rows changed"
        try:
            goals = [lattice.anchor(st.robot.name, st.robot.goal, "goal") for st in states]
        except PlanningError:
            return "no repair: a goal the lattice cannot join"
        here = [lattice.node_at(st.position) for st in states]
        targets = [None if lattice.node_at(st.robot.goal) >= 0 else st.robot.goal for st in states]
        held = [
            () if p is None else leg_tiles(lattice, v, p)
            for v, p in zip(goals, targets, strict=True)
        ]
        return goals, here, targets, held

    def run(self) -> tuple[PlanResult | None, str, DiagonalAnswer | None]:
        frame = self.frame()
        if isinstance(frame, str):
            return None, frame, None
        goals, here, targets, held = frame
        kept = self.kept()
        first = self._rounds(kept, here, goals, held, targets)
        if isinstance(first, str):
            return None, first, None
        passers = first.passers & kept.keys()
        if not passers:
            return first.answer
        # kept robots that cross a replanned robot's goal after it got there are replanned
        # with it once: a second repair from the robots the first kept, less those; the one
        # with the lower sum of arrival times is taken (ties: the first)
        second = self._rounds(
            {i: p for i, p in kept.items() if i not in passers}, here, goals, held, targets
        )
        if isinstance(second, str) or self._total(second) >= self._total(first):
            return first.answer
        return second.answer

    def _total(self, repaired: _Repaired) -> float:
        """The sum of arrival times of a repair's plan."""
        from robomove.planners.diagonal import arrival_sum

        return arrival_sum(self.problem, repaired.answer[0].tracks)

    def _rounds(
        self,
        kept: dict[int, list[int] | None],
        here: list[int],
        goals: list[int],
        held: list[tuple[int, ...]],
        targets: list[Point | None],
    ) -> _Repaired | str:
        """The repair keeping at most `kept` (the dict is changed), with up to `_ROUNDS`
        rounds; or why there is none."""
        self.built = False
        for rounds in range(1, _ROUNDS + 1):
            self.rounds = rounds
            settled = self._settle(kept, here, held)
            if isinstance(settled, str):
                return settled
            fresh, table = settled
            if not fresh:
                return _Repaired(self._result(kept, dict(kept), targets, fresh), set())
            found, failed = self._plan(fresh, here, goals, held, table)
            if found is not None:
                answer = self._result(kept, {**kept, **found}, targets, fresh)
                return _Repaired(answer, self._goal_passers(found, goals, held, table))
            # the kept robots round the one that found no path, as it starts, go with it
            blockers = self._blockers(table, failed, here[failed]) & kept.keys()
            if failed < 0 or not blockers:
                break
            for j in blockers:
                del kept[j]
        return "no repair: a replanned robot found no path"

    def _goal_passers(
        self,
        found: dict[int, list[int]],
        goals: list[int],
        held: list[tuple[int, ...]],
        table: FootprintTable,
    ) -> set[int]:
        """The robots with a step over a replanned robot's goal tiles between the row it first
        gets to its goal and the row it gets there to stay (it had to leave for them)."""
        nv, steps = table.nv, table.steps
        out: set[int] = set()
        for i, path in found.items():
            goal = goals[i]
            if goal not in path:
                continue
            first = path.index(goal)
            final = len(path) - 1
            while final > 0 and path[final - 1] == goal:
                final -= 1
            for t in range(first, final):
                for tile in (goal, *held[i]):
                    out.update(e[0] for e in steps.get(t * nv + tile, ()) if e[0] != i)
        return out

    def _settle(
        self, kept: dict[int, list[int] | None], here: list[int], held: list[tuple[int, ...]]
    ) -> tuple[list[int], FootprintTable] | str:
        """Drop from `kept` what priorities and the replanned robots' standing rule out; the
        replanned robots and the table of the kept ones, or why there is no repair."""
        while True:
            fresh = self._honour_priorities(kept)
            if not kept:
                return "no repair: no robot keeps its plan"
            # a replanned robot must stand on a node (before its standing is judged there)
            if any(here[i] < 0 for i in fresh):
                return "no repair: a robot off the lattice"
            flights = self._flights_meet(fresh)
            if flights:
                return flights
            table = self.table(kept, here, held)
            # the replanned robots stand where they are until the plan starts: a kept robot
            # whose steps meet one standing is replanned too
            met = {j for i in fresh for j in self._standing_meets(table, i, here[i])}
            if not met:
                return fresh, table
            if not met <= kept.keys():
                return "no repair: a replanned robot cannot stand where it is"
            for j in met:
                del kept[j]

    def _flight(self, i: int) -> Track | None:
        """The track robot i follows until its ready (handed back, else its rows'), when it
        is known and ends its piece where the problem says."""
        st = self.states[i]
        handed = self.before.handed or {}
        plan = self.before.robots.get(st.robot.name)
        track = handed.get(st.robot.name) or (plan.track if plan is not None else None)
        if track is None or math.dist(_position(track, st.ready), st.position) > _ON:
            return None
        return track

    def _flights_meet(self, fresh: list[int]) -> str:
        """Why the replanned robots cannot stand where they are, judged among themselves: one
        still finishing its move (from T to its ready, a single piece) must not sweep over
        another standing at its ready position (from that ready on, until the plan starts,
        after every ready). The kept robots are judged by the table (`_standing_meets`); two
        moves before the readies are the earlier plan's, clean. "" when none meets."""
        now, size = self.problem.time, self.lattice.size
        for i in fresh:
            st = self.states[i]
            if st.ready <= now + _ON:
                continue
            track = self._flight(i)
            if track is None:
                return "no repair: a replanned robot finishes a move the answer does not know"
            for j in fresh:
                other = self.states[j]
                since = max(now, other.ready)
                if j == i or since >= st.ready - _ON:
                    continue
                x, y = other.position
                box = (x, y, x + size, y + size)
                if swept_square_meets_rect(_position(track, since), st.position, size, box):
                    return "no repair: a replanned robot's move meets another standing"
        return ""

    def _blockers(self, table: FootprintTable, i: int, v: int) -> set[int]:
        """The robots with a step over a tile of robot i's moves out of v (or parked there)
        from the plan's start to the end of its guard."""
        out: set[int] = set()
        steps, nv = table.steps, table.nv
        for _d, _w, tiles in table.moves[v]:
            for tile in tiles:
                for t in range(self.start, self.start + OctileOptions().guard + 1):
                    out.update(e[0] for e in steps.get(t * nv + tile, ()))
                out.update(table.parked_by(tile))
        out.discard(i)
        return out

    def _honour_priorities(self, kept: dict[int, list[int] | None]) -> list[int]:
        """Drop from `kept` every robot of lower priority than one not in it; the others."""
        fresh = [i for i in range(self.n) if i not in kept]
        top = max((self.states[i].robot.priority for i in fresh), default=None)
        if top is not None:
            for i in list(kept):
                if self.states[i].robot.priority < top:
                    del kept[i]
        return [i for i in range(self.n) if i not in kept]

    def table(
        self, kept: dict[int, list[int] | None], here: list[int], held: list[tuple[int, ...]]
    ) -> FootprintTable:
        """The kept robots' remaining steps (`_reserve_track` for those off their rows); a
        replanned robot's start stays closed to those planned before it a little longer than
        it stands there (as robomove.mapf.octile_prioritized guards the starts)."""
        guard = self.start + OctileOptions().guard
        lattice = self.lattice
        table = FootprintTable(self.graph, ratio_of(lattice.size, lattice.pitch), here, guard)
        steps, last = table.steps, table.last
        # the first table is entered directly (most repairs need no other); the later ones
        # from what each robot enters, worked out once
        first, self.built = not self.built, True
        for i, path in kept.items():
            gd = table.guard_until.get(here[i])
            if gd is not None and gd[0] == i:
                del table.guard_until[here[i]]
            if first:
                if path is None:
                    self._reserve_track(table, i)
                else:
                    table.reserve(i, path, held[i])
                continue
            entries, parks, tops = self._entered(i, path, held[i])
            for key, entry in entries:
                steps.setdefault(key, []).append(entry)
            for tile, top in tops:
                if top > last[tile]:
                    last[tile] = top
            # merged with what the others park there (`FootprintTable.park`)
            for tile, (j, step, exact) in parks:
                table.park(j, tile, step, exact=exact)
        return table

    def _entered(
        self, i: int, path: list[int] | None, held: tuple[int, ...]
    ) -> tuple[list[tuple[int, Entry]], list[tuple[int, Park]], list[tuple[int, int]]]:
        """What reserving kept robot i enters in a table (its steps by key, its parked
        tiles, the latest step over each tile), worked out once per repair: the rounds
        build their tables again from these."""
        cached = self.entered.get(i)
        if cached is not None:
            return cached
        scratch = self.scratch
        if scratch is None:
            lattice = self.lattice
            ratio = ratio_of(lattice.size, lattice.pitch)
            scratch = self.scratch = FootprintTable(self.graph, ratio, [], 0)
        scratch.steps, scratch.parked, scratch.owners = {}, {}, {}
        if path is None:
            self._reserve_track(scratch, i)
        else:
            scratch.reserve(i, path, held)
        nv = scratch.nv
        tops: dict[int, int] = {}
        for key in scratch.steps:
            tile, tau = key % nv, key // nv
            if tau > tops.get(tile, -1):
                tops[tile] = tau
        cached = (
            [(key, e) for key, es in scratch.steps.items() for e in es],
            list(scratch.parked.items()),
            list(tops.items()),
        )
        self.entered[i] = cached
        return cached

    def _reserve_track(self, table: FootprintTable, i: int) -> None:
        """Enter robot i's track handed back, from T on, as tiles closed to every step: each
        piece (between two breakpoints) closes the tiles its swept square reaches over every
        row it overlaps, and the robot's square at its end closes its tiles from the row it
        gets there on (`parked`, no exact rule). So a step of another robot over those rows
        shares no tile with that piece: the squares cannot meet, nor when an event stops
        each robot at the end of its piece, since the tiles of a step include where it ends
        and the piece's end is closed over all of its rows."""
        closed = self.closed.get(i)
        if closed is None:
            closed = self.closed[i] = self._closures(i)
        spans, ends, end = closed
        for tile, lo, hi in spans:
            table.close(i, tile, lo, hi)
        # merged with another robot's goal protection on the same tile, never replacing it
        for tile in ends:
            table.park(i, tile, end, exact=False)

    def _closures(self, i: int) -> tuple[list[tuple[int, int, int]], list[int], int]:
        """What `_reserve_track` enters for robot i: (tile, first row, last row) of each
        piece's tiles, the tiles of its square at its end and the row from which they are
        closed (rows from row 0 of the frame)."""
        times, xy = self.whole[i]
        t0 = self.before.origin + self.k0 * self.before.row
        row, pitch, size = self.before.row, self.lattice.pitch, self.lattice.size
        now = self.problem.time
        ts, ps = times.tolist(), xy.tolist()
        spans: list[tuple[int, int, int]] = []
        for k in range(len(ts) - 1):
            a, b = max(ts[k], now), ts[k + 1]
            if b <= a:
                continue
            lo = math.floor((a - t0) / row + _ON)
            hi = max(lo, math.ceil((b - t0) / row - _ON) - 1)
            (x0, y0), (x1, y1) = ps[k], ps[k + 1]
            box = (min(x0, x1), min(y0, y1), max(x0, x1) + size, max(y0, y1) + size)
            for tile in self._tiles(box, pitch):
                spans.append((tile, lo, hi))
        x, y = ps[-1]
        ends = self._tiles((x, y, x + size, y + size), pitch)
        end = max(0, math.floor((ts[-1] - t0) / row + _ON))
        return spans, ends, end

    def _tiles(self, box: tuple[float, float, float, float], pitch: float) -> list[int]:
        """The lattice nodes whose tiles (the pitch-squares whose top-left corner is the
        node) the box (x0, y0, x1, y1) reaches with positive area."""
        lat = self.lattice
        index = self._index()
        rows, cols = len(index), len(index[0]) if index else 0
        c0 = max(math.floor(box[0] / pitch + _ON) - lat.kx0, 0)
        c1 = min(math.ceil(box[2] / pitch - _ON) - lat.kx0, cols)
        r0 = max(math.floor(box[1] / pitch + _ON) - lat.ky0, 0)
        r1 = min(math.ceil(box[3] / pitch - _ON) - lat.ky0, rows)
        return [v for r in range(r0, r1) for v in index[r][c0:c1] if v >= 0]

    def _index(self) -> list[list[int]]:
        """The lattice's node index (row, column) as lists, cached on its graph."""
        graph = self.lattice.graph
        index: list[list[int]] = graph.cached("index_list", list, graph.index.tolist)
        return index

    def _standing_meets(self, table: FootprintTable, i: int, v: int) -> set[int]:
        """The robots whose reserved steps meet robot i standing at v from row 0 until the
        plan starts (all robots with a step over v then, when one does; -1 when what meets
        it is no robot's step)."""
        out: set[int] = set()
        for t in range(self.start):
            if table.blocked(i, v, WAIT, (v,), t):
                found = {e[0] for e in table.steps.get(t * table.nv + v, ())}
                found.update(table.parked_by(v))
                found.discard(i)
                out |= found or {-1}
        return out

    def _plan(
        self,
        fresh: list[int],
        here: list[int],
        goals: list[int],
        held: list[tuple[int, ...]],
        table: FootprintTable,
    ) -> tuple[dict[int, list[int]] | None, int]:
        """The replanned robots' paths from row 0, in priority order around the others; None
        and the robot that found no path (-1: none in particular) when there is none."""
        from robomove.planners.diagonal import goal_distances

        opts = OctileOptions()
        try:
            dist = goal_distances(self.graph, [goals[i] for i in fresh], deadline=self.deadline)
        except DistanceTimeout:
            return None, -1
        starts = np.asarray([here[i] for i in fresh], dtype=np.int64)
        d0 = dist[np.arange(len(fresh)), starts]
        if np.any(d0 < 0):
            return None, -1
        prio = [self.states[i].robot.priority for i in fresh]
        order = shortest_first(starts, dist, prio)
        work = Work(opts.work * (int(d0.sum()) + 10 * len(fresh)))
        budget = opts.effort * self.graph.num_nodes + 2000
        out: dict[int, list[int]] = {}
        for k in order:
            i = fresh[k]
            try:
                tail = octile_path(
                    table,
                    i,
                    here[i],
                    goals[i],
                    dist[k].tolist(),
                    budget=budget,
                    deadline=self.deadline,
                    held=held[i],
                    work=work,
                    start_tick=self.start,
                )
            except SearchTimeout:
                return None, -1
            if tail is None:
                return None, i
            path = [here[i]] * self.start + tail
            table.reserve(i, path, held[i])
            out[i] = path
        return out, -1

    def _result(
        self,
        kept: dict[int, list[int] | None],
        paths: dict[int, list[int] | None],
        targets: list[Point | None],
        fresh: list[int],
    ) -> tuple[PlanResult, str, DiagonalAnswer]:
        before, lattice = self.before, self.lattice
        tracks: dict[str, Track] = {}
        robots: dict[str, RobotPlan] = {}
        for i, st in enumerate(self.states):
            name = st.robot.name
            path = paths[i]
            if path is None:
                tracks[name] = self.follow[i]
                robots[name] = RobotPlan(self.k0, (), self.follow[i])
            elif i in kept:
                old = before.robots[name]
                tracks[name] = _track_from(old.track, st.ready)
                robots[name] = old
            else:
                track = self._timed(i, path, targets[i])
                tracks[name] = track
                robots[name] = RobotPlan(self.k0, _cells(lattice, path), track)
        ends = [self.k0 + len(p) - 1 for p in paths.values() if p is not None]
        # the kept robots off their rows end where their tracks end (a robot dropped from
        # the kept ones since is planned and counted above)
        ends += [
            math.ceil(_row_of(before, float(self.follow[i][0][-1])) - _ON)
            for i, p in paths.items()
            if p is None
        ]
        stats: dict[str, float | int | str] = {
            "path": "diagonal",
            "lattice_nodes": self.graph.num_nodes,
            "makespan": max(ends),
            "step_seconds": before.row,
            "diagonal_kept": len(kept),
            "diagonal_replanned": len(fresh),
            "diagonal_followed": sum(p is None for p in kept.values()),
            "diagonal_rounds": self.rounds,
        }
        answer = DiagonalAnswer(before.origin, before.row, robots)
        return PlanResult("solved", tracks, stats=stats), "", answer

    def _timed(self, i: int, path: list[int], target: Point | None) -> Track:
        """Robot i's track from its ready: each move over its row, then the last leg."""
        st, lattice, before = self.states[i], self.lattice, self.before
        tb = [st.ready]
        pb = [lattice.position(path[0])]
        for c in range(1, len(path)):
            if path[c] != path[c - 1]:
                t0 = before.origin + (self.k0 + c - 1) * before.row
                if t0 > tb[-1]:
                    tb.append(t0)
                    pb.append(pb[-1])
                tb.append(t0 + before.row)
                pb.append(lattice.position(path[c]))
        if target is not None:
            # the last leg from the row the table holds its tiles from (the path's end, never
            # before the plan starts: robots may still be finishing their moves until then)
            leg = before.origin + (self.k0 + len(path) - 1) * before.row
            if leg > tb[-1] + _ON:
                tb.append(leg)
                pb.append(pb[-1])
            x, y = pb[-1]
            tb.append(tb[-1] + max(abs(target[0] - x), abs(target[1] - y)) / st.speed)
            pb.append(target)
        return compress(np.asarray(tb), np.asarray(pb, dtype=np.float64))


def repair_diagonal(
    problem: Problem, before: DiagonalAnswer, *, deadline: float
) -> tuple[PlanResult | None, str, DiagonalAnswer | None]:
    """The repaired diagonal plan of `problem` after the answer `before` (module docstring),
    with its answer to remember; or None and why no repair was made."""
    return _Repair(problem, before, deadline).run()
