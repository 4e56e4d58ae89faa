"""One render request end to end, without bpy: hair + view + lights →
render_frame → EXR / report files. The CLI and the Blender verbs share it."""
from __future__ import annotations

import sys
import time

import numpy as np

from .frame_files import write_exr, write_report
from .render import render_frame
from .render.lights import Light
from .render.view import View
from .strands import StrandSet

PROGRESS_STRANDS = 50_000  # hair this big reports its progress on the terminal


def progress_printer(total_strands: int):
    """A callable that prints ``render: <what>`` lines to stderr for big hair
    or an interactive terminal, and does nothing otherwise."""
    if total_strands < PROGRESS_STRANDS and not sys.stderr.isatty():
        return lambda message: None
    start = time.perf_counter()

    def say(message: str) -> None:
        print(f"render: {message} ({time.perf_counter() - start:.1f} s)", file=sys.stderr, flush=True)
    return say


def auto_view(strands: StrandSet, width: int, height: int, y_up: bool = False) -> View:
    """Frame the hair from the front: Blender's front view for Z-up hair,
    the asset's +Z side for Y-up (TressFX) hair."""
    lo, hi = strands.bbox()
    if y_up:
        return View.frame_bbox(lo, hi, width, height, direction=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0))
    return View.frame_bbox(lo, hi, width, height)


def default_lights(view: View) -> list:
    """One key sun from the camera's upper left, slightly behind it."""
    cam = view.camera_to_world[:3, :3]
    right, up, back = cam[:, 0], cam[:, 1], cam[:, 2]
    direction = 0.45 * right - 0.6 * up - 0.65 * back
    return [Light.sun(direction / np.linalg.norm(direction), (1.0, 0.97, 0.92), 3.0)]


def render_to_files(strands, view: View, lights: list, settings, exr_path: str,
                    report_path: str | None = None, png_writer=None, png_path: str | None = None,
                    lod: str = "raster", ctx=None) -> dict:
    """Render once and write what was asked; returns the frame report.
    ``strands``: one StrandSet or one per hair object (each gets its own LoD)."""
    objects = [strands] if isinstance(strands, StrandSet) else list(strands)
    n_strands = sum(o.strand_count for o in objects)
    say = progress_printer(n_strands)
    say(f"{len(objects)} hair object(s), {n_strands} strands, {view.width}x{view.height}")
    start = time.perf_counter()
    frame = render_frame(objects, view, lights, settings, ctx=ctx)
    say("frame rendered")
    report = dict(frame.report)
    report.setdefault("lod", lod)
    report["wall_ms"] = (time.perf_counter() - start) * 1e3
    write_exr(exr_path, frame)
    if png_path:
        png_writer(png_path, frame.color)
    if report_path:
        write_report(report_path, report)
    say("files written")
    return report
