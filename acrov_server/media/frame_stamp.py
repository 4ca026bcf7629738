"""A frame's number and capture time drawn in its pixels as a bar code (and as text), and read back.

The bar code is three rows of 32 cells across the top of the image: the frame number (32 bits),
the capture time in milliseconds since the Unix epoch (48 bits) and a 16-bit check sum. Cells are
black or white, a whole cell wide, so they survive JPEG, MPEG-2 and H.264 at ordinary quality and
any scaling; :func:`read_stamp` samples each cell's centre. Tests use it to tell which frame a
recording or the console shows, independently of any index or header.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Stamp", "STAMP_ROWS", "draw_stamp", "read_stamp"]

#: Rows of cells (frame number, capture time, check sum), 32 cells each.
STAMP_ROWS = 3
_CELLS = 32


@dataclass(frozen=True, slots=True)
class Stamp:
    """What a test camera's frame says about itself."""

    frame: int
    capture_unix_s: float


def _bits(stamp: Stamp) -> list[int]:
    ms = int(round(stamp.capture_unix_s * 1000.0)) & ((1 << 48) - 1)
    n = stamp.frame & 0xFFFFFFFF
    check = (n + (ms & 0xFFFF) + ((ms >> 16) & 0xFFFF) + (ms >> 32) + 0x5A5A) & 0xFFFF
    word = (n << 64) | (ms << 16) | check
    return [(word >> (95 - i)) & 1 for i in range(96)]


def _cell_size(width: int, height: int) -> tuple[int, int]:
    return max(1, width // _CELLS), max(4, height // 30)


def draw_stamp(image: Any, stamp: Stamp) -> None:
    """Draw ``stamp`` on a Pillow RGB ``image`` (in place): the bar code at the top, the text under it."""
    from PIL import ImageDraw

    draw = ImageDraw.Draw(image)
    cw, ch = _cell_size(*image.size)
    for i, bit in enumerate(_bits(stamp)):
        row, col = divmod(i, _CELLS)
        x, y = col * cw, row * ch
        draw.rectangle((x, y, x + cw - 1, y + ch - 1), fill=(255, 255, 255) if bit else (0, 0, 0))
    draw.text((4, STAMP_ROWS * ch + 4), f"frame {stamp.frame}  capture {stamp.capture_unix_s:.3f}",
              fill=(255, 255, 0))


def read_stamp(pixels: Any) -> Stamp | None:
    """The stamp of an image (Pillow image or an H x W x 3 array); None if there is none or it does not check."""
    arr = np.asarray(pixels.convert("L") if hasattr(pixels, "convert") else pixels, dtype=float)
    if arr.ndim == 3:
        arr = arr.mean(axis=2)
    height, width = arr.shape
    cw, ch = _cell_size(width, height)
    bits = []
    for i in range(96):
        row, col = divmod(i, _CELLS)
        y, x = row * ch + ch // 2, col * cw + cw // 2
        patch = arr[max(0, y - ch // 4): y + ch // 4 + 1, max(0, x - cw // 4): x + cw // 4 + 1]
        bits.append(1 if patch.mean() > 127.5 else 0)
    word = 0
    for bit in bits:
        word = (word << 1) | bit
    n, ms, check = word >> 64, (word >> 16) & ((1 << 48) - 1), word & 0xFFFF
    if (n + (ms & 0xFFFF) + ((ms >> 16) & 0xFFFF) + (ms >> 32) + 0x5A5A) & 0xFFFF != check:
        return None
    return Stamp(frame=n, capture_unix_s=ms / 1000.0)
