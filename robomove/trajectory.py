"""Trajectory: the one currency every planner produces and the checker judges.

For each robot: when it entered and (if removed) left the workspace, and its motion as
piecewise-linear breakpoints (t, x, y). Between breakpoints the robot moves linearly; waiting
is a piece with zero velocity; after its last breakpoint it stays put until it leaves. For
each named wall or block whose presence events change, the intervals during which it stands.

The JSON form (``robomove-trajectory/1``) is documented in docs/checker.md.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from robomove.errors import Diagnostic, InputFormatError, RobomoveError

FloatArray = npt.NDArray[np.float64]
FORMAT = "robomove-trajectory/1"
Interval = tuple[float, float | None]
GOAL_TOL = 1e-6
"""A robot within this many pixels of its goal on both axes is on it: the one tolerance of
"arrived" (`Track.arrival`), used by the simulator, the results and every view."""


class Track:
    """One robot's motion. ``times[0]`` is the moment it entered; `left` is when it was removed.

    `times` and `xy` accept anything array-like and are stored as float64 arrays of shapes
    (k,) and (k, 2).
    """

    __slots__ = ("left", "name", "times", "xy")

    def __init__(
        self, name: str, times: npt.ArrayLike, xy: npt.ArrayLike, left: float | None = None
    ) -> None:
        self.name = name
        self.times: FloatArray = np.asarray(times, dtype=np.float64).reshape(-1)
        self.xy: FloatArray = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        self.left = left
        if len(self.times) != len(self.xy):
            raise ValueError(
                f"track {self.name}: {len(self.times)} times but {len(self.xy)} points"
            )

    def __repr__(self) -> str:
        return f"Track({self.name!r}, {len(self.times)} breakpoints, left={self.left!r})"

    @property
    def entered(self) -> float | None:
        return float(self.times[0]) if len(self.times) else None

    @property
    def end(self) -> float:
        """Time of the last breakpoint."""
        return float(self.times[-1]) if len(self.times) else math.nan

    def position(self, t: float) -> tuple[float, float] | None:
        """Where the robot is at time `t`, or None when it is not in the workspace."""
        if not len(self.times) or t < self.times[0] or (self.left is not None and t >= self.left):
            return None
        x = float(np.interp(t, self.times, self.xy[:, 0]))
        y = float(np.interp(t, self.times, self.xy[:, 1]))
        return (x, y)

    def arrival(self, goal: tuple[float, float]) -> float | None:
        """When the robot reached `goal` to stay there until the end (`GOAL_TOL` on both axes).

        The one definition of "arrived": from that breakpoint on, every breakpoint of the track
        is on the goal. None when it was removed (a removed robot never counts as arrived),
        has no breakpoints, or does not end on `goal`.

        >>> Track("a", [0, 2, 5], [(0, 0), (40, 0), (40, 0)]).arrival((40.0, 0.0))
        2.0
        >>> Track("a", [0, 2], [(0, 0), (40, 0.0000005)]).arrival((40.0, 0.0))  # within it
        2.0
        >>> Track("a", [0, 2], [(0, 0), (40, 0.00001)]).arrival((40.0, 0.0)) is None
        True
        >>> Track("a", [0, 2], [(40, 0), (40, 0)], left=3.0).arrival((40.0, 0.0)) is None
        True
        """
        if not len(self.times) or self.left is not None:
            return None
        at_goal = on_goal(self.xy, goal)
        if not at_goal[-1]:
            return None
        away = np.flatnonzero(~at_goal)
        return float(self.times[int(away[-1]) + 1]) if len(away) else float(self.times[0])


def on_goal(xy: npt.ArrayLike, goal: tuple[float, float]) -> npt.NDArray[np.bool_]:
    """For each point of `xy` (shape (k, 2)), whether it is on `goal` within `GOAL_TOL`."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    near: npt.NDArray[np.bool_] = np.abs(pts - np.asarray(goal, dtype=np.float64)) <= GOAL_TOL
    return np.logical_and(near[:, 0], near[:, 1])


@dataclass(eq=False)
class Trajectory:
    """Every robot's track plus the presence intervals of event-driven walls and blocks.

    `obstacles` maps the name of each wall or block touched by an event to its intervals of
    presence ``(start, end)`` with ``end`` None for "until the end"; walls and blocks not listed
    stand for the whole run. `end_time` is when the simulation stopped.
    """

    tracks: dict[str, Track] = field(default_factory=dict)
    obstacles: dict[str, list[Interval]] = field(default_factory=dict)
    end_time: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "end_time": self.end_time,
            "robots": [
                {
                    "name": tr.name,
                    "left": tr.left,
                    "points": [
                        [float(t), float(x), float(y)]
                        for t, (x, y) in zip(tr.times, tr.xy, strict=True)
                    ],
                }
                for tr in self.tracks.values()
            ],
            "obstacles": [
                {"name": name, "present": [[a, b] for a, b in spans]}
                for name, spans in self.obstacles.items()
            ],
        }

    def dumps(self) -> str:
        return json.dumps(self.to_json(), indent=1)

    @classmethod
    def from_json(cls, data: Any, *, file: str = "<trajectory>") -> Trajectory:
        """Build from the JSON form; malformed input raises InputFormatError."""

        def fail(msg: str) -> InputFormatError:
            return InputFormatError([Diagnostic(msg, file, 1, 1)])

        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise fail(f'not a robomove trajectory: expected "format": "{FORMAT}"')
        tracks: dict[str, Track] = {}
        for key in ("robots", "obstacles"):
            if not isinstance(data.get(key, []), list):
                raise fail(f'"{key}" must be a list')
        try:
            for entry in data.get("robots", []):
                name = str(entry["name"])
                raw_points = entry["points"]
                if not isinstance(raw_points, list) or any(
                    not isinstance(p, list) or len(p) != 3 for p in raw_points
                ):
                    raise fail(f"robot {name}: points must be a list of [t, x, y] triples")
                pts = np.asarray(raw_points, dtype=np.float64).reshape(-1, 3)
                if len(pts) and np.any(np.diff(pts[:, 0]) < 0):
                    raise fail(f"robot {name}: breakpoint times must not decrease")
                if not np.all(np.isfinite(pts)):
                    raise fail(f"robot {name}: breakpoints must be finite numbers")
                if name in tracks:
                    raise fail(f"robot {name} appears twice")
                left = entry.get("left")
                if left is not None and not math.isfinite(float(left)):
                    raise fail(f"robot {name}: left must be a finite number or null")
                left_at = None if left is None else float(left)
                tracks[name] = Track(name, pts[:, 0], pts[:, 1:], left_at)
            obstacles: dict[str, list[Interval]] = {}
            for entry in data.get("obstacles", []):
                obstacles[str(entry["name"])] = [
                    (float(a), None if b is None else float(b)) for a, b in entry["present"]
                ]
            end_time = float(data.get("end_time", 0.0))
            if not math.isfinite(end_time):
                raise fail("end_time must be a finite number")
            for name, spans in obstacles.items():
                if any(not math.isfinite(a) or (b is not None and not b >= a) for a, b in spans):
                    raise fail(
                        f"obstacle {name}: each interval is [start, end or null], "
                        "finite, with end >= start"
                    )
        except InputFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise fail(f"malformed trajectory: {exc}") from None
        return cls(tracks, obstacles, end_time)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON form to `path` atomically."""
        from robomove.fileio import atomic_write_text

        atomic_write_text(path, self.dumps() + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a trajectory file; unreadable or malformed files raise RobomoveError."""
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise RobomoveError(f"{path}: cannot read trajectory: {exc}") from None
        return cls.loads(text, file=str(path))

    @classmethod
    def loads(cls, text: str, *, file: str = "<trajectory>") -> Trajectory:
        if not text.strip():
            raise InputFormatError([Diagnostic("the trajectory file is empty", file, 1, 1)])
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            lines = text.splitlines()
            source = lines[exc.lineno - 1] if 0 < exc.lineno <= len(lines) else ""
            raise InputFormatError(
                [
                    Diagnostic(
                        f"not valid JSON: {exc.msg}",
                        file,
                        exc.lineno,
                        exc.colno,
                        source_line=source,
                    )
                ]
            ) from None
        return cls.from_json(data, file=file)
