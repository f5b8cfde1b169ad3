"""Which robots keep their improved tracks from the plan before when the world changes.

At an event the lattice planner plans every robot again from where it stands. The plan
handed back before (already improved) still holds for most robots, unless a wall or block
was removed meanwhile (robomove.anyangle.planner then keeps nothing): robot r keeps its
earlier track from its ``ready`` on when

- it was in the plan before and that track passes through the problem's state (its position
  at its ready time),
- the track stays clear of the world standing now (walls and blocks added meanwhile), and
- it reaches the goal no later than the new lattice plan brings it there.

The others take the new lattice plan. A kept track must also be clean against every robot
that takes the lattice plan; where one is not (it meets such a robot, or is unsafe with it
when an event stops everybody), that kept robot takes its lattice track too, and so on until
nothing changes (`keep_tracks`: the least such set, whatever the order of the checks).
Lattice tracks are clean among themselves and kept tracks were clean among themselves, so
the mixed plan is clean. Only the robots that took the lattice plan are improved again. The
rule reads only the problem, the new lattice plan and the plan handed back before, so a run
from scratch and a replay reach the same plan.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robomove.anyangle.clearance import StaticWorld
from robomove.anyangle.motions import MotionTable
from robomove.planners.base import Problem

FloatArray = npt.NDArray[np.float64]
Track = tuple[FloatArray, FloatArray]

__all__ = ["keep_tracks", "track_from"]

# how far (px, s) the problem's state may be from the earlier track and still be on it
_ON = 1e-6


def track_from(times: FloatArray, xy: FloatArray, t: float) -> Track | None:
    """The track from time `t` on, with a breakpoint at `t` (None: it starts later).

    >>> import numpy as np
    >>> t, xy = track_from(np.array([0.0, 2.0, 4.0]), np.array([[0, 0], [40, 0], [40, 40.0]]), 1)
    >>> t.tolist(), xy.tolist()
    ([1.0, 2.0, 4.0], [[20.0, 0.0], [40.0, 0.0], [40.0, 40.0]])
    """
    if t < float(times[0]) - _ON:
        return None
    k = int(np.searchsorted(times, t, side="right"))
    if k >= len(times):
        return np.array([t]), xy[-1:].copy()
    if abs(float(times[k - 1]) - t) <= _ON:
        return np.concatenate([[t], times[k:]]), xy[k - 1 :].copy()
    x = np.interp(t, times, xy[:, 0])
    y = np.interp(t, times, xy[:, 1])
    return np.concatenate([[t], times[k:]]), np.concatenate([[[x, y]], xy[k:]])


def arrival(times: FloatArray, xy: FloatArray) -> float:
    """When the track reaches its final point to stay."""
    away = np.flatnonzero(np.any(xy != xy[-1], axis=1))
    return float(times[int(away[-1]) + 1]) if len(away) else float(times[0])


def _drop_blocked(candidates: dict[str, Track], world: StaticWorld) -> None:
    """Drop the tracks whose sweep meets the standing world (all judged in one go)."""
    names = [n for n, (t, _xy) in candidates.items() if len(t) > 1]
    if not names:
        return
    p0 = np.concatenate([candidates[n][1][:-1] for n in names])
    p1 = np.concatenate([candidates[n][1][1:] for n in names])
    clear = world.clear(p0, p1)
    ends = np.cumsum([len(candidates[n][1]) - 1 for n in names])
    for name, ok in zip(names, np.split(clear, ends[:-1]), strict=True):
        if not bool(ok.all()):
            del candidates[name]


def keep_tracks(
    problem: Problem,
    lattice: dict[str, Track],
    before: dict[str, Track],
    world: StaticWorld,
) -> tuple[dict[str, Track], set[str]]:
    """The plan mixing kept tracks and lattice tracks (module docstring), and the names of
    the robots that take the lattice plan."""
    candidates: dict[str, Track] = {}
    for st in problem.robots:
        name = st.robot.name
        if name not in lattice or name not in before:
            continue
        kept = track_from(*before[name], st.ready)
        if kept is None:
            continue
        t, xy = kept
        if np.abs(xy[0] - np.asarray(st.position)).max() > _ON:
            continue
        if arrival(t, xy) > arrival(*lattice[name]) + _ON:
            continue
        candidates[name] = kept
    _drop_blocked(candidates, world)
    names = [st.robot.name for st in problem.robots if st.robot.name in lattice]
    index = {n: i for i, n in enumerate(names)}
    never = (np.zeros(0), np.zeros((0, 2)))  # nowhere: no pieces
    table = MotionTable([candidates.get(n, never) for n in names], problem.scenario.robot_size)
    fresh = [n for n in names if n not in candidates]
    changed = set(fresh)
    # the table holds the kept tracks only, so each round asks for all the new lattice tracks
    # at once; the robots found take their lattice tracks and are asked for in the next
    while fresh:
        found = table.conflicts_many([lattice[n] for n in fresh])
        fresh = [names[j] for j in sorted(found) if names[j] in candidates]
        for name in fresh:
            del candidates[name]
            table.replace(index[name], *never)
        changed.update(fresh)
    plan = {n: candidates.get(n, lattice[n]) for n in names}
    return plan, changed
