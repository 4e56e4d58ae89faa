"""CLI verbs that need Blender: build a demo scene, export a .blend's hair."""
from __future__ import annotations

import contextlib
import os
import tempfile

import bpy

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
