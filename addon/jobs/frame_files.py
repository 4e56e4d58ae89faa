"""A rendered Frame on disk: multi-channel OpenEXR and the JSON report.

EXR channels: R, G, B, A (linear, premultiplied), Z (camera distance; the
background keeps a large finite value as Blender's Z pass does) and one
channel per AOV (``coverage``, ``shadow``, ``ao`` …). The OpenEXR binding
writes strided arrays as garbage without an error, so every channel is made
C-contiguous first. Writes go to a temporary file and are renamed.
"""
from __future__ import annotations

import json

import numpy as np
import OpenEXR

from ..files.atomic_write import replaced_on_success
from . import exr_child
from ..strands import HairError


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
        if exr_child.wanted():
            exr_child.write(tmp, header, channels)
        else:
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
    try:
        text = json.dumps(report, indent=2, allow_nan=False)
    except ValueError:
        raise HairError("the report holds a non-finite number; refusing to write it", path) from None
    with replaced_on_success(path, ".json") as tmp:
        with open(tmp, "w") as handle:
            handle.write(text)
