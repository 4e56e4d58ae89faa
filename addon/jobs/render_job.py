"""One render request end to end, without bpy: hair + view + lights →
render_frame → EXR / PNG / report files. The CLI and the Blender verbs share it.

Before any work it refuses what the renderer cannot draw: a size above the GPU's
texture limit (or MAX_RENDER_SIZE), hair outside the sizes its float32 pipeline
keeps (measured below), outputs that cannot be written. The files are written
all or none."""
from __future__ import annotations

import sys
import time

import numpy as np

from ..files.atomic_write import check_distinct, check_target, staged_outputs
from .frame_files import write_exr, write_report
from ..render import HairObject, render_frame
from ..gpu.gl_context import as_gpu_context
from ..render.lights import Light
from ..render.view import View
from ..strands import HairError, StrandSet

PROGRESS_STRANDS = 50_000  # hair this big reports its progress on the terminal
MAX_RENDER_SIZE = 8192     # pixels per side whatever the GPU allows: an 8192² frame reads back ~2 GB
# Hair sizes (bounding-box diagonal, scene units) the float32 pipeline draws as it draws 1-unit hair:
# a groom scaled by 10^k, settings with it, gives the same frame from 2.5e-6 to 3e13 units
# (llvmpipe); pixels change at 2e-6 and 5e13; below 1e-6 (both paths) or above 1e14 (strands) the
# frame comes out empty. Refused outside a margin of that:
MIN_HAIR_SIZE, MAX_HAIR_SIZE = 1e-5, 1e12
# float32 positions are 2^-24 of their distance from the origin apart: hair 1.3e4 of its sizes away
# draws within 0.04 of the alpha at the origin, 1.3e5 sizes within 0.28, 1.3e6 an empty frame.
MAX_DISTANCE_IN_SIZES = 1e5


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


def check_size(width: int, height: int, gpu, labels=("--width", "--height")) -> None:
    limit = min(MAX_RENDER_SIZE, gpu.max_texture_size)
    for value, label in zip((width, height), labels):
        if value > limit:
            raise HairError(f"{value} pixels is more than the {limit} this renderer allows (the GPU's "
                            f"largest texture: {gpu.max_texture_size}; the cap: {MAX_RENDER_SIZE})", label)


def check_hair_scale(objects: list, source: str | None) -> None:
    """Refuse hair the float32 pipeline would lose (an empty frame that says nothing)."""
    for obj in objects:
        if not obj.strand_count:
            continue
        lo, hi = (np.asarray(b, np.float64) for b in obj.bbox())
        size = float(np.linalg.norm(hi - lo))
        reach = float(np.abs(np.concatenate([lo, hi])).max())
        what = f"hair object {obj.name!r}" if len(objects) > 1 else "the hair"
        if not MIN_HAIR_SIZE <= size <= MAX_HAIR_SIZE:
            raise HairError(f"{what} is {size:.3g} units across; the renderer draws hair {MIN_HAIR_SIZE:g} "
                            f"to {MAX_HAIR_SIZE:g} units across (float32 loses it outside): rescale it", source)
        if reach > MAX_DISTANCE_IN_SIZES * size:
            raise HairError(f"{what} is {size:.3g} units across but {reach:.3g} from the origin, more than "
                            f"{MAX_DISTANCE_IN_SIZES:g} times its size: float32 positions there are too "
                            f"coarse to draw it; move it toward the origin", source)


def _shows_hair(frame, meshes) -> bool:
    """Whether any hair is in the frame: its alpha, or with meshes (which cover pixels too) the
    hair's own fragments and the volume objects drawn."""
    if not meshes:
        return bool((frame.color[..., 3] > 0.0).any())
    volume = any(o["lod"] in ("volume", "blend") for o in frame.report["objects"])
    return volume or bool((frame.aovs["fragments"] > 0.0).any())


def render_to_files(strands, view: View, lights: list, settings, exr_path: str,
                    report_path: str | None = None, png_writer=None, png_path: str | None = None,
                    lod: str = "raster", ctx=None, source: str | None = None,
                    size_labels=("--width", "--height"), looks=None, meshes=()) -> dict:
    """Render once and write what was asked, every file or none; returns the frame
    report (its ``warnings`` say when the frame shows no hair). ``strands``: one
    StrandSet or one per hair object (each gets its own LoD); ``looks``: an ObjectLook per
    object (None: the settings'); ``source``: the input file errors name; ``size_labels``:
    what the view's width and height came from; ``meshes``: the scene's (render.meshes.SceneMesh),
    drawn with the hair."""
    objects = [strands] if isinstance(strands, StrandSet) else list(strands)
    outputs = [(path, suffix, label) for path, suffix, label in
               ((exr_path, ".exr", "--out"), (png_path, ".png", "--png"), (report_path, ".json", "--report"))
               if path is not None]
    check_distinct([(path, label) for path, _, label in outputs])
    for path, _, label in outputs:
        check_target(path, label)
    gpu = as_gpu_context(ctx)
    check_size(view.width, view.height, gpu, size_labels)
    check_hair_scale(objects, source)
    n_strands = sum(o.strand_count for o in objects)
    say = progress_printer(n_strands)
    say(f"{len(objects)} hair object(s), {n_strands} strands, {view.width}x{view.height}")
    start = time.perf_counter()
    hair = objects if looks is None else [HairObject(o.name or f"hair {i}", o, look=look)
                                          for i, (o, look) in enumerate(zip(objects, looks, strict=True))]
    frame = render_frame(hair, view, lights, settings, ctx=gpu, meshes=meshes)
    say("frame rendered")
    report = dict(frame.report)
    report.setdefault("lod", lod)
    report["wall_ms"] = (time.perf_counter() - start) * 1e3
    if not n_strands:
        report["warnings"] = ["the input holds no strands; the frame is empty"]
    elif not _shows_hair(frame, meshes):
        report["warnings"] = ["the frame shows no hair: it is outside the camera's view or fully transparent"]
    writers = {".exr": (write_exr, frame), ".png": (png_writer, frame.color), ".json": (write_report, report)}
    with staged_outputs() as batch:
        for path, suffix, label in outputs:
            writer, data = writers[suffix]
            try:
                writer(batch.add(path, suffix, label), data)
            except HairError as exc:  # named after the output, not its temporary
                raise HairError(exc.message, path) from None
            except (OSError, RuntimeError) as exc:
                raise HairError(f"cannot write ({str(exc).strip()})", path) from None
    say("files written")
    return report
