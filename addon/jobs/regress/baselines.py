"""Baselines: one EXR per shot and baseline.json saying what rendered them; read header first, written
all or none."""
from __future__ import annotations

import contextlib
import json
import os
import struct
import sys
import tempfile

import OpenEXR
import numpy as np

from .. import exr_child
from ...files.atomic_write import check_distinct, check_folder, check_outside, check_target, inside
from ...files.safe_input import json_value, read_file, read_json
from ...strands import HairError
from .plan import EXR_HEADER_BYTES, EXR_MAGIC, FAILURES, MAX_CHANNELS, MAX_META_BYTES, META, Shot, THUMBS


# -- baselines -------------------------------------------------------------------------------
def baseline_path(folder: str, shot: Shot) -> str:
    return os.path.join(folder, shot.name + ".exr")


def check_baseline_folder(folder: str, update: bool) -> None:
    """``--baseline``: a folder of baselines to compare with, or (``--update``) one that can be
    written or made."""
    if update:
        check_folder(folder, "--baseline")
        return
    if not folder:
        raise HairError("the folder path is empty", "--baseline")
    if not os.path.isdir(folder):
        what = "no such folder" if not os.path.exists(folder) else "not a folder"
        raise HairError(f"--baseline: {what} (make the baselines with --update)", folder)


def check_apart(outputs, baseline: str, out: str) -> None:
    """Before any work: no report (``outputs``: (path, flag) pairs) inside the --baseline folder
    or --out's picture folders, and no picture folder inside the baselines."""
    check_outside(outputs, baseline, "the --baseline folder")
    for sub in (THUMBS, FAILURES):
        pictures = os.path.join(out, sub)
        check_outside(outputs, pictures, f"--out's {sub}/ folder, where this run's pictures go")
        if inside(pictures, baseline):
            raise HairError(f"--out puts its {sub}/ pictures inside the --baseline folder; give another --out", out)


def check_baseline_targets(folder: str, shots: list, sources: list) -> None:
    """``--update``: every baseline this run replaces can be replaced (not a folder, a FIFO, ...)
    and none is an input."""
    targets = [(baseline_path(folder, s), "--baseline") for s in shots] + [(os.path.join(folder, META), "--baseline")]
    if os.path.isdir(folder):
        for path, flag in targets:
            check_target(path, flag)
    check_distinct(targets, sources)


def _string_list(record: dict, key: str, where: str, required: bool = True):
    value = json_value(record, key, (list,), where, required=required)
    for i, item in enumerate(value or ()):
        if not isinstance(item, str):
            raise HairError(f"field '{key}[{i}]' must be str, not {type(item).__name__}", where)
    return value


def read_meta(folder: str) -> dict:
    """baseline.json, validated ({} when the folder has none)."""
    path = os.path.join(folder, META)
    if not os.path.lexists(path):
        return {}
    meta = read_json(path, "a baseline description", MAX_META_BYTES)
    if not isinstance(meta, dict):
        raise HairError(f"not a baseline description (expected an object, found {type(meta).__name__})", path)
    json_value(meta, "tier", (str,), path)
    for key in ("renderer", "scene"):
        json_value(meta, key, (str,), path, required=False)
    _string_list(meta, "shots", path, required=False)
    return meta


def missing_baselines(folder: str, shots: list) -> list:
    """The shots' baselines that are not there; one there but not a regular file (a FIFO, a
    folder, a link to a device) or without an EXR header is refused."""
    missing = []
    for shot in shots:
        path = baseline_path(folder, shot)
        if not os.path.lexists(path):
            missing.append(path)
        else:
            exr_header(path)        # a regular file with an EXR header, before any render
    return missing


def check_tier(meta: dict, tier: str, renderer: str, folder: str, allow: bool) -> None:
    """Baselines rendered at another GL tier differ by design (no linked lists at 3.3): a
    comparison across tiers is refused unless asked for."""
    theirs = meta.get("tier")
    if theirs and theirs != tier and not allow:
        raise HairError(f"the baselines were rendered at GL tier {theirs} ({meta.get('renderer', '?')}), this run "
                        f"is tier {tier} ({renderer}); compare across tiers with --allow-tier-change", folder)


def exr_header(path: str) -> tuple:
    """(height, width, channels) from an EXR's first header, before any pixel is read."""
    data = read_file(path, head=EXR_HEADER_BYTES)
    if len(data) < 8 or struct.unpack_from("<i", data)[0] != EXR_MAGIC:
        raise HairError("not an EXR file (no EXR magic number)", path)
    attributes, pos = {}, 8
    while True:
        name_end = data.find(b"\0", pos, pos + 256)
        if name_end < 0:
            raise HairError(f"not a readable baseline EXR (its header is cut off or over {EXR_HEADER_BYTES} bytes)",
                            path)
        name, pos = data[pos:name_end], name_end + 1
        if not name:
            break
        type_end = data.find(b"\0", pos, pos + 256)
        if type_end < 0 or type_end + 5 > len(data):
            raise HairError("not a readable baseline EXR (a header attribute is cut off)", path)
        size = struct.unpack_from("<i", data, type_end + 1)[0]
        pos = type_end + 5
        if size < 0 or pos + size > len(data):
            raise HairError("not a readable baseline EXR (a header attribute is cut off)", path)
        attributes[name] = (data[name_end + 1:type_end], data[pos:pos + size])
        pos += size
    kind, box = attributes.get(b"dataWindow", (b"", b""))
    if kind != b"box2i" or len(box) != 16:
        raise HairError("not a readable baseline EXR (no dataWindow in its header)", path)
    x0, y0, x1, y1 = struct.unpack("<4i", box)
    if x1 < x0 or y1 < y0:
        raise HairError(f"not a readable baseline EXR (an empty dataWindow {x0},{y0}..{x1},{y1})", path)
    chlist, count, pos = attributes.get(b"channels", (b"", b"\0"))[1], 0, 0
    while 0 <= pos < len(chlist) and chlist[pos:pos + 1] != b"\0":   # name, NUL, 16 bytes of layout
        pos = chlist.find(b"\0", pos)
        pos, count = (pos + 17, count + 1) if pos >= 0 else (-1, count)
    return y1 - y0 + 1, x1 - x0 + 1, count


@contextlib.contextmanager
def _stderr_captured():
    """fd 2 into a temporary file for the block (OpenEXR's C library prints its complaints
    there); yields a function that returns what was printed."""
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(captured.fileno(), 2)
            yield lambda: (captured.seek(0), captured.read().decode("utf-8", "replace"))[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def read_baseline(folder: str, shot: Shot, shape: tuple | None = None) -> np.ndarray:
    """The shot's baseline as float32 RGBA. Given the run's ``shape`` (height, width), a
    baseline of another size is not read: a zero-stride view of its size stands for it (judge
    fails the shot on its size), so a header claiming 60000² pixels allocates nothing."""
    path = baseline_path(folder, shot)
    height, width, count = exr_header(path)
    if shape is not None and (height, width) != tuple(shape[:2]):
        return np.broadcast_to(np.zeros(4, np.float32), (height, width, 4))
    if count > MAX_CHANNELS:
        raise HairError(f"the EXR holds {count} channels; a baseline holds R, G, B and A", path)
    try:
        if exr_child.wanted():
            channels = exr_child.read(path)
        else:
            with _stderr_captured() as printed:
                try:
                    with OpenEXR.File(path) as exr:
                        channels = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
                except Exception as exc:  # noqa: BLE001 - OpenEXR raises bare RuntimeErrors: name the file
                    said = printed().strip().splitlines()
                    raise HairError(f"not a readable baseline EXR ({exc}{'; ' + said[-1] if said else ''})",
                                    path) from None
        if "RGBA" in channels and channels["RGBA"].ndim == 3:
            rgba = channels["RGBA"]
        elif all(c in channels for c in "RGBA"):
            rgba = np.stack([channels[c] for c in "RGBA"], axis=-1)
        else:
            raise HairError("a baseline needs R, G, B and A channels", path)
        rgba = np.asarray(rgba, np.float32)
    except HairError:
        raise
    except (ValueError, TypeError) as exc:     # channels of other sizes (subsampled) or kinds
        raise HairError(f"not a baseline's R, G, B and A channels ({exc})", path) from None
    if rgba.shape != (height, width, 4):
        raise HairError(f"its pixels are {rgba.shape}, its header says {height}x{width} RGBA", path)
    if not np.isfinite(rgba).all():
        raise HairError("the baseline holds non-finite pixels", path)
    return rgba


class BaselineWriter:
    """``--update``: every shot's EXR and baseline.json staged beside the old ones and
    renamed only when all are written (an interrupted update leaves the old baselines)."""

    def __init__(self, folder: str, batch):
        self.folder, self.batch = folder, batch
        batch.folder(folder, "--baseline")

    def add(self, shot: Shot, rgba: np.ndarray) -> None:
        path = baseline_path(self.folder, shot)
        check_target(path, "--baseline")
        tmp = self.batch.add(path, ".exr", "--baseline")
        channels = {c: np.ascontiguousarray(rgba[..., i], np.float32) for i, c in enumerate("RGBA")}
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        if exr_child.wanted():
            exr_child.write(tmp, header, channels)      # a Blender program: its own OpenEXR collides
        else:
            OpenEXR.File(header, channels).write(tmp)

    def finish(self, meta: dict) -> None:
        path = os.path.join(self.folder, META)
        with open(self.batch.add(path, ".json", "--baseline"), "w") as handle:
            json.dump(meta, handle, indent=1, allow_nan=False)


# -- verdicts and pictures -------------------------------------------------------------------
