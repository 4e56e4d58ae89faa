"""CLI verbs that need Blender: build a demo scene, export a .blend's hair."""
from __future__ import annotations

import contextlib
import os
import tempfile

import bpy
import numpy as np

from ..strands import HairError
from . import hair_export
from .scene_builder import build_demo_scene


def save_blend_atomic(path: str) -> None:
    """Save the current file to ``path`` through a temporary file and rename."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise HairError("output folder does not exist", path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".~", suffix=".blend", dir=folder)
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", path) from None
    os.close(fd)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, check_existing=False)
        os.replace(tmp, path)
    except (RuntimeError, OSError) as exc:
        raise HairError(f"cannot save ({str(exc).strip()})", path) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        with contextlib.suppress(OSError):
            os.unlink(tmp + "1")


def demo_scene(args) -> int:
    build_demo_scene(args.strands, args.points, args.style, args.seed)
    save_blend_atomic(args.output)
    return 0


def export(args) -> int:
    hair_export.export_scene_file(args.scene, args.output, args.object, extended=not args.plain, up=args.up)
    return 0


def render_blend(args) -> int:
    """Render a .blend's hair from its camera with its lights."""
    from .. import render_job
    from ..render.settings import Settings
    from .hair_io import hair_objects, object_to_strands
    from .png_output import write_png
    from .scene_view import camera_view, scene_lights

    hair_export.open_blend(args.input)
    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    objects = hair_objects(scene)
    if not objects:
        raise HairError("the scene holds no hair objects", args.input)
    sets = [object_to_strands(o, depsgraph) for o in objects]
    camera = scene.objects.get(args.camera) if args.camera else scene.camera
    if args.camera and camera is None:
        raise HairError(f"no object named {args.camera!r}", args.input)
    scale = scene.render.resolution_percentage / 100.0
    width = args.width or max(int(scene.render.resolution_x * scale), 1)
    height = args.height or max(int(scene.render.resolution_y * scale), 1)
    try:
        view = camera_view(scene, camera, width, height, depsgraph)
    except HairError as exc:
        raise HairError(exc.message, args.input) from None
    boxes = np.array([s.bbox() for s in sets])  # (objects, 2, 3)
    lights = scene_lights(scene, depsgraph, (boxes[:, 0].min(axis=0) + boxes[:, 1].max(axis=0)) / 2.0)
    render_job.render_to_files(sets, view, lights, Settings(lod=args.lod), args.out, args.report,
                               lambda path, rgba: write_png(path, rgba, scene), args.png, args.lod)
    return 0
