"""The X screen as pixels: ``xwd -root`` read with numpy, and PNG files written with zlib.

Blender's own screenshot operator is black on 4.3's OpenGL backend under Xvfb, so every
window grabs the X root window. Reading xwd's dump here keeps ImageMagick out of both
Blenders (only 24-bit TrueColor in 32-bit pixels, what Xvfb's ``-screen WxHx24`` serves).
"""
import struct
import subprocess
import zlib

import numpy as np

XWD_HEADER = struct.Struct(">25I")


def grab() -> np.ndarray:
    """The whole X screen, (H, W, 3) uint8 RGB, row 0 at the top."""
    return parse_xwd(subprocess.run(["xwd", "-root", "-silent"], check=True, capture_output=True).stdout)


def parse_xwd(data: bytes) -> np.ndarray:
    (header_size, _version, _format, depth, width, height, _offset, byte_order, _unit, _unit_order, _pad,
     bits_per_pixel, bytes_per_line, _visual, red_mask, green_mask, blue_mask, _bits_rgb, _entries,
     ncolors, *_rest) = XWD_HEADER.unpack_from(data)
    if (depth, bits_per_pixel) != (24, 32):
        raise ValueError(f"xwd dump is {depth}-bit in {bits_per_pixel}-bit pixels; expected 24 in 32")
    start = header_size + 12 * ncolors
    rows = np.frombuffer(data, np.uint8, height * bytes_per_line, start).reshape(height, bytes_per_line)
    pixels = rows[:, :4 * width].copy().view(">u4" if byte_order else "<u4").reshape(height, width)
    channels = [(pixels & mask) >> (mask & -mask).bit_length() - 1 for mask in (red_mask, green_mask, blue_mask)]
    return np.stack(channels, axis=-1).astype(np.uint8)


def write_png(path: str, rgb: np.ndarray) -> None:
    """An 8-bit RGB PNG (filter 0 on every row)."""
    rgb = np.ascontiguousarray(rgb, np.uint8)
    height, width = rgb.shape[:2]
    raw = np.concatenate([np.zeros((height, 1), np.uint8), rgb.reshape(height, -1)], axis=1).tobytes()

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    with open(path, "wb") as handle:
        handle.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
