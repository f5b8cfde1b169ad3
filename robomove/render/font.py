"""A tiny 3 x 5 bitmap font drawn straight into palette-index arrays.

Labels in the pictures are short (robot names, a clock, arrival times), so a fixed font of
hand-made glyphs keeps the rasterizer free of font files and of Pillow's text machinery: a
glyph is a boolean mask, scaled by whole pixels with ``np.kron``. Lowercase letters are drawn
as uppercase; unknown characters as a small box.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import numpy.typing as npt

GLYPH_W = 3
GLYPH_H = 5
ADVANCE = GLYPH_W + 1  # one blank column between characters

_GLYPHS: dict[str, tuple[str, str, str, str, str]] = {
    "0": ("###", "#.#", "#.#", "#.#", "###"),
    "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"),
    "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"),
    "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"),
    "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"),
    "9": ("###", "#.#", "###", "..#", "###"),
    "A": (".#.", "#.#", "###", "#.#", "#.#"),
    "B": ("##.", "#.#", "##.", "#.#", "##."),
    "C": (".##", "#..", "#..", "#..", ".##"),
    "D": ("##.", "#.#", "#.#", "#.#", "##."),
    "E": ("###", "#..", "##.", "#..", "###"),
    "F": ("###", "#..", "##.", "#..", "#.."),
    "G": (".##", "#..", "#.#", "#.#", ".##"),
    "H": ("#.#", "#.#", "###", "#.#", "#.#"),
    "I": ("###", ".#.", ".#.", ".#.", "###"),
    "J": ("..#", "..#", "..#", "#.#", ".#."),
    "K": ("#.#", "#.#", "##.", "#.#", "#.#"),
    "L": ("#..", "#..", "#..", "#..", "###"),
    "M": ("#.#", "###", "###", "#.#", "#.#"),
    "N": ("##.", "#.#", "#.#", "#.#", "#.#"),
    "O": (".#.", "#.#", "#.#", "#.#", ".#."),
    "P": ("##.", "#.#", "##.", "#..", "#.."),
    "Q": (".#.", "#.#", "#.#", "##.", ".##"),
    "R": ("##.", "#.#", "##.", "#.#", "#.#"),
    "S": (".##", "#..", ".#.", "..#", "##."),
    "T": ("###", ".#.", ".#.", ".#.", ".#."),
    "U": ("#.#", "#.#", "#.#", "#.#", "###"),
    "V": ("#.#", "#.#", "#.#", "#.#", ".#."),
    "W": ("#.#", "#.#", "###", "###", "#.#"),
    "X": ("#.#", "#.#", ".#.", "#.#", "#.#"),
    "Y": ("#.#", "#.#", ".#.", ".#.", ".#."),
    "Z": ("###", "..#", ".#.", "#..", "###"),
    " ": ("...", "...", "...", "...", "..."),
    ".": ("...", "...", "...", "...", ".#."),
    ",": ("...", "...", "...", ".#.", "#.."),
    ":": ("...", ".#.", "...", ".#.", "..."),
    "-": ("...", "...", "###", "...", "..."),
    "+": ("...", ".#.", "###", ".#.", "..."),
    "=": ("...", "###", "...", "###", "..."),
    "_": ("...", "...", "...", "...", "###"),
    "/": ("..#", "..#", ".#.", "#..", "#.."),
    "(": (".#.", "#..", "#..", "#..", ".#."),
    ")": (".#.", "..#", "..#", "..#", ".#."),
    "#": ("#.#", "###", "#.#", "###", "#.#"),
    "!": (".#.", ".#.", ".#.", "...", ".#."),
    "?": ("##.", "..#", ".#.", "...", ".#."),
    "%": ("#.#", "..#", ".#.", "#..", "#.#"),
}
_UNKNOWN = ("###", "#.#", "#.#", "#.#", "###")


def glyph(char: str) -> npt.NDArray[np.bool_]:
    """The 5 x 3 mask of one character (lowercase drawn as uppercase)."""
    rows = _GLYPHS.get(char.upper(), _UNKNOWN)
    return np.array([[c == "#" for c in row] for row in rows], dtype=np.bool_)


def text_size(text: str, scale: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of `text` drawn at integer `scale`."""
    if not text:
        return (0, 0)
    return ((len(text) * ADVANCE - 1) * scale, GLYPH_H * scale)


@lru_cache(maxsize=4096)
def text_mask(text: str, scale: int = 1) -> npt.NDArray[np.bool_]:
    """The boolean mask of `text` at integer `scale` (cached: labels repeat every frame).

    >>> text_mask("1").astype(int).tolist()[0]
    [0, 1, 0]
    >>> text_mask("10", 2).shape
    (10, 14)
    """
    if scale < 1:
        raise ValueError("text scale must be a whole number of at least 1")
    w, h = text_size(text, 1)
    mask = np.zeros((h, max(w, 0)), dtype=np.bool_)
    for i, ch in enumerate(text):
        mask[:, i * ADVANCE : i * ADVANCE + GLYPH_W] = glyph(ch)
    if scale > 1:
        mask = np.kron(mask, np.ones((scale, scale), dtype=np.bool_)).astype(np.bool_)
    mask.setflags(write=False)
    return mask


def draw_text(
    canvas: npt.NDArray[np.uint8], text: str, x: int, y: int, ink: int, scale: int = 1
) -> None:
    """Draw `text` with its top-left corner at pixel (x, y), clipped to the canvas."""
    if not text:
        return
    mask = text_mask(text, scale)
    h, w = mask.shape
    ch, cw = canvas.shape
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, cw), min(y + h, ch)
    if x0 >= x1 or y0 >= y1:
        return
    sub = mask[y0 - y : y1 - y, x0 - x : x1 - x]
    canvas[y0:y1, x0:x1][sub] = ink
