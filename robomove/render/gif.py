"""Animated GIFs of a run: one shared palette, honest timing, atomic write.

Frames come from robomove.render.raster as palette-index arrays and become Pillow "P" images
directly (no RGB round trip, no quantising), all with the same palette, so colours never
flicker and encoding stays fast. GIF stores frame delays in hundredths of a second and most
viewers clamp delays below 20 ms, so a frame lasts a whole number of hundredths, at least two.
The schedule shortens long idle stretches (nothing moves, nothing changes) and holds the last
frame long enough to read the result box. The file is written beside the target and renamed
into place, so an interrupted run leaves any older file intact.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from robomove.errors import RobomoveError
from robomove.fileio import atomic_path
from robomove.model import Scenario
from robomove.render.raster import Frame, Rasterizer, ViolationLike, palette_bytes
from robomove.trajectory import Trajectory

MIN_DELAY_CS = 2  # 20 ms: the shortest delay viewers honour


@dataclass(frozen=True)
class ScheduledFrame:
    """One GIF frame: the simulated time it shows and how long it stays, in milliseconds."""

    time: float
    duration_ms: int


@dataclass(frozen=True)
class GifInfo:
    """What `write_gif` wrote."""

    path: Path
    frames: int
    width: int
    height: int
    seconds: float  # playback length of one loop
    speed: float  # simulated seconds per second of playback (after any speed-up)


def frame_delay_cs(fps: float) -> int:
    """The per-frame delay in hundredths of a second closest to `fps`, at least 2 (20 ms).

    >>> frame_delay_cs(10), frame_delay_cs(30), frame_delay_cs(100)
    (10, 3, 2)
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise RobomoveError(f"frames per second must be a positive number, not {fps}")
    return max(MIN_DELAY_CS, round(100.0 / fps))


def activity(trajectory: Trajectory) -> list[tuple[float, float]]:
    """Sorted, merged time intervals during which something moves or changes.

    A robot moving along a piece makes that piece's interval; an instantaneous change (a
    robot entering or leaving, a wall appearing or vanishing) makes a zero-length interval.
    """
    spans: list[tuple[float, float]] = []
    for track in trajectory.tracks.values():
        if not len(track.times):
            continue
        spans.append((float(track.times[0]), float(track.times[0])))
        if track.left is not None:
            spans.append((track.left, track.left))
        moved = np.any(np.diff(track.xy, axis=0) != 0, axis=1)
        for k in np.flatnonzero(moved):
            spans.append((float(track.times[k]), float(track.times[k + 1])))
    for intervals in trajectory.obstacles.values():
        for a, b in intervals:
            spans.append((a, a))
            if b is not None:
                spans.append((b, b))
    spans.sort()
    merged: list[tuple[float, float]] = []
    for a, b in spans:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def frame_schedule(
    trajectory: Trajectory,
    *,
    fps: float = 10.0,
    speed: float = 1.0,
    hold: float = 3.0,
    idle_cap: float = 1.0,
    max_frames: int | None = 1000,
) -> tuple[list[ScheduledFrame], float]:
    """Which simulated times the frames show and for how long; returns (frames, speed).

    Frames are `frame_delay_cs(fps)` hundredths apart and advance `speed` simulated seconds
    per second of playback. An idle stretch that would play longer than `idle_cap` seconds
    plays in `idle_cap` seconds instead (the clock then runs faster). The last frame, at the
    trajectory's end time, stays `hold` seconds. When the schedule would exceed `max_frames`
    the speed rises until it fits; the speed used is returned.
    """
    if not (speed > 0 and math.isfinite(speed)):
        raise RobomoveError(f"playback speed must be a positive number, not {speed}")
    if max_frames is not None and max_frames < 2:
        raise RobomoveError("a GIF needs room for at least 2 frames")
    delay = frame_delay_cs(fps)
    end = max(0.0, trajectory.end_time)
    active = [(max(0.0, a), min(end, b)) for a, b in activity(trajectory) if a <= end]
    frames = _schedule(end, active, delay, speed, hold, idle_cap)
    if max_frames is None:
        return frames, speed
    for _ in range(20):
        if len(frames) <= max_frames:
            return frames, speed
        speed *= len(frames) / max_frames * 1.02
        frames = _schedule(end, active, delay, speed, hold, idle_cap)
    return frames[: max_frames - 1] + frames[-1:], speed


def _schedule(
    end: float,
    active: list[tuple[float, float]],
    delay_cs: int,
    speed: float,
    hold: float,
    idle_cap: float,
) -> list[ScheduledFrame]:
    play_step = delay_cs / 100.0
    sim_step = speed * play_step
    idle_limit = idle_cap * speed  # simulated length beyond which an idle stretch is shortened
    # Cut [0, end] into stretches: long idle gaps on their own, everything else as "busy".
    cuts: list[tuple[float, float, bool]] = []
    cursor = 0.0
    for a, b in active:
        if a - cursor > idle_limit:
            cuts.append((cursor, a, False))
            cursor = a
        cursor = max(cursor, b)
    if end - cursor > idle_limit:
        cuts.append((cursor, end, False))
    # Fill the busy stretches between the idle gaps.
    busy: list[tuple[float, float, bool]] = []
    t = 0.0
    for a, b, _ in cuts:
        if a > t:
            busy.append((t, a, True))
        busy.append((a, b, False))
        t = b
    if end > t:
        busy.append((t, end, True))
    frames: list[ScheduledFrame] = []
    for a, b, is_busy in busy:
        length = b - a
        if length <= 0:
            continue
        # A shortened idle stretch plays in idle_cap seconds, whatever its length.
        n = max(1, round((length / sim_step) if is_busy else (idle_cap / play_step)))
        for k in range(n):
            frames.append(ScheduledFrame(a + length * k / n, delay_cs * 10))
    hold_cs = max(delay_cs, round(hold * 100))
    frames.append(ScheduledFrame(end, hold_cs * 10))
    return frames


def encode_gif(
    frames: Iterable[Frame],
    durations_ms: Sequence[int],
    path: str | os.PathLike[str],
    *,
    palette: bytes | None = None,
) -> int:
    """Write palette-index frames as a looping GIF at `path`, atomically; returns the count.

    Every frame gets the same palette (robomove's, unless `palette` is given), so the file
    has one global colour table and no local ones. An exception while frames are produced
    or written leaves whatever was at `path` before.
    """
    pal = palette if palette is not None else palette_bytes()
    images: list[Image.Image] = []
    for arr in frames:
        h, w = arr.shape
        im = Image.frombuffer("P", (w, h), np.ascontiguousarray(arr), "raw", "P", 0, 1)
        im.putpalette(pal)
        images.append(im)
    if not images:
        raise RobomoveError("a GIF needs at least one frame")
    if len(durations_ms) != len(images):
        raise ValueError(f"{len(images)} frames but {len(durations_ms)} durations")
    with atomic_path(path, suffix=".gif") as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=list(durations_ms),
            loop=0,
            optimize=False,
            palette=pal,  # one global colour table, no local ones
            disposal=1,
        )
    return len(images)


def write_gif(
    scenario: Scenario,
    trajectory: Trajectory,
    path: str | os.PathLike[str],
    *,
    fps: float = 10.0,
    scale: float = 1.0,
    speed: float = 1.0,
    results: Any = None,
    violations: Iterable[ViolationLike] = (),
    hold: float = 3.0,
    idle_cap: float = 1.0,
    max_frames: int = 1000,
    trails: bool = True,
) -> GifInfo:
    """Animate a run into a looping GIF at `path` (written atomically).

    `fps` frames per second (delays are whole hundredths, at least 20 ms), `scale` output
    pixels per scenario pixel, `speed` simulated seconds per second of playback. `results`
    (robomove.results) and `violations` (robomove.verify) feed the result box and the red
    flags; without results the arrivals are read off the trajectory.
    """
    if not (scale > 0 and math.isfinite(scale)):
        raise RobomoveError(f"scale must be a positive number, not {scale}")
    schedule, used_speed = frame_schedule(
        trajectory, fps=fps, speed=speed, hold=hold, idle_cap=idle_cap, max_frames=max_frames
    )
    # A flagged robot stays red for at least two frames, however fast the playback.
    flag = max(1.5, 2.0 * used_speed * frame_delay_cs(fps) / 100.0)
    raster = Rasterizer(
        scenario,
        trajectory,
        scale=scale,
        results=results,
        violations=violations,
        trails=trails,
        flag_seconds=flag,
    )
    frames = (raster.frame(f.time) for f in schedule)
    count = encode_gif(frames, [f.duration_ms for f in schedule], path)
    return GifInfo(
        Path(path),
        count,
        raster.layout.width,
        raster.layout.height,
        sum(f.duration_ms for f in schedule) / 1000.0,
        used_speed,
    )
