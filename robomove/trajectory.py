"""Trajectory: the one currency every planner produces and the checker judges.

For each robot: when it entered and (if removed) left the workspace, and its motion as
piecewise-linear breakpoints (t, x, y). Between breakpoints the robot moves linearly; waiting
is a piece with zero velocity; after its last breakpoint it stays put until it leaves. For
each named wall or block whose presence events change, the intervals during which it stands.

The JSON form (``robomove-trajectory/1``) is documented in docs/checker.md.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from robomove import limits
from robomove.errors import Diagnostic, InputFormatError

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
        """Build from the JSON form; malformed input raises InputFormatError.

        Names follow the language (a name, a number, or an obstacle key such as ``@3`` or
        ``wall#0``); every time and coordinate is a finite number within the limits of
        :mod:`robomove.limits` (coordinates within a billion pixels, times within the time
        limit), so nothing downstream meets an overflow.
        """
        return _Reader(file).trajectory(data)

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON form to `path` atomically."""
        from robomove.fileio import atomic_write_text

        atomic_write_text(path, self.dumps() + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Trajectory:
        """Read a trajectory file; unreadable or malformed files raise RobomoveError."""
        from robomove.fileio import read_text

        return cls.loads(read_text(path), file=str(path))

    @classmethod
    def loads(cls, text: str, *, file: str = "<trajectory>") -> Trajectory:
        """Parse the JSON text of a trajectory file; malformed input raises InputFormatError."""
        if not text.strip():
            raise InputFormatError([Diagnostic("the trajectory file is empty", file, 1, 1)])
        limit = limits.max_input_bytes()
        if len(text) > limit:
            raise InputFormatError(
                [
                    Diagnostic(
                        f"the trajectory is longer than the input limit of {limit:,} characters",
                        file,
                        1,
                        1,
                        hint="set ROBOMOVE_MAX_INPUT_BYTES to raise it",
                    )
                ]
            )
        _check_depth(text, file)
        try:
            data = json.loads(text, parse_int=_json_int, parse_constant=_json_constant)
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
                        source_line=source[:200],
                    )
                ]
            ) from None
        except _BadNumber as exc:
            at = max(0, text.find(exc.text[:50]))
            raise InputFormatError([_located(text, at, file, exc.message)]) from None
        except RecursionError:
            raise InputFormatError(
                [Diagnostic("the JSON is nested too deeply", file, 1, 1)]
            ) from None
        return cls.from_json(data, file=file)


# ------------------------------------------------------------------------------ reading


# A robot's or obstacle's name: ASCII letters, digits and ``_ - . @ #``, at most 200 of them.
# That holds the language's names and the keys of unnamed obstacles (``@3``, ``wall#0``), and
# keeps markup and terminal escapes out of every message that quotes a name.
_NAME_RE = re.compile(r"[A-Za-z0-9_.@#-]{1,200}")


class _BadNumber(ValueError):
    """A JSON number the trajectory cannot hold (too many digits, NaN or infinity)."""

    def __init__(self, text: str, message: str) -> None:
        super().__init__(message)
        self.text = text
        self.message = message


def _json_int(text: str) -> int | float:
    """A JSON integer: exact when short, refused when longer than MAX_DIGITS digits."""
    if len(text.lstrip("-")) > limits.MAX_DIGITS:
        raise _BadNumber(text, f"a number of {len(text)} digits is too long")
    return int(text)


def _json_constant(text: str) -> float:
    raise _BadNumber(text, f"{text} is not a finite number")


def _check_depth(text: str, file: str) -> None:
    """Refuse a run of opening brackets deeper than the limit ("[[[[...", found by a plain
    search, with its place); any other deep nesting meets the JSON parser's recursion limit."""
    limit = limits.max_json_depth()
    found = [at for at in (text.find("[" * (limit + 1)), text.find("{" * (limit + 1))) if at >= 0]
    if found:
        message = f"the JSON is nested deeper than {limit} levels"
        raise InputFormatError([_located(text, min(found), file, message)])


def _located(text: str, at: int, file: str, message: str) -> Diagnostic:
    """A Diagnostic at character offset `at` of `text`."""
    line = text.count("\n", 0, at) + 1
    start = text.rfind("\n", 0, at) + 1
    end = text.find("\n", at)
    source = text[start : end if end >= 0 else len(text)]
    column = at - start + 1
    if column > 200:  # keep the quoted line short; the column still says where
        return Diagnostic(message, file, line, column)
    return Diagnostic(message, file, line, column, source_line=source[:200])


class _Reader:
    """Turns decoded JSON into a Trajectory, refusing anything outside the format."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.max_xy = limits.MAX_NUMBER
        self.max_t = limits.max_time()

    def fail(self, message: str) -> InputFormatError:
        return InputFormatError([Diagnostic(message, self.file, 1, 1)])

    def number(self, value: Any, what: str, bound: float) -> float:
        """`value` as a float within [-bound, bound]; bools and strings are not numbers."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"{what} must be a number, not {_shown(value)}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(f"{what} must be a finite number")
        if not -bound <= x <= bound:
            raise self.fail(f"{what} is {x:g}: numbers here must lie within ±{bound:g}")
        return x

    def name(self, value: Any, what: str) -> str:
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise self.fail(f"{what}: a name must be a string, not {_shown(value)}")
        text = str(value)
        if not _NAME_RE.fullmatch(text):
            raise self.fail(
                f"{what}: {_shown(text)} is not a name (ASCII letters, digits, _ - . @ #)"
            )
        return text

    def trajectory(self, data: Any) -> Trajectory:
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise self.fail(f'not a robomove trajectory: expected "format": "{FORMAT}"')
        for key in ("robots", "obstacles"):
            if not isinstance(data.get(key, []), list):
                raise self.fail(f'"{key}" must be a list')
        tracks: dict[str, Track] = {}
        for i, entry in enumerate(data.get("robots", [])):
            track = self.track(entry, i)
            if track.name in tracks:
                raise self.fail(f"robot {track.name} appears twice")
            tracks[track.name] = track
        obstacles: dict[str, list[Interval]] = {}
        for i, entry in enumerate(data.get("obstacles", [])):
            name, spans = self.obstacle(entry, i)
            obstacles[name] = spans
        end_time = self.number(data.get("end_time", 0.0), "end_time", self.max_t)
        return Trajectory(tracks, obstacles, end_time)

    def track(self, entry: Any, i: int) -> Track:
        if not isinstance(entry, dict) or "name" not in entry or "points" not in entry:
            raise self.fail(f'robots[{i}] must be an object with "name" and "points"')
        name = self.name(entry["name"], f"robots[{i}]")
        raw = entry["points"]
        # type checks by whole columns (C loops): a trajectory has millions of numbers
        if not isinstance(raw, list) or (
            raw and (set(map(type, raw)) != {list} or set(map(len, raw)) != {3})
        ):
            raise self.fail(f"robot {name}: points must be a list of [t, x, y] triples")
        flat = list(itertools.chain.from_iterable(raw))
        if not set(map(type, flat)) <= {int, float}:  # bool is a type of its own here
            raise self.fail(f"robot {name}: points must be numbers")
        try:
            pts = np.asarray(flat, dtype=np.float64).reshape(-1, 3)
        except OverflowError:
            raise self.fail(f"robot {name}: breakpoints must be finite numbers") from None
        if not np.all(np.isfinite(pts)):
            raise self.fail(f"robot {name}: breakpoints must be finite numbers")
        if len(pts) and float(np.max(np.abs(pts[:, 1:]))) > self.max_xy:
            raise self.fail(f"robot {name}: a coordinate lies beyond ±{self.max_xy:g} pixels")
        if len(pts) and float(np.max(np.abs(pts[:, 0]))) > self.max_t:
            raise self.fail(f"robot {name}: a time lies beyond ±{self.max_t:g} s")
        if len(pts) and np.any(np.diff(pts[:, 0]) < 0):
            raise self.fail(f"robot {name}: breakpoint times must not decrease")
        left = entry.get("left")
        left_at = None if left is None else self.number(left, f"robot {name}: left", self.max_t)
        return Track(name, pts[:, 0], pts[:, 1:], left_at)

    def obstacle(self, entry: Any, i: int) -> tuple[str, list[Interval]]:
        if not isinstance(entry, dict) or "name" not in entry or "present" not in entry:
            raise self.fail(f'obstacles[{i}] must be an object with "name" and "present"')
        name = self.name(entry["name"], f"obstacles[{i}]")
        raw = entry["present"]
        if not isinstance(raw, list) or any(not isinstance(p, list) or len(p) != 2 for p in raw):
            raise self.fail(f"obstacle {name}: each interval is [start, end or null]")
        spans: list[Interval] = []
        for a, b in raw:
            start = self.number(a, f"obstacle {name}: start", self.max_t)
            end = None if b is None else self.number(b, f"obstacle {name}: end", self.max_t)
            if end is not None and not end >= start:
                raise self.fail(
                    f"obstacle {name}: each interval is [start, end or null], "
                    "finite, with end >= start"
                )
            spans.append((start, end))
        return name, spans


def _shown(value: Any) -> str:
    """A short, printable rendering of a JSON value for a message."""
    text = json.dumps(value, ensure_ascii=True) if not isinstance(value, str) else repr(value)
    text = text.encode("ascii", "backslashreplace").decode("ascii")
    return text if len(text) <= 40 else text[:37] + "..."
