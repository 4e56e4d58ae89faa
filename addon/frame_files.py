"""A rendered Frame on disk: multi-channel OpenEXR and the JSON report.

EXR channels: R, G, B, A (linear, premultiplied), Z (camera distance; the
background keeps a large finite value as Blender's Z pass does) and one
channel per AOV (``coverage``, ``shadow``, ``ao`` …). The OpenEXR binding
writes strided arrays as garbage without an error, so every channel is made
C-contiguous first. Writes go to a temporary file and are renamed.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile

import numpy as np
import OpenEXR

from .strands import HairError


def _temp_beside(path: str, suffix: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise HairError("output folder does not exist", path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".~", suffix=suffix, dir=folder)
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", path) from None
    os.close(fd)
    return tmp


@contextlib.contextmanager
def replaced_on_success(path: str, suffix: str):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success."""
    tmp = _temp_beside(path, suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def frame_channels(frame) -> dict:
    """name → C-contiguous float32 (H, W) array, every value finite."""
    channels = {name: frame.color[..., i] for i, name in enumerate("RGBA")}
    channels["Z"] = frame.depth
    channels["coverage"] = frame.coverage
    for name, image in frame.aovs.items():
        channels[name] = image
    out = {}
    for name, image in channels.items():
        image = np.ascontiguousarray(image, dtype=np.float32)
        if not np.isfinite(image).all():
            raise HairError(f"channel {name} holds non-finite values; refusing to write it")
        out[name] = image
    return out


def write_exr(path: str, frame) -> None:
    channels = frame_channels(frame)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with replaced_on_success(path, ".exr") as tmp:
        OpenEXR.File(header, channels).write(tmp)


def read_exr(path: str) -> dict:
    """name → (H, W) float32 array (RGBA split back into R, G, B, A)."""
    with OpenEXR.File(path) as exr:
        raw = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
    out = {}
    for name, pixels in raw.items():
        if pixels.ndim == 3:
            out.update({n: pixels[..., i] for i, n in enumerate(name if len(name) == pixels.shape[2] else "RGBA")})
        else:
            out[name] = pixels
    return out


def write_report(path: str, report: dict) -> None:
    with replaced_on_success(path, ".json") as tmp:
        with open(tmp, "w") as handle:
            json.dump(report, handle, indent=2)
