"""Straight moves cut into pieces that start and end on lattice positions.

The simulator replans at events from where each moving robot ends its current piece; the
lattice planners join such a position to the lattice, which is only certain to work on a
lattice position. So every piece the any-angle motion hands back ends on the lattice (or on
the robot's own off-lattice start or goal, where the lattice plan itself ends its legs), and
lasts at most `steps` lattice steps along either axis, so that an event waits at most that
long for a robot to finish its piece. A move between two lattice positions becomes the
lattice positions nearest to the points at equal fractions of the way: the polyline stays
within half a pitch of the straight line and, under the per-axis speed rule, takes exactly
as long whenever no piece's minor axis outgrows its major one by rounding.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

__all__ = ["lattice_polyline", "on_lattice"]


def on_lattice(p: FloatArray, pitch: float) -> bool:
    """Whether `p` is a lattice position (multiples of `pitch`, up to rounding noise).

    >>> import numpy as np
    >>> on_lattice(np.array([40.0, 60.0]), 20), on_lattice(np.array([40.0, 65.0]), 20)
    (True, False)
    """
    return _on(float(p[0]), pitch) and _on(float(p[1]), pitch)


def _on(v: float, pitch: float) -> bool:
    k = v / pitch
    return abs(k - math.floor(k + 0.5)) <= 1e-9


def lattice_polyline(
    pts: FloatArray, pitch: float, steps: int, allowed: set[tuple[float, float]]
) -> FloatArray | None:
    """The polyline `pts` with every segment between lattice positions cut into lattice
    pieces of at most `steps` pitches per axis; a segment with an end off the lattice is kept
    whole when that end is in `allowed`, else the answer is None.

    >>> import numpy as np
    >>> lattice_polyline(np.array([[0.0, 0.0], [100.0, 40.0]]), 20, 2, set()).tolist()
    [[0.0, 0.0], [40.0, 20.0], [60.0, 20.0], [100.0, 40.0]]
    >>> lattice_polyline(np.array([[0.0, 0.0], [30.0, 0.0]]), 20, 2, set()) is None
    True
    """
    corners = [(float(x), float(y)) for x, y in np.asarray(pts, dtype=np.float64).tolist()]
    out = [corners[0]]
    for (ax, ay), (bx, by) in itertools.pairwise(corners):
        a_on = _on(ax, pitch) and _on(ay, pitch)
        b_on = _on(bx, pitch) and _on(by, pitch)
        if not (a_on and b_on):
            if (not a_on and (ax, ay) not in allowed) or (not b_on and (bx, by) not in allowed):
                return None
            out.append((bx, by))
            continue
        kax, kay = math.floor(ax / pitch + 0.5), math.floor(ay / pitch + 0.5)
        kbx, kby = math.floor(bx / pitch + 0.5), math.floor(by / pitch + 0.5)
        dx, dy = kbx - kax, kby - kay
        n = max(1, math.ceil(max(abs(dx), abs(dy)) / steps - 1e-9))
        for j in range(1, n + 1):
            out.append(
                (
                    math.floor(kax + dx * j / n + 0.5) * pitch,
                    math.floor(kay + dy * j / n + 0.5) * pitch,
                )
            )
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)
