"""Bake and free a hair object's simulation: every frame from its start to the scene's end
stepped live (an earlier bake is not read) and written as one point-cache file per frame
(sim_cache.py). The files are staged beside their targets and renamed together once every
frame is written, so a bake that fails leaves the earlier one as it was; once the new one is in
place, frames of the earlier one outside its range are removed."""
from __future__ import annotations

import os

import bpy

from ..files.atomic_write import staged_outputs
from ..jobs.sim_cache import frame_files, frame_path, write_frame
from ..strands import HairError
from . import sim_runtime
from .hair_io import curve_positions
from .sim_scene import cache_folder, simulation_settings, start_frame


def bake(obj, scene, progress=None) -> dict:
    """Write the object's frames; {frames, folder}. ``progress(done)`` after each frame."""
    if simulation_settings(obj) is None:
        raise HairError(f"object {obj.name!r} has no simulation to bake (a Curves object with its Simulation on)")
    folder = cache_folder(obj)
    start, end = start_frame(obj, scene), scene.frame_end
    if end < start:
        raise HairError(f"object {obj.name!r}: the simulation starts at frame {start}, after the scene's end "
                        f"frame {end}: nothing to bake")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise HairError(f"cannot make the cache folder ({exc.strerror})", folder) from None
    earlier = frame_files(folder)
    with staged_outputs() as batch, sim_runtime.own_frame_changes(scene):
        for frame in range(start, end + 1):
            scene.frame_set(frame)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            local, offsets = curve_positions(obj.evaluated_get(depsgraph).data)
            points = sim_runtime.simulated_positions(obj, depsgraph, replay=True, use_bake=False)
            path = frame_path(folder, frame)
            write_frame(batch.add(path, ".npz", "bake"), path, local if points is None else points, offsets, frame)
            if progress is not None:
                progress(frame - start + 1)
    for frame, path in earlier.items():
        if not start <= frame <= end:
            remove_frame(path)
    return {"frames": end - start + 1, "folder": folder}


def free_bake(obj) -> int:
    """Remove the object's baked frames; how many there were."""
    folder = cache_folder(obj, required=False)
    files = frame_files(folder) if folder is not None else {}
    for path in files.values():
        remove_frame(path)
    return len(files)


def remove_frame(path: str) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise HairError(f"cannot remove the baked frame ({exc.strerror})", path) from None
