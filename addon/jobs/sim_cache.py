"""A Blender object's baked simulation: one ``frame_NNNNNN.npz`` per frame in its cache folder,
each holding ``points`` (P, 3) float32 in the object's own space (so a baked frame follows the
object's transform, as Blender's point caches do), ``offsets`` (strands + 1) and ``frame``.

One file per frame, not one SIM.npz (sim_job.py) for the whole run: the viewport reads one frame
at a time, and a frame can be checked alone. No bpy: the Blender side gives the folder."""
from __future__ import annotations

import io
import os
import re
import zipfile

import numpy as np

from ..files.safe_input import read_file
from ..strands import HairError

FRAME_FILE = re.compile(r"frame_(-?\d+)\.npz$")


def frame_path(folder: str, frame: int) -> str:
    sign = "-" if frame < 0 else ""
    return os.path.join(folder, f"frame_{sign}{abs(int(frame)):06d}.npz")


def frame_files(folder: str) -> dict:
    """{frame: path} of the baked frames in ``folder`` (none when it does not exist)."""
    try:
        names = os.listdir(folder)
    except (FileNotFoundError, NotADirectoryError):
        return {}
    except OSError as exc:
        raise HairError(f"cannot list the cache folder ({exc.strerror})", folder) from None
    found = {}
    for name in names:
        match = FRAME_FILE.fullmatch(name)
        if match:
            found[int(match.group(1))] = os.path.join(folder, name)
    return found


def write_frame(tmp: str, path: str, points: np.ndarray, offsets: np.ndarray, frame: int) -> None:
    """One frame at the temporary ``tmp`` (renamed over ``path`` by the caller's batch)."""
    if not np.isfinite(points).all():
        raise HairError(f"frame {frame} holds non-finite points; nothing written", path)
    with open(tmp, "wb") as handle:
        np.savez(handle, points=np.ascontiguousarray(points, np.float32), offsets=np.asarray(offsets, np.int64),
                 frame=np.int64(frame))


def read_frame(path: str, offsets: np.ndarray, frame: int) -> np.ndarray:
    """The baked points of ``frame`` from ``path``, checked against the hair's ``offsets`` now
    (HairError naming the file when it is not a frame of this hair)."""
    try:
        with np.load(io.BytesIO(read_file(path)), allow_pickle=False) as data:
            points, baked_offsets, baked_frame = data["points"], data["offsets"], data["frame"]
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise HairError(f"not a baked hair frame ({exc})", path) from None
    if points.dtype != np.float32 or points.ndim != 2 or points.shape[1] != 3 or baked_offsets.ndim != 1 \
            or not len(baked_offsets) or baked_frame.shape != () or int(baked_frame) != frame:
        raise HairError(f"not baked hair frame {frame} (points {points.dtype} {points.shape}, frame "
                        f"{baked_frame.tolist()})", path)
    if not np.array_equal(baked_offsets, offsets):
        raise HairError(f"was baked from {len(baked_offsets) - 1} strands of {int(baked_offsets[-1])} points; the "
                        f"hair has {len(offsets) - 1} of {int(offsets[-1])} now: free the bake or bake again", path)
    return points
