"""Frame differences: the smallest rectangle that changed, unchanged pixels made transparent.

An animation stores each frame as a patch over the one before it: `FrameDelta.patch(frame)`
returns the bounding rectangle of the pixels that differ from the previous frame, with the
pixels inside it that did not change set to the transparent index (the writers declare that
index transparent, so the decoder keeps what was there). The first frame is the whole
picture. Only the previous frame is kept, so memory does not grow with the frame count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Frame = npt.NDArray[np.uint8]


@dataclass(frozen=True)
class Patch:
    """A rectangle of a frame: top-left corner (x, y) and its pixels (rows, columns)."""

    x: int
    y: int
    pixels: Frame

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])


def changed_box(a: Frame, b: Frame) -> tuple[int, int, int, int] | None:
    """(row0, row1, col0, col1), ends exclusive, bounding the pixels where a and b differ.

    >>> a = np.zeros((4, 5), np.uint8); b = a.copy(); b[1, 2] = b[2, 3] = 7
    >>> changed_box(a, b), changed_box(a, a)
    ((1, 3, 2, 4), None)
    """
    diff = a != b
    rows = np.flatnonzero(diff.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(diff[rows[0] : rows[-1] + 1].any(axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


class FrameDelta:
    """Turns successive full frames into patches over the previous frame.

    `transparent` is the palette index that marks "unchanged"; frames must never draw it.
    A frame identical to the previous one becomes a single transparent pixel (an animation
    needs a picture for every delay).
    """

    def __init__(self, transparent: int) -> None:
        self.transparent = transparent
        self._previous: Frame | None = None

    def patch(self, frame: Frame) -> Patch:
        previous = self._previous
        if previous is None or previous.shape != frame.shape:
            self._previous = frame.copy()
            return Patch(0, 0, self._previous.copy())
        box = changed_box(previous, frame)
        if box is None:
            return Patch(0, 0, np.full((1, 1), self.transparent, dtype=np.uint8))
        r0, r1, c0, c1 = box
        new = frame[r0:r1, c0:c1]
        old = previous[r0:r1, c0:c1]
        pixels = np.where(new == old, np.uint8(self.transparent), new).astype(np.uint8)
        old[...] = new  # the previous frame becomes this one, in place
        return Patch(c0, r0, pixels)
