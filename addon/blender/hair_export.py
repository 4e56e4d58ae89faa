"""Scene hair → hair file and hair file → Curves objects: the work behind the File menu
operators and the CLI verbs, shared by both. Which format a file is, and its reader and
writer, come from the format registry (addon/formats/registry.py)."""
from __future__ import annotations

import os

import bpy
import numpy as np

from ..files.safe_input import regular_file
from ..formats import registry
from ..formats.base import ReadOptions, WriteOptions
from ..axes import Y_UP_TO_Z_UP, Z_UP_TO_Y_UP, scaled
from ..strands import HairError, StrandSet, concatenate
from . import properties, sim_runtime
from .evaluated_curves import drawn_strands, evaluated_strands
from .hair_io import add_curves_object, curves_to_strands, hair_objects, object_color_name, object_to_strands

UP_AXES = {"Z": None, "Y": Z_UP_TO_Y_UP}


def object_strands(obj, depsgraph, evaluated: bool = True, replay: bool = True,
                   surface_uv: bool = False, evaluated_curves: bool = False, drawn: bool = False) -> StrandSet:
    """An object's hair as a world-space StrandSet; a Curves object with no curves
    is valid, empty hair. The one reader of the overlay, headless renders and exports: a
    Curves object whose simulation is on gives its simulated or baked points at the scene's
    frame (sim_runtime), its other attributes its curves' own; ``replay`` False (while Blender
    draws) leaves frames never seen to a timer and gives the rest pose meanwhile; ``surface_uv``
    adds the curves' surface UVs (hair_io.curves_to_strands); ``evaluated_curves`` gives the
    points Blender draws the curves through (evaluated_curves.py), not the control points;
    ``drawn`` the form the renderer draws (Bézier evaluated, evaluated_curves.drawn_strands)."""
    source = obj.evaluated_get(depsgraph) if evaluated and obj.type == "CURVES" else obj
    if obj.type == "CURVES" and not len(source.data.curves):
        return StrandSet(points=np.zeros((0, 3), np.float32), offsets=np.zeros(1, np.int64), name=obj.name)
    positions = sim_runtime.simulated_positions(obj, depsgraph, replay) if evaluated else None
    strands = object_to_strands(obj, depsgraph, evaluated, positions, surface_uv)
    if drawn and not evaluated_curves:
        return drawn_strands(source, strands, positions is not None)
    if not evaluated_curves:
        return strands
    return evaluated_strands(obj, strands, lambda ev: curves_to_strands(
        ev.data, ev.matrix_world, object_color_name(obj), obj.name, surface_uv=surface_uv))


def collect_strands(objects, evaluated: bool = True, progress=None, evaluated_curves: bool = False):
    """One world-space StrandSet from several hair objects."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    sets = []
    for i, obj in enumerate(objects):
        sets.append(object_strands(obj, depsgraph, evaluated, evaluated_curves=evaluated_curves))
        if progress:
            progress(i + 1)
    if not sets:
        raise HairError("no hair objects to export")
    return sets[0] if len(sets) == 1 else concatenate(sets, name="hair")


def export_hair(path: str, objects, evaluated: bool = True, up: str = "Z", extended: bool = True,
                tangents: bool = False, window_manager=None, thickness: float | None = None,
                kind: str | None = None, evaluated_curves: bool = False) -> dict:
    """Write the objects' hair to ``path`` in format ``kind`` (None: the one the path's
    extension names, else .hair: registry.for_output), ``up`` unless the format has an axis of
    its own, in the format's units (metres for .hair, centimetres for TressFX: what the
    importer undoes); returns counts for the report. (File > Export > TressFX and ``export
    OUT.tfx`` go through tressfx_export.py, with its resampling and bone options.)
    ``thickness``: every strand's diameter instead of the curves' own; ``evaluated_curves``: the
    points Blender draws the curves through instead of their control points."""
    if up not in UP_AXES:
        raise HairError(f"up axis must be Z or Y, not {up!r}")
    fmt = registry.get(kind) if kind else registry.for_output(path)
    if fmt.write is None:
        raise HairError(f"{fmt.name} files ({fmt.label}) are read here, not written", path)
    up = fmt.up or up   # a format with an axis of its own is written in it
    objects = list(objects)
    wm = window_manager
    if wm:
        wm.progress_begin(0, len(objects) + 1)
    try:
        strands = collect_strands(objects, evaluated, wm.progress_update if wm else None, evaluated_curves)
        strands = strands.transformed(scaled(UP_AXES[up] if UP_AXES[up] is not None else np.eye(4),
                                             fmt.units_per_metre))
        if strands.thickness is not None and fmt.units_per_metre != 1.0:
            strands.thickness = strands.thickness * np.float32(fmt.units_per_metre)
        options = {}
        if thickness is not None:
            strands.thickness, options["default_thickness"] = None, thickness * fmt.units_per_metre
        size = fmt.write(path, strands, WriteOptions(extended=extended, tangents=tangents,
                                                     info=f"Hair Preview, {up} up", **options))
    finally:
        if wm:
            wm.progress_end()
    return {"strands": strands.strand_count, "points": strands.point_count, "bytes": size}


def scene_hair_objects(blend: str, object_name: str = "", frame: int | None = None) -> list:
    """Open a .blend at ``frame`` (None: the frame it was saved at): the object named, else
    every hair object of its scene."""
    open_blend(blend)
    scene = bpy.context.scene
    go_to_frame(scene, frame)
    if object_name:
        obj = scene.objects.get(object_name)
        if obj is None:
            raise HairError(f"no object named {object_name!r} in the scene", blend)
        return [obj]
    objects = hair_objects(scene)
    if not objects:
        raise HairError("the scene holds no hair objects", blend)
    return objects


def go_to_frame(scene, frame: int | None) -> None:
    """Evaluate the scene at ``frame`` (None: stay)."""
    if frame is not None:
        scene.frame_set(frame)


def open_blend(path: str) -> None:
    """Open a .blend with its scripts off, whatever the auto-run preference: a scene
    file from elsewhere must not run code (registered text blocks, driver expressions)."""
    regular_file(path)
    if bpy.data.filepath and os.path.samefile(bpy.data.filepath, path):
        return
    try:
        bpy.ops.wm.open_mainfile(filepath=path, use_scripts=False)
    except RuntimeError as exc:
        raise HairError(f"cannot open as a .blend file ({str(exc).strip().splitlines()[-1]})", path) from None
    properties.migrate_renamed(bpy.data.objects)


def import_hair_file(path: str, scale: float = 1.0, up: str = "Z", collection=None,
                     allow_outside: bool = False, expected=()) -> list:
    """A hair file (.hair, .tfx, .tfxproj or any registered format) as new Curves objects,
    one per group. What the file is, the registry says (registry.detect); ``expected``: the
    kinds the caller was asked for, read when the bytes name no format (so that reader says
    what is wrong with them).

    A format's own axis wins (TressFX assets are Y-up); other files follow ``up``. A .tfxproj
    naming files outside its folder is refused unless ``allow_outside`` (project files travel
    between studios).
    """
    fmt = registry.get(registry.detect(path, expected))
    if fmt.opened_by_blender:
        raise HairError(f"a {fmt.label} file is no hair file to import (open or append it instead)", path)
    sets = fmt.read(path, ReadOptions(allow_outside=allow_outside)).sets
    matrix = Y_UP_TO_Z_UP if (fmt.up or up) == "Y" else np.eye(4)
    matrix = scaled(matrix, scale)
    objects = []
    for strands in sets:
        world = strands.transformed(matrix)
        if world.thickness is not None:
            world.thickness = world.thickness * np.float32(scale)
        objects.append(add_curves_object(world, strands.name or "Hair", collection))
    return objects
