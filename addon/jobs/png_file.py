"""8-bit RGB(A) PNG files from numpy without bpy or an imaging package (the regression
summary's and the quality report's thumbnails and FLIP maps, written where only numpy and
zlib are at hand), and the colour ramp those FLIP maps are drawn in."""
from __future__ import annotations

import struct
import zlib

import numpy as np

from ..files.atomic_write import replaced_on_success


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def error_colours(errors: np.ndarray) -> np.ndarray:
    """A FLIP map in a dark-to-bright ramp (black 0, red 0.5, yellow-white 1)."""
    e = np.clip(errors, 0.0, 1.0)[..., None]
    return np.concatenate([np.clip(2 * e, 0, 1), np.clip(2 * e - 0.6, 0, 1), np.clip(3 * e - 2, 0, 1)], axis=-1)


def png_bytes(image: np.ndarray) -> bytes:
    """``image`` (H, W, 3 or 4) in [0, 1] (rows top first) as PNG bytes; NaN writes as 0."""
    pixels = np.clip(np.nan_to_num(np.asarray(image, np.float64)), 0.0, 1.0)
    if pixels.ndim != 3 or pixels.shape[2] not in (3, 4) or not pixels.shape[0] or not pixels.shape[1]:
        raise ValueError(f"expected a non-empty (H, W, 3|4) image, got {pixels.shape}")
    h, w, c = pixels.shape
    rows = np.empty((h, 1 + w * c), np.uint8)
    rows[:, 0] = 0                                   # filter: none
    rows[:, 1:] = np.round(pixels * 255.0).astype(np.uint8).reshape(h, w * c)
    header = struct.pack(">IIBBBBB", w, h, 8, 6 if c == 4 else 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
            + _chunk(b"IEND", b""))


def write_png(path: str, image: np.ndarray, label: str = "output") -> None:
    data = png_bytes(image)
    with replaced_on_success(path, ".png", label) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(data)
