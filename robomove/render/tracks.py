"""Every robot's position at a time, for all robots at once (numpy, no loop over robots).

`TrackTable` packs the tracks of the named robots into flat arrays: the key of a breakpoint
is ``robot * stride + time`` with `stride` larger than any time span, so one
``searchsorted`` finds, for every robot, the piece of its track holding time `t`.
`at(t)` returns who is present, where (linear interpolation between breakpoints, as
`robomove.trajectory.Track.position`) and who is moving (the piece's ends differ).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robomove.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Positions:
    """All robots at one time: `present`, top-left corner `x`, `y`, and `moving`."""

    present: BoolArray
    x: FloatArray
    y: FloatArray
    moving: BoolArray


class TrackTable:
    """The tracks of `names` (in that order) of a trajectory, ready for `at(t)`.

    >>> from robomove.trajectory import Track
    >>> tr = Trajectory({"a": Track("a", [0.0, 2.0], [[0.0, 0.0], [10.0, 0.0]]),
    ...                  "b": Track("b", [1.0], [[5.0, 5.0]], left=3.0)}, {}, 4.0)
    >>> p = TrackTable(tr, ["a", "b", "c"]).at(1.0)
    >>> p.present.tolist(), p.x.tolist(), p.moving.tolist()
    ([True, True, False], [5.0, 5.0, 0.0], [True, False, False])
    """

    def __init__(self, trajectory: Trajectory, names: Sequence[str]) -> None:
        n = len(names)
        self.n = n
        times, xs, ys, owners = [], [], [], []
        self.entered = np.full(n, np.inf)
        self.left = np.full(n, np.inf)
        for i, name in enumerate(names):
            track = trajectory.tracks.get(name)
            if track is None or not len(track.times):
                continue
            self.entered[i] = track.times[0]
            if track.left is not None:
                self.left[i] = track.left
            times.append(track.times)
            xs.append(track.xy[:, 0])
            ys.append(track.xy[:, 1])
            owners.append(np.full(len(track.times), i))
        if times:
            t = np.concatenate(times)
            span = float(np.max(np.abs(t))) if len(t) else 0.0
            self._x = np.concatenate(xs)
            self._y = np.concatenate(ys)
            owner = np.concatenate(owners)
        else:
            t = np.zeros(0)
            span = 0.0
            self._x = self._y = np.zeros(0)
            owner = np.zeros(0, dtype=np.intp)
        self.stride = 4.0 * (span + 1.0)
        self._t = t
        self._key = owner * self.stride + t
        # first and last breakpoint of each robot (-1 when it has none)
        self._first = np.full(n, -1, dtype=np.intp)
        self._last = np.full(n, -1, dtype=np.intp)
        if len(owner):
            ids, first = np.unique(owner, return_index=True)
            counts = np.bincount(owner, minlength=n)[ids]
            self._first[ids] = first
            self._last[ids] = first + counts - 1

    def at(self, t: float) -> Positions:
        """Every robot at time `t` (absent robots get x = y = 0 and present False)."""
        has = self._first >= 0
        present = has & (self.entered <= t) & (t < self.left)
        x = np.zeros(self.n)
        y = np.zeros(self.n)
        moving = np.zeros(self.n, dtype=np.bool_)
        idx = np.flatnonzero(present)
        if not len(idx):
            return Positions(present, x, y, moving)
        k = np.searchsorted(self._key, idx * self.stride + t, side="right")  # first after t
        k = np.minimum(k, self._last[idx] + 1)
        after = np.minimum(k, self._last[idx])
        before = np.maximum(k - 1, self._first[idx])
        ta, tb = self._t[before], self._t[after]
        span = tb - ta
        u = np.where(span > 0, (t - ta) / np.where(span > 0, span, 1.0), 0.0)
        u = np.clip(u, 0.0, 1.0)
        xa, xb, ya, yb = self._x[before], self._x[after], self._y[before], self._y[after]
        x[idx] = xa + (xb - xa) * u
        y[idx] = ya + (yb - ya) * u
        moving[idx] = (after != before) & ((xa != xb) | (ya != yb))
        return Positions(present, x, y, moving)
