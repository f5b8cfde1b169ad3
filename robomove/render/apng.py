"""A streaming APNG writer: animated PNG chunk by chunk, frames never kept.

An APNG is a PNG whose first image is also the first frame (PNG specification, third
edition, and the APNG extension): IHDR (8-bit palette image), PLTE, tRNS (every entry
opaque but the transparent index), acTL (frame count, loop forever), then for each frame an
fcTL chunk (its rectangle, its delay as a fraction of a second, "no disposal", blending
"over" so the transparent index keeps the previous frame's pixel) and its pixels: IDAT for
the first frame, fdAT for the others. Pixels are compressed with zlib, filter type 0 on
each row (the usual choice for palette images). The frame count must be known up front.
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

import numpy as np

from robomove.render.delta import Patch

SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC of type and data."""
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _scanlines(pixels: np.ndarray, level: int) -> bytes:
    """The zlib stream of the rows of `pixels`, each preceded by filter type 0."""
    h, w = pixels.shape
    raw = np.zeros((h, w + 1), dtype=np.uint8)
    raw[:, 1:] = pixels
    return zlib.compress(raw.tobytes(), level)


class ApngWriter:
    """Writes a looping APNG of `frames` frames to `fp`: `add(patch, delay_ms)`, `close()`."""

    def __init__(
        self,
        fp: BinaryIO,
        width: int,
        height: int,
        palette: bytes,
        *,
        transparent: int,
        frames: int,
        loop: int = 0,
        level: int = 6,
    ) -> None:
        entries = len(palette) // 3
        if not 1 <= entries <= 256:
            raise ValueError("a PNG palette has 1 to 256 entries")
        if frames < 1:
            raise ValueError("an animation needs at least one frame")
        self.fp = fp
        self.width, self.height = width, height
        self.expected = frames
        self.frames = 0
        self.level = level
        self._sequence = 0
        self._closed = False
        alpha = bytearray(b"\xff" * entries)
        if 0 <= transparent < entries:
            alpha[transparent] = 0
        fp.write(SIGNATURE)
        fp.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 3, 0, 0, 0)))
        fp.write(_chunk(b"PLTE", palette[: 3 * entries]))
        fp.write(_chunk(b"tRNS", bytes(alpha)))
        fp.write(_chunk(b"acTL", struct.pack(">II", frames, loop)))

    def _next(self) -> int:
        n = self._sequence
        self._sequence += 1
        return n

    def add(self, patch: Patch, delay_ms: int) -> None:
        """Append one frame: `patch` over the previous frame, shown `delay_ms` milliseconds."""
        if self._closed or self.frames >= self.expected:
            raise ValueError(f"the APNG was declared with {self.expected} frames")
        first = self.frames == 0
        if first and (patch.x, patch.y, patch.width, patch.height) != (
            0,
            0,
            self.width,
            self.height,
        ):
            raise ValueError("the first APNG frame covers the whole picture")
        blend = 0 if first else 1  # source for the first frame, over for the rest
        fctl = struct.pack(
            ">IIIIIHHBB",
            self._next(),
            patch.width,
            patch.height,
            patch.x,
            patch.y,
            max(0, min(65535, int(delay_ms))),
            1000,
            0,
            blend,
        )
        self.fp.write(_chunk(b"fcTL", fctl))
        data = _scanlines(np.ascontiguousarray(patch.pixels, dtype=np.uint8), self.level)
        if first:
            self.fp.write(_chunk(b"IDAT", data))
        else:
            self.fp.write(_chunk(b"fdAT", struct.pack(">I", self._next()) + data))
        self.frames += 1

    def close(self) -> None:
        """Write IEND; refuses when fewer frames came than were declared."""
        if self._closed:
            return
        if self.frames != self.expected:
            raise ValueError(f"{self.frames} frames written, {self.expected} declared")
        self.fp.write(_chunk(b"IEND", b""))
        self._closed = True
