"""Animations of a run (GIF, APNG, WebP): one shared palette, honest timing, streamed, atomic.

Frames come from robomove.render.raster as palette-index arrays and are encoded as they are
drawn: each frame is stored as the rectangle that changed since the previous one, with the
unchanged pixels inside it transparent (robomove.render.delta), so memory holds a frame or
two whatever the length of the run, and files stay small. GIF and APNG are written by
robomove's own streaming writers (robomove.render.gifwriter, robomove.render.apng) with one
global palette, so colours never flicker; WebP goes through Pillow (robomove.render.webp).

GIF stores frame delays in hundredths of a second and most viewers clamp delays below
20 ms, so a frame lasts a whole number of hundredths, at least two (the other formats use
the same schedule). The schedule shortens long idle stretches (nothing moves, nothing
changes) and holds the last frame long enough to read the result box. The file is written
beside the target and renamed into place, so an interrupted run leaves any older file
intact. The library never prints: `progress` callbacks report frames done.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from robomove.errors import RobomoveError
from robomove.fileio import atomic_path
from robomove.model import Scenario
from robomove.render.apng import ApngWriter
from robomove.render.delta import FrameDelta
from robomove.render.gifwriter import GifWriter
from robomove.render.raster import TRANSPARENT, Frame, Rasterizer, palette_bytes
from robomove.results import Results
from robomove.trajectory import Trajectory

Format = Literal["gif", "apng", "webp"]
FORMATS: tuple[str, ...] = ("gif", "apng", "webp")
#: File name endings of the formats.
SUFFIXES: dict[str, str] = {"gif": ".gif", "apng": ".apng", "webp": ".webp"}
Progress = Callable[[int, int], None]
"""A progress callback: called with (frames done, frames in all) after each frame."""

MIN_DELAY_CS = 2  # 20 ms: the shortest delay viewers honour


@dataclass(frozen=True)
class ScheduledFrame:
    """One GIF frame: the simulated time it shows and how long it stays, in milliseconds."""

    time: float
    duration_ms: int


@dataclass(frozen=True)
class GifInfo:
    """What `write_animation` (or `write_gif`) wrote."""

    path: Path
    frames: int
    width: int
    height: int
    seconds: float  # playback length of one loop
    speed: float  # simulated seconds per second of playback (after any speed-up)
    format: str = "gif"
    bytes: int = 0  # size of the file written
    scale: float = 1.0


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
    progress: Progress | None = None,
) -> int:
    """Write palette-index frames as a looping GIF at `path`, atomically; returns the count.

    Frames are encoded one by one as `frames` yields them (each as its changed rectangle
    over the previous one), so only the previous frame is held. Every frame uses the same
    palette (robomove's, unless `palette` is given): one global colour table, no local ones.
    Frames must never draw index `TRANSPARENT`. An exception while frames are produced or
    written leaves whatever was at `path` before.
    """
    return _encode("gif", iter(frames), durations_ms, path, palette=palette, progress=progress)


def encode_animation(
    kind: str,
    frames: Iterable[Frame],
    durations_ms: Sequence[int],
    path: str | os.PathLike[str],
    *,
    progress: Progress | None = None,
) -> int:
    """Like `encode_gif` in any of `FORMATS`; returns the number of frames written."""
    if kind not in FORMATS:
        raise RobomoveError(
            f"unknown animation format {kind!r}; choose one of {', '.join(FORMATS)}"
        )
    return _encode(kind, iter(frames), durations_ms, path, palette=None, progress=progress)


def _encode(
    kind: str,
    frames: Iterator[Frame],
    durations_ms: Sequence[int],
    path: str | os.PathLike[str],
    *,
    palette: bytes | None,
    progress: Progress | None,
) -> int:
    total = len(durations_ms)
    if total == 0:
        raise RobomoveError("an animation needs at least one frame")
    pal = palette if palette is not None else palette_bytes()
    with atomic_path(path, suffix=SUFFIXES[kind]) as tmp:
        if kind == "webp":
            from robomove.render.webp import write_webp

            def seen(done: int) -> None:
                if progress is not None:
                    progress(done, total)

            write_webp(_exactly(frames, total), durations_ms, tmp, on_frame=seen)
            return total
        delta = FrameDelta(TRANSPARENT)
        with open(tmp, "wb") as fp:
            writer: GifWriter | ApngWriter | None = None
            count = 0
            for frame in _exactly(frames, total):
                patch = delta.patch(frame)
                if writer is None:
                    h, w = frame.shape
                    if kind == "gif":
                        writer = GifWriter(fp, w, h, pal, transparent=TRANSPARENT)
                    else:
                        writer = ApngWriter(fp, w, h, pal, transparent=TRANSPARENT, frames=total)
                ms = int(durations_ms[count])
                writer.add(patch, ms // 10 if kind == "gif" else ms)
                count += 1
                if progress is not None:
                    progress(count, total)
            assert writer is not None
            writer.close()
    return count


def _exactly(frames: Iterator[Frame], n: int) -> Iterator[Frame]:
    """The first `n` frames; fewer is an error (each frame needs its duration and back)."""
    count = 0
    for frame in frames:
        if count == n:
            raise ValueError(f"more frames than the {n} durations")
        count += 1
        yield frame
    if count != n:
        if count == 0:
            raise RobomoveError("an animation needs at least one frame")
        raise ValueError(f"{count} frames but {n} durations")


def write_animation(
    scenario: Scenario,
    trajectory: Trajectory,
    results: Results,
    path: str | os.PathLike[str],
    *,
    format: str = "gif",
    fps: float = 10.0,
    scale: float | None = None,
    speed: float = 1.0,
    hold: float = 3.0,
    idle_cap: float = 1.0,
    max_frames: int = 1000,
    trails: bool = True,
    follow: str | None = None,
    progress: Progress | None = None,
) -> GifInfo:
    """Animate a run into a looping animation at `path` (written atomically).

    `format` is one of `FORMATS`; `fps` frames per second (delays are whole hundredths, at
    least 20 ms); `scale` output pixels per scenario pixel (None: the longer side of a frame
    is at most about 1000 px, robomove.render.raster.default_scale); `speed` simulated
    seconds per second of playback. `results` (robomove.results) feed the result box and
    the red flags. `follow` names a robot drawn highlighted with its whole path.
    `progress(done, total)` is called after each frame.
    """
    if scale is not None and not (scale > 0 and math.isfinite(scale)):
        raise RobomoveError(f"scale must be a positive number, not {scale}")
    if format not in FORMATS:
        raise RobomoveError(
            f"unknown animation format {format!r}; choose one of {', '.join(FORMATS)}"
        )
    schedule, used_speed = frame_schedule(
        trajectory, fps=fps, speed=speed, hold=hold, idle_cap=idle_cap, max_frames=max_frames
    )
    # A flagged robot stays red for at least two frames, however fast the playback.
    flag = max(1.5, 2.0 * used_speed * frame_delay_cs(fps) / 100.0)
    raster = Rasterizer(
        scenario, trajectory, results, scale=scale, trails=trails, flag_seconds=flag
    )
    if follow is not None and follow not in {r.name for r in raster.robots}:
        raise RobomoveError(f"there is no robot {follow!r} to follow")
    buffer = np.empty_like(raster.static)
    frames = (raster.frame(f.time, buffer, selected=follow) for f in schedule)
    count = _encode(
        format, frames, [f.duration_ms for f in schedule], path, palette=None, progress=progress
    )
    return GifInfo(
        Path(path),
        count,
        raster.layout.width,
        raster.layout.height,
        sum(f.duration_ms for f in schedule) / 1000.0,
        used_speed,
        format,
        Path(path).stat().st_size,
        raster.layout.scale,
    )


def write_gif(
    scenario: Scenario,
    trajectory: Trajectory,
    path: str | os.PathLike[str],
    *,
    results: Results,
    fps: float = 10.0,
    scale: float | None = None,
    speed: float = 1.0,
    hold: float = 3.0,
    idle_cap: float = 1.0,
    max_frames: int = 1000,
    trails: bool = True,
    follow: str | None = None,
    progress: Progress | None = None,
) -> GifInfo:
    """`write_animation` in GIF (the argument order the command line has always used)."""
    return write_animation(
        scenario,
        trajectory,
        results,
        path,
        format="gif",
        fps=fps,
        scale=scale,
        speed=speed,
        hold=hold,
        idle_cap=idle_cap,
        max_frames=max_frames,
        trails=trails,
        follow=follow,
        progress=progress,
    )
