"""What a scene shows now, as the renderer takes it: the previewed hair, its looks, the
camera's view, the lights, the frame's Settings and the scene's meshes (the render, report
and regress verbs)."""
from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ..files.safe_input import checked_values
from ..strands import HairError
from . import hair_export


@dataclass
class SceneFrame:
    sets: list          # StrandSets of the previewed hair objects
    looks: list         # their ObjectLooks
    view: object        # render.View of the camera
    lights: list        # render.Light
    settings: object    # render.Settings
    meshes: list        # render.meshes.SceneMesh (empty with --no-meshes)


def scene_frame(scene, camera_name: str, args, mesh_version=None) -> SceneFrame:
    """The scene as it is evaluated now, seen from ``camera_name`` (the scene camera when
    empty); the size from ``args.width`` / ``args.height`` or the scene's render size;
    ``args.lod`` / ``args.oit_technique`` over the scene's; its shown meshes unless
    ``args.no_meshes`` (``mesh_version``: theirs, for a renderer that keeps them)."""
    from .hair_io import hair_objects
    from .mesh_io import scene_meshes
    from .scene_view import camera_view, scene_lights
    from .settings_map import frame_settings, object_look, previewed

    depsgraph = bpy.context.evaluated_depsgraph_get()
    every = hair_objects(scene)
    if not every:
        raise HairError("the scene holds no hair objects", args.input)
    objects = previewed(every)
    if not objects:
        raise HairError("no hair object has its preview on (Object > Hair Preview > Preview)", args.input)
    try:
        settings = frame_settings(scene, objects=objects)
        looks = [object_look(o) for o in objects]
    except HairError as exc:
        raise HairError(exc.message, args.input) from None
    if getattr(args, "lod", None):
        settings = settings.replace(lod=args.lod)
    if getattr(args, "oit_technique", None):
        settings = settings.replace(oit_technique=args.oit_technique)
    sets = [checked_values(hair_export.object_strands(o, depsgraph, drawn=True), args.input) for o in objects]
    camera = scene.objects.get(camera_name) if camera_name else scene.camera
    if camera_name and camera is None:
        raise HairError(f"no object named {camera_name!r}", args.input)
    scale = scene.render.resolution_percentage / 100.0
    width = getattr(args, "width", None) or max(int(scene.render.resolution_x * scale), 1)
    height = getattr(args, "height", None) or max(int(scene.render.resolution_y * scale), 1)
    try:
        view = camera_view(scene, camera, width, height, depsgraph)
    except HairError as exc:
        raise HairError(exc.message, args.input) from None
    boxes = np.array([s.bbox() for s in sets])  # (objects, 2, 3)
    lights = scene_lights(scene, depsgraph, (boxes[:, 0].min(axis=0) + boxes[:, 1].max(axis=0)) / 2.0)
    meshes = [] if getattr(args, "no_meshes", False) else scene_meshes(scene, depsgraph, mesh_version)
    return SceneFrame(sets, looks, view, lights, settings, meshes)
