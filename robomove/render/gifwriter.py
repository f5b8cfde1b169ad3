"""A streaming GIF89a writer: frames are encoded as they come and never kept.

The file is written block by block (GIF89a specification): the header and logical screen
descriptor with one global colour table, the NETSCAPE2.0 extension that makes it loop, and
for each frame a graphic control extension (delay in hundredths of a second, "do not
dispose", the transparent index) followed by an image descriptor for the patch's rectangle
and its LZW-compressed pixels (Pillow's GIF encoder, through ``Image.tobytes("gif")``). No
frame has a local colour table. The caller owns the file object (robomove.render.gif
writes into a temporary file and renames it into place).
"""

from __future__ import annotations

import struct
from typing import BinaryIO

import numpy as np
from PIL import Image

from robomove.render.delta import Patch

LZW_MIN_CODE_SIZE = 8  # what Pillow's encoder emits for palette images
MAX_SIDE = 65535


def _table_bits(entries: int) -> int:
    """The GIF colour-table size field: the table holds 2 ** (bits + 1) entries.

    >>> _table_bits(2), _table_bits(64), _table_bits(128), _table_bits(256)
    (0, 5, 6, 7)
    """
    bits = max(0, (entries - 1).bit_length() - 1)
    return min(bits, 7)


class GifWriter:
    """Writes a looping GIF to `fp`: `add(patch, delay_cs)` per frame, then `close()`.

    `palette` is the flat R, G, B byte string (at most 256 entries; padded to a power of
    two); `transparent` is the index that leaves a pixel as the previous frame had it.
    """

    def __init__(
        self,
        fp: BinaryIO,
        width: int,
        height: int,
        palette: bytes,
        *,
        transparent: int,
        loop: int = 0,
    ) -> None:
        if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
            raise ValueError(
                f"a GIF frame is 1 to {MAX_SIDE} pixels a side, not {width} x {height}"
            )
        entries = len(palette) // 3
        if not 1 <= entries <= 256:
            raise ValueError("a GIF palette has 1 to 256 entries")
        bits = _table_bits(entries)
        table = palette + bytes(3 * (2 ** (bits + 1) - entries))
        self.fp = fp
        self.width, self.height = width, height
        self.transparent = transparent
        self.frames = 0
        self._closed = False
        fp.write(b"GIF89a" + struct.pack("<HHBBB", width, height, 0x80 | (7 << 4) | bits, 0, 0))
        fp.write(table)
        fp.write(b"\x21\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", loop) + b"\x00")

    def add(self, patch: Patch, delay_cs: int) -> None:
        """Append one frame: `patch` drawn over the previous frame, shown `delay_cs`."""
        if self._closed:
            raise ValueError("the GIF is already closed")
        if patch.x + patch.width > self.width or patch.y + patch.height > self.height:
            raise ValueError("the patch lies outside the frame")
        packed = (1 << 2) | 1  # disposal 1 (leave in place), transparent colour present
        delay = max(0, min(65535, int(delay_cs)))
        self.fp.write(
            b"\x21\xf9\x04" + struct.pack("<BHB", packed, delay, self.transparent) + b"\x00"
        )
        self.fp.write(
            b"\x2c" + struct.pack("<HHHHB", patch.x, patch.y, patch.width, patch.height, 0)
        )
        pixels = np.ascontiguousarray(patch.pixels, dtype=np.uint8)
        image = Image.frombuffer("P", (patch.width, patch.height), pixels, "raw", "P", 0, 1)
        self.fp.write(bytes([LZW_MIN_CODE_SIZE]))
        self.fp.write(image.tobytes("gif", "P"))
        self.fp.write(b"\x00")  # end of the image's data sub-blocks
        self.frames += 1

    def close(self) -> None:
        """Write the trailer; the file is complete after this."""
        if not self._closed:
            self.fp.write(b"\x3b")
            self._closed = True
