"""Scene hair → TressFX (.tfx, and on request .tfxproj and .tfxbone): the work behind
File > Export > TressFX and ``export OUT.tfx``.

The hair is read as every export reads it (hair_export.object_strands, with the curves'
surface UVs as strand UVs), turned to the up axis asked for and scaled to the file's
units (TressFX assets are in centimetres: 100 per metre), then resampled and written by
formats/tfx_export.py. A ``.tfxbone`` binds each strand's root to the armature that
skins its surface: a Curves object's ``surface`` mesh, or the mesh that carries particle
hair, deformed by an Armature modifier; the roots are placed on that mesh as evaluated
at the exported frame (its rest mesh where modifiers changed its vertex count) and
take its vertex groups' weights for the armature's deforming bones (skinning.py).
"""
from __future__ import annotations

import bpy
import numpy as np

from ..axes import Z_UP_TO_Y_UP, scaled
from ..formats.tfx_export import TfxOptions, export_tfx
from ..formats.tfxbone import BoneBinding
from ..skinning import root_weights, surface_points
from ..strands import HairError, concatenate
from .hair_export import object_strands

UP_AXES = {"Y": Z_UP_TO_Y_UP, "Z": np.eye(4)}
UNITS_PER_METRE = 100.0


def skinned_surface(obj):
    """(surface mesh object, armature object) of a hair object, or None when it has none."""
    surface = obj.data.surface if obj.type == "CURVES" else obj
    if surface is None or surface.type != "MESH":
        return None
    armature = next((m.object for m in surface.modifiers if m.type == "ARMATURE" and m.object is not None), None)
    return (surface, armature) if armature is not None else None


def _surface_mesh(surface, depsgraph) -> tuple:
    """(world-space vertices (V, 3), triangles (T, 3)) of the surface as evaluated, else its rest mesh."""
    evaluated = surface.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        source, matrix = (mesh, evaluated.matrix_world) if len(mesh.vertices) == len(surface.data.vertices) \
            else (surface.data, surface.matrix_world)
        source.calc_loop_triangles()
        co = np.empty(len(source.vertices) * 3, np.float64)
        source.vertices.foreach_get("co", co)
        tris = np.empty(len(source.loop_triangles) * 3, np.int64)
        source.loop_triangles.foreach_get("vertices", tris)
        m = np.array(matrix, np.float64)
        vertices = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
    finally:
        evaluated.to_mesh_clear()
    return vertices, tris.reshape(-1, 3)


def _vertex_weights(surface, rows: np.ndarray, bone_index: dict) -> np.ndarray:
    """(len(rows), bones) weights of the mesh vertices ``rows`` for each deforming bone: a loop
    over the vertices the roots' triangles use (Blender offers vertex groups per vertex only)."""
    to_bone = {g.index: bone_index[g.name] for g in surface.vertex_groups if g.name in bone_index}
    table = np.zeros((len(rows), len(bone_index)), np.float64)
    vertices = surface.data.vertices
    for row, vertex in enumerate(rows.tolist()):
        for element in vertices[vertex].groups:
            bone = to_bone.get(element.group)
            if bone is not None:
                table[row, bone] += element.weight
    return table


def bone_binding(objects, sets, depsgraph) -> BoneBinding | None:
    """One binding per strand of ``sets`` (each object's world-space strands), all objects
    skinned by one armature; None where no object is skinned."""
    found = [skinned_surface(obj) for obj in objects]
    missing = [obj.name for obj, f in zip(objects, found) if f is None]
    if len(missing) == len(objects):
        return None
    if missing:
        raise HairError(f"object {missing[0]!r} has no surface mesh skinned by an armature, so its roots "
                        f"cannot be bound (leave the .tfxbone out, or give it a surface with an Armature modifier)")
    armatures = {f[1].name for f in found}
    if len(armatures) > 1:
        raise HairError(f"the hair is skinned by {len(armatures)} armatures ({', '.join(sorted(armatures))}); "
                        f"a .tfxbone binds to one skeleton: export them apart")
    names = [b.name for b in found[0][1].data.bones if b.use_deform]
    bone_index = {name: i for i, name in enumerate(names)}
    bones, weights = [], []
    for (surface, _), strands in zip(found, sets):
        vertices, triangles = _surface_mesh(surface, depsgraph)
        corners, bary, _ = surface_points(strands.points[strands.offsets[:-1]], vertices, triangles)
        rows, index = np.unique(corners, return_inverse=True)
        b, w = root_weights(_vertex_weights(surface, rows, bone_index), index.reshape(corners.shape), bary)
        bones.append(b)
        weights.append(w)
    return BoneBinding(names, np.concatenate(bones), np.concatenate(weights))


def export_tressfx(path: str, objects, options: TfxOptions = TfxOptions(), evaluated: bool = True,
                   up: str = "Y", scale: float = UNITS_PER_METRE, bones: bool = False,
                   thickness: float | None = None, evaluated_curves: bool = False) -> dict:
    """Write the objects' hair to ``path`` as TressFX (``thickness``: every strand's diameter in
    scene units instead of the curves' own; ``evaluated_curves``: Blender's evaluated points,
    then resampled, instead of the control points); returns what was written and what
    resampling cost (``summary`` a line for the user, saying so where ``bones`` found no
    skinned surface to bind to)."""
    if up not in UP_AXES:
        raise HairError(f"up axis must be Y or Z, not {up!r}")
    if not (np.isfinite(scale) and scale > 0.0):
        raise HairError(f"the scale must be finite and > 0, got {scale}", "--scale")
    objects = list(objects)
    if not objects:
        raise HairError("no hair objects to export")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    sets = [object_strands(obj, depsgraph, evaluated, surface_uv=True, evaluated_curves=evaluated_curves)
            for obj in objects]
    binding = bone_binding(objects, sets, depsgraph) if bones else None
    strands = concatenate(sets, name=objects[0].name) if len(sets) > 1 else sets[0]
    strands = strands.transformed(scaled(UP_AXES[up], scale))
    if thickness is not None:
        strands.thickness = np.full(strands.point_count, thickness, np.float32)
    if strands.thickness is not None:
        strands.thickness = strands.thickness * np.float32(scale)
    done = export_tfx(path, strands, options, binding)
    result = done.as_dict()
    result["summary"] = done.resampled.summary()
    result["bones"] = len(binding.names) if binding is not None else 0
    if bones and binding is None:
        result["summary"] += "; no surface skinned by an armature: no .tfxbone written"
    return result

