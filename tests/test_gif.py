"""GIF output: frame count and delays, one palette, looping, the atomic write."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from robomove.errors import RobomoveError
from robomove.model import Robot, Scenario
from robomove.render import gif as G
from robomove.render import raster as R
from robomove.render.gifwriter import GifWriter
from robomove.results import Results, compute_results
from robomove.trajectory import Track, Trajectory
from robomove.verify import Violation

RECT = ((0.0, 0.0), (200.0, 0.0), (200.0, 100.0), (0.0, 100.0))


def _frames(im: object) -> int:
    """Number of frames of an opened (animated) image."""
    n: int = getattr(im, "n_frames", 1)
    return n


def run(moves_until: float = 10.0, end: float = 10.0) -> tuple[Scenario, Trajectory]:
    sc = Scenario(workspace=RECT, robots=(Robot("0", (0.0, 0.0), (100.0, 0.0)),))
    tr = Trajectory(end_time=end)
    tr.tracks["0"] = Track("0", [0.0, moves_until], [[0.0, 0.0], [100.0, 0.0]])
    return sc, tr


def res(sc: Scenario, tr: Trajectory, violations: tuple[Violation, ...] = ()) -> Results:
    """The run's results with the given checker findings (the checker does not run)."""
    return compute_results(sc, tr, violations=list(violations))


def gif_blocks(data: bytes) -> tuple[bool, list[bool]]:
    """(has a global colour table, [has a local colour table] for every image), by parsing."""
    assert data[:6] in (b"GIF87a", b"GIF89a")
    flags = data[10]
    pos = 13 + (3 * 2 ** ((flags & 7) + 1) if flags & 0x80 else 0)
    local: list[bool] = []
    while pos < len(data):
        kind = data[pos]
        if kind == 0x3B:  # trailer
            break
        if kind == 0x21:  # extension: label, then sub-blocks
            pos += 2
            while data[pos]:
                pos += data[pos] + 1
            pos += 1
        elif kind == 0x2C:  # image descriptor
            packed = data[pos + 9]
            local.append(bool(packed & 0x80))
            pos += 10 + (3 * 2 ** ((packed & 7) + 1) if packed & 0x80 else 0)
            pos += 1  # LZW minimum code size
            while data[pos]:
                pos += data[pos] + 1
            pos += 1
        else:
            raise AssertionError(f"unexpected block {kind:#x} at {pos}")
    return bool(flags & 0x80), local


def durations(path: Path) -> list[int]:
    with Image.open(path) as im:
        out = []
        for i in range(_frames(im)):
            im.seek(i)
            out.append(int(im.info["duration"]))
        return out


def test_delay_rounding() -> None:
    assert G.frame_delay_cs(10) == 10
    assert G.frame_delay_cs(25) == 4
    assert G.frame_delay_cs(1000) == G.MIN_DELAY_CS
    with pytest.raises(RobomoveError):
        G.frame_delay_cs(0)


def test_schedule_counts_and_hold() -> None:
    _, tr = run()
    frames, speed = G.frame_schedule(tr, fps=10, hold=3.0)
    assert speed == 1.0
    assert len(frames) == 101
    assert [f.duration_ms for f in frames[:-1]] == [100] * 100
    assert frames[-1].duration_ms == 3000 and frames[-1].time == 10.0
    assert frames[50].time == pytest.approx(5.0)


def test_schedule_shortens_long_idle_stretches() -> None:
    _, tr = run(moves_until=2.0, end=20.0)  # 18 s of nothing after 2 s of motion
    frames, _ = G.frame_schedule(tr, fps=10, idle_cap=1.0, hold=3.0)
    assert len(frames) == 20 + 10 + 1
    idle = [f.time for f in frames if f.time > 2.0]
    assert idle[-1] == 20.0 and max(np.diff(idle)) > 1.0  # the clock runs faster there


def test_schedule_speeds_up_to_respect_max_frames() -> None:
    _, tr = run(moves_until=100.0, end=100.0)
    frames, speed = G.frame_schedule(tr, fps=10, max_frames=200)
    assert len(frames) <= 200 and speed > 1.0
    assert frames[-1].time == 100.0


@settings(max_examples=25)
@given(
    fps=st.floats(1.0, 120.0),
    move=st.floats(0.5, 30.0),
    idle=st.floats(0.0, 30.0),
    speed=st.sampled_from([0.5, 1.0, 2.0, 4.0]),
)
def test_schedule_is_monotone_and_whole_hundredths(
    fps: float, move: float, idle: float, speed: float
) -> None:
    _, tr = run(moves_until=move, end=move + idle)
    frames, _ = G.frame_schedule(tr, fps=fps, speed=speed, max_frames=None)
    times = [f.time for f in frames]
    assert times[0] == 0.0 and times[-1] == tr.end_time
    assert all(b > a for a, b in itertools.pairwise(times))
    assert all(f.duration_ms % 10 == 0 and f.duration_ms >= 20 for f in frames)


def test_write_gif_frames_durations_loop_and_one_palette(tmp_path: Path) -> None:
    sc, tr = run(moves_until=3.0, end=3.0)
    out = tmp_path / "run.gif"
    info = G.write_gif(sc, tr, results=res(sc, tr), path=out, fps=20, scale=1.0, hold=2.0)
    assert info.frames == 61 and info.path == out
    with Image.open(out) as im:
        assert im.format == "GIF" and _frames(im) == 61
        assert im.size == (info.width, info.height)
        assert im.info["loop"] == 0
        assert im.mode == "P"
    assert durations(out) == [50] * 60 + [2000]
    has_global, local = gif_blocks(out.read_bytes())
    assert has_global and len(local) == 61 and not any(local)
    # The colours are robomove's palette: the first frame decodes to the rasterizer's picture.
    raster = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    with Image.open(out) as im:
        assert np.array_equal(np.asarray(im.convert("RGB")), R.to_rgb(raster.frame(0.0)))


def test_scale_and_min_delay(tmp_path: Path) -> None:
    sc, tr = run(moves_until=0.5, end=0.5)
    out = tmp_path / "fast.gif"
    info = G.write_gif(sc, tr, results=res(sc, tr), path=out, fps=200, scale=2.0, hold=0.0)
    one = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0).layout
    assert info.width > 1.8 * one.width
    assert min(durations(out)) == 20


def test_exception_mid_write_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc, tr = run()
    out = tmp_path / "run.gif"
    out.write_bytes(b"old animation")

    real_add = GifWriter.add

    def broken_add(self: GifWriter, patch: object, delay_cs: int) -> None:
        if self.frames == 3:
            raise OSError("disk full")
        real_add(self, patch, delay_cs)  # type: ignore[arg-type]

    monkeypatch.setattr(GifWriter, "add", broken_add)
    with pytest.raises(OSError, match="disk full"):
        G.write_gif(sc, tr, results=res(sc, tr), path=out)
    assert out.read_bytes() == b"old animation"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]


def test_exception_while_drawing_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sc, tr = run()
    out = tmp_path / "run.gif"
    G.write_gif(sc, tr, results=res(sc, tr), path=out, fps=5)
    before = out.read_bytes()
    calls = {"n": 0}
    real = R.Rasterizer.frame

    def failing(
        self: R.Rasterizer, t: float, out: R.Frame | None = None, selected: str | None = None
    ) -> R.Frame:
        calls["n"] += 1
        if calls["n"] > 5:
            raise KeyboardInterrupt
        return real(self, t, out, selected=selected)

    monkeypatch.setattr(R.Rasterizer, "frame", failing)
    with pytest.raises(KeyboardInterrupt):
        G.write_gif(sc, tr, results=res(sc, tr), path=out, fps=10)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]


def test_bad_arguments_are_robomove_errors(tmp_path: Path) -> None:
    sc, tr = run()
    with pytest.raises(RobomoveError):
        G.write_gif(sc, tr, results=res(sc, tr), path=tmp_path / "x.gif", scale=-1)
    with pytest.raises(RobomoveError):
        G.write_gif(sc, tr, results=res(sc, tr), path=tmp_path / "x.gif", fps=0)
    with pytest.raises(RobomoveError):
        G.encode_gif([], [], tmp_path / "x.gif")


def test_flagged_robot_is_red_in_some_frame_even_when_fast(tmp_path: Path) -> None:
    sc, tr = run(moves_until=40.0, end=40.0)
    out = tmp_path / "flag.gif"
    v = Violation("too-fast", ("0",), 13.0, (0.0, 0.0))
    G.write_gif(sc, tr, out, fps=2, speed=8.0, results=res(sc, tr, (v,)))
    red = R.PALETTE[R.FLAGGED]
    robot_red = 0
    with Image.open(out) as im:
        for i in range(_frames(im)):
            im.seek(i)
            rgb = np.asarray(im.convert("RGB"))
            robot_red += int(np.all(rgb == red, axis=2).sum() > 200)  # a square, not a cross
    assert robot_red >= 1


def composited(path: Path, index: int) -> np.ndarray:
    """Frame `index` of an animation as a viewer shows it (patches laid over), in RGB."""
    with Image.open(path) as im:
        im.seek(index)
        return np.asarray(im.convert("RGB"))


@pytest.mark.parametrize("kind", ["gif", "apng"])
def test_patched_frames_decode_to_the_rasterizer_frames(tmp_path: Path, kind: str) -> None:
    sc, tr = run(moves_until=3.0, end=3.0)
    out = tmp_path / f"run.{kind}"
    info = G.write_animation(sc, tr, res(sc, tr), out, format=kind, fps=10, scale=1.0)
    schedule, _ = G.frame_schedule(tr, fps=10)
    raster = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    assert info.frames == len(schedule)
    for k in (0, 1, len(schedule) // 2, len(schedule) - 1):
        expected = R.to_rgb(raster.frame(schedule[k].time))
        assert np.array_equal(composited(out, k), expected), k


def test_webp_animation_has_every_frame(tmp_path: Path) -> None:
    sc, tr = run(moves_until=1.0, end=1.0)
    out = tmp_path / "run.webp"
    info = G.write_animation(sc, tr, res(sc, tr), out, format="webp", fps=10, scale=1.0)
    raster = R.Rasterizer(sc, tr, res(sc, tr), scale=1.0)
    with Image.open(out) as im:
        assert im.format == "WEBP" and _frames(im) == info.frames
        im.seek(info.frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert np.array_equal(last, R.to_rgb(raster.frame(tr.end_time)))  # lossless


@pytest.mark.slow
def test_a_thousand_frame_gif_holds_only_a_frame_or_two(tmp_path: Path) -> None:
    import tracemalloc
    import weakref

    live = {"now": 0, "most": 0}

    def gone() -> None:
        live["now"] -= 1

    def frames(n: int) -> Iterator[R.Frame]:
        rng = np.random.default_rng(3)
        for k in range(n):
            frame = np.full((48, 64), R.FLOOR, dtype=np.uint8)
            frame[rng.integers(48), : k % 64] = R.WALL
            live["now"] += 1
            live["most"] = max(live["most"], live["now"])
            weakref.finalize(frame, gone)
            yield frame

    # a short GIF first loads every module and cache used, outside the measurement
    G.encode_gif(frames(5), [20] * 5, tmp_path / "warm.gif")
    live["most"] = 0
    tracemalloc.start()
    try:
        count = G.encode_gif(frames(1000), [20] * 1000, tmp_path / "long.gif")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert count == 1000
    assert live["most"] <= 2  # the frame being encoded and the one the generator is making
    assert peak < 50 * 48 * 64  # a few dozen frames' worth at most, not a thousand
    with Image.open(tmp_path / "long.gif") as im:
        assert _frames(im) == 1000


def test_identical_frames_still_get_their_own_delay(tmp_path: Path) -> None:
    frame = np.full((10, 12), R.FLOOR, dtype=np.uint8)
    out = tmp_path / "still.gif"
    G.encode_gif([frame, frame, frame], [100, 200, 300], out)
    assert durations(out) == [100, 200, 300]
    assert np.array_equal(composited(out, 2), R.to_rgb(frame))


def test_progress_is_reported_after_every_frame(tmp_path: Path) -> None:
    sc, tr = run(moves_until=1.0, end=1.0)
    seen: list[tuple[int, int]] = []
    info = G.write_animation(
        sc, tr, res(sc, tr), tmp_path / "p.gif", fps=10, progress=lambda d, n: seen.append((d, n))
    )
    assert seen == [(k, info.frames) for k in range(1, info.frames + 1)]


def test_following_an_unknown_robot_is_an_error(tmp_path: Path) -> None:
    sc, tr = run()
    with pytest.raises(RobomoveError, match="no robot 'x'"):
        G.write_animation(sc, tr, res(sc, tr), tmp_path / "f.gif", follow="x")


TWO_ROBOTS = """\
title "format test"
workspace 200 x 100
robot a (0,0) -> (60,0)
robot b (0,40) -> (60,40)
"""


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["apng", "webp"])
def test_report_command_writes_the_chosen_format(tmp_path: Path, kind: str) -> None:
    from robomove.cli import main

    rmv = tmp_path / "two.rmv"
    rmv.write_text(TWO_ROBOTS)
    code = main(["report", str(rmv), "-o", str(tmp_path / "out"), "--format", kind])
    assert code == 0
    with Image.open(tmp_path / "out" / f"run.{kind}") as im:
        assert _frames(im) > 10
    assert not (tmp_path / "out" / "run.gif").exists()


def test_following_an_unknown_robot_on_the_command_line_is_a_clean_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from robomove.cli import main

    rmv = tmp_path / "two.rmv"
    rmv.write_text(TWO_ROBOTS)
    code = main(["report", str(rmv), "-o", str(tmp_path / "out"), "--follow", "zz"])
    _, err = capsys.readouterr()
    assert code == 2 and "no robot 'zz'" in err and "Traceback" not in err
