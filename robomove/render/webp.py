"""Animated WebP through Pillow, fed one frame at a time.

Pillow's WebP writer hands each frame to libwebp's animation encoder as it reads it from a
multi-frame image (``n_frames``, ``seek``), so `FrameFeed` is such an image whose frames
are drawn on demand: only the frame being encoded is in memory, plus what libwebp keeps
to compute its own sub-frame differences. Frames are encoded losslessly (flat colours and
a pixel font: lossless WebP is sharper than lossy and, with some compression effort, smaller
than GIF). libwebp's lossless "quality" is effort, not fidelity: at 0 the files come out ten
times larger than the GIF, at 25 with method 1 a half to a third of it (docs/benchmarks.md).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence

from PIL import Image

from robomove.render.raster import PALETTE_ARRAY, Frame


class FrameFeed(Image.Image):
    """A read-forward multi-frame RGB image whose `count` frames come from `frames`.

    `seek(k)` draws frame k (frames are asked for in order, each once); `on_frame` is
    called with the number of frames drawn so far.
    """

    def __init__(
        self,
        frames: Iterator[Frame],
        count: int,
        on_frame: Callable[[int], None] | None = None,
    ) -> None:
        super().__init__()
        self.n_frames = count
        self._frames = frames
        self._position = -1
        self._on_frame = on_frame
        self.seek(0)

    def seek(self, frame: int) -> None:
        if frame <= self._position:
            return  # Pillow rewinds to the first frame when done: nothing left to show
        if frame != self._position + 1 or frame >= self.n_frames:
            raise EOFError(f"frame {frame} asked for after frame {self._position}")
        picture = Image.fromarray(PALETTE_ARRAY[next(self._frames)], "RGB")
        self.im = picture.im
        self._mode = picture.mode
        self._size = picture.size
        self._position = frame
        if self._on_frame is not None:
            self._on_frame(frame + 1)

    def tell(self) -> int:
        return self._position


def write_webp(
    frames: Iterator[Frame],
    durations_ms: Sequence[int],
    path: str | os.PathLike[str],
    *,
    on_frame: Callable[[int], None] | None = None,
) -> None:
    """Encode `frames` (as many as `durations_ms`) as a looping lossless WebP at `path`."""
    feed = FrameFeed(frames, len(durations_ms), on_frame)
    feed.save(
        path,
        format="WEBP",
        save_all=True,
        duration=list(durations_ms),
        loop=0,
        lossless=True,
        quality=25,
        method=1,
        kmin=0,
        kmax=0,  # no key frames inserted after the first: they would be stored whole
    )
