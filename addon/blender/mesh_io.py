"""The scene's meshes as a headless frame draws them beside the hair: every visible,
renderable mesh object (instances too), evaluated -- modifiers, armature deformation and
animation at the current frame -- as render.meshes.SceneMesh in world space, each triangle with
its material's base colour (a Principled BSDF's Base Color, else the material's viewport
colour; no textures). An emitter of particle hair that does not render its emitter is left out,
as Blender's renders leave it out."""
from __future__ import annotations

import numpy as np

from ..render.meshes import DEFAULT_MESH_COLOR, triangle_soup
from . import compat
from .hair_material import plain_colour, surface_bsdfs


def scene_meshes(scene, depsgraph, version=None, shown=None, near=None) -> list:
    """SceneMeshes of the scene's shown meshes now; ``version``: theirs (None: sent every frame);
    ``shown(original object)``: which to take (None: those renders show); ``near`` (lo, hi):
    only those whose bounds reach into that box (the viewport's cull)."""
    out, seen = [], {}
    shown = shown or (lambda original: _shown(original, scene))
    for instance in depsgraph.object_instances:
        obj = instance.object
        if obj.type != "MESH":
            continue
        source = instance.instance_object if instance.is_instance else obj
        if not shown(source.original):
            continue
        if near is not None and not _reaches(obj, np.array(instance.matrix_world, np.float64), near):
            continue
        name = source.original.name_full
        seen[name] = seen.get(name, 0) + 1
        key = name if seen[name] == 1 else f"{name} [{seen[name]}]"
        mesh = _evaluated_mesh(key, obj, np.array(instance.matrix_world, np.float64), version)
        if mesh is not None:
            out.append(mesh)
    return out


def _shown(obj, scene) -> bool:
    """Visible in the view layer and in renders (the object and every collection it is in)."""
    if obj.hide_render or not obj.visible_get():
        return False
    if any(c.hide_render for c in obj.users_collection if c is not scene.collection):
        return False
    hair = [p for p in getattr(obj, "particle_systems", ()) if p.settings.type == "HAIR"]
    return not hair or any(p.settings.use_render_emitter for p in hair)


def _reaches(obj, matrix: np.ndarray, box: tuple) -> bool:
    """Whether the object's bounds (its eight corners, in world space) overlap ``box``."""
    corners = np.array(obj.bound_box, np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    return bool((corners.max(axis=0) >= box[0]).all() and (corners.min(axis=0) <= box[1]).all())


def _evaluated_mesh(key: str, obj, matrix: np.ndarray, version):
    mesh = obj.to_mesh()
    try:
        mesh.calc_loop_triangles()
        triangles = len(mesh.loop_triangles)
        if not triangles:
            return None
        corners = np.empty(triangles * 3, np.int32)
        mesh.loop_triangles.foreach_get("loops", corners)
        vertex_of = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", vertex_of)
        points = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", points)
        normals = compat.corner_normals(mesh, len(mesh.loops)).reshape(-1, 3)[corners]
        materials = np.empty(triangles, np.int32)
        mesh.loop_triangles.foreach_get("material_index", materials)
    finally:
        obj.to_mesh_clear()
    world = points.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    normal_matrix = _normal_matrix(matrix[:3, :3])
    table = np.array([material_colour(slot.material) for slot in obj.material_slots] or [DEFAULT_MESH_COLOR],
                     np.float32)
    colours = np.repeat(table[np.clip(materials, 0, len(table) - 1)], 3, axis=0)
    return triangle_soup(key, world, vertex_of[corners], normals @ normal_matrix.T, colours, version)


def _normal_matrix(linear: np.ndarray) -> np.ndarray:
    """The inverse transpose that carries normals (the matrix itself where it is singular: a
    flattened object still shades, its normals renormalized by the shader)."""
    try:
        return np.linalg.inv(linear).T
    except np.linalg.LinAlgError:
        return linear


def material_colour(material) -> tuple:
    """A material's base colour, linear RGB, read as the hair's plain colour is
    (hair_material.plain_colour: the Principled BSDF feeding the output's Surface, else the
    viewport colour); Blender's grey without a material."""
    if material is None:
        return DEFAULT_MESH_COLOR
    return tuple(float(c) for c in plain_colour(material, surface_bsdfs(material)[1]))

