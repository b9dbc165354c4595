"""Test images that show their own frame number, readable back after lossy video coding.

Example:
    >>> from camera_frames import index_image, read_index
    >>> read_index(index_image(1234))
    1234

A frame shows its number as 12 bits, one 40 x 40 block each (white = 1), on a row across the
top, with the complement on the row below (so a block that cannot be read makes the check
fail instead of reading a wrong number), on a grey background. A test helper, not part of the
library.
"""

from __future__ import annotations

import numpy as np

BITS = 12
BLOCK = 40
SIZE = (BITS * BLOCK + 16, 2 * BLOCK + 40)  # (width, height): 496 x 120


def index_image(k: int, size: tuple[int, int] = SIZE) -> np.ndarray:
    """An (H, W, 3) uint8 image showing the number ``k`` (0 <= k < 4096)."""
    w, h = size
    img = np.full((h, w, 3), 96, np.uint8)
    for b in range(BITS):
        bit = (k >> (BITS - 1 - b)) & 1
        x = 8 + b * BLOCK
        img[8 : 8 + BLOCK, x : x + BLOCK] = 255 * bit
        img[8 + BLOCK : 8 + 2 * BLOCK, x : x + BLOCK] = 255 * (1 - bit)
    return img


def read_index(img: np.ndarray) -> int | None:
    """The number an :func:`index_image` shows (None when its blocks do not read as one)."""
    a = np.asarray(img)[..., :3].astype(np.float64).mean(axis=2)
    k = 0
    for b in range(BITS):
        x = 8 + b * BLOCK + BLOCK // 2
        top = a[8 + 10 : 8 + BLOCK - 10, x - 10 : x + 10].mean()
        low = a[8 + BLOCK + 10 : 8 + 2 * BLOCK - 10, x - 10 : x + 10].mean()
        if abs(top - low) < 100:
            return None
        k = (k << 1) | int(top > low)
    return k


def write_index_stream(recording_path, name: str, numbers, times, n_images: int | None = None):
    """Give a recording the camera stream ``name``: the log's rows ``numbers`` at ``times``,
    matched as the import matches them to a video of ``n_images`` frames (default: one past the
    last number), each image showing its log frame number. Returns (stream, report)."""
    from neme.camera.frames import match_frames
    from neme.camera.sidecar import write_stream

    numbers = np.asarray(numbers)
    n = int(numbers.max()) + 1 if n_images is None else n_images
    table, report = match_frames(numbers, times, n_images=n, camera=name)
    frames = ((row, index_image(int(k))) for row, k in enumerate(table.source_index))
    return write_stream(recording_path, name, frames, table, report=report), report
