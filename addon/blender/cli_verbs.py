"""CLI verbs that need Blender: build a demo scene, export or render a .blend's hair.
A .blend is opened with its scripts off (see hair_export.open_blend)."""
from __future__ import annotations

import contextlib
import os

import bpy

from ..files.atomic_write import replaced_on_success
from ..notices import note
from ..strands import HairError
from . import hair_export
from ..jobs.calibration import with_lod_thresholds
from .scene_builder import build_demo_scene
from .scene_frame import scene_frame


def save_blend_atomic(path: str) -> None:
    """Save the current file to ``path`` through a temporary file and rename."""
    with replaced_on_success(path, ".blend", "OUT") as tmp:
        try:
            bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True, check_existing=False)
        except RuntimeError as exc:
            raise HairError(f"cannot save ({str(exc).strip()})", path) from None
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp + "1")  # Blender's backup of the (empty) temporary it saved over


def demo_scene(args) -> int:
    build_demo_scene(args.strands, args.points, args.style, args.seed)
    save_blend_atomic(args.output)
    return 0


def export(args) -> int:
    """Export a .blend's hair at ``--frame`` (its simulated or baked points where its simulation
    is on: the settings classes registered, so the objects' settings read); ``args.tfx``
    (TfxOptions) for a TressFX output, whose summary becomes a note."""
    from .properties import registered
    with registered():
        objects = hair_export.scene_hair_objects(args.scene, args.object, args.frame)
        if args.tfx is None:
            hair_export.export_hair(args.output, objects, up=args.up or "Z", extended=not args.plain,
                                    thickness=args.thickness, evaluated_curves=args.evaluated_curves)
            return 0
        from .tressfx_export import UNITS_PER_METRE, export_tressfx
        result = export_tressfx(args.output, objects, args.tfx, up=args.up or "Y",
                                scale=UNITS_PER_METRE if args.scale is None else args.scale, bones=args.bones,
                                thickness=args.thickness, evaluated_curves=args.evaluated_curves)
    note(result["summary"], args.output)
    return 0


def render_blend(args, thresholds: dict | None = None) -> int:
    """Render a .blend's previewed hair from its camera with its lights, in the Settings and
    looks its Hair Preview settings give (settings_map: the viewport's own); ``--lod`` given
    sets the frame's level of detail, which an object's own Strands / Volume still overrides;
    ``--oit-technique`` the frame's technique over the scene's; ``thresholds`` (jobs.calibration.lod_thresholds,
    from ``--lod-thresholds``) the LoD thresholds of the scene and of every object."""
    from .properties import registered
    with registered():
        return _render_blend(args, thresholds or {})


def _blend_frame(args, mesh_version=None) -> tuple:
    """(SceneFrame, scene): the opened .blend's previewed hair (StrandSets and looks), camera
    view, lights, frame Settings and meshes at ``--frame``, as its viewport shows them;
    ``--lod`` and ``--oit-technique`` over the scene's, ``--no-meshes`` leaves the meshes out."""
    hair_export.open_blend(args.input)
    scene = bpy.context.scene
    hair_export.go_to_frame(scene, args.frame)
    return scene_frame(scene, args.camera, args, mesh_version), scene


def with_thresholds(settings, looks: list, sets: list, thresholds: dict, path: str) -> tuple:
    """(settings, looks) with the calibration's LoD thresholds over the scene's and each object's."""
    from dataclasses import replace
    if not thresholds:
        return settings, looks
    settings = settings.replace(**with_lod_thresholds(thresholds, settings.lod_volume_px, settings.lod_raster_px,
                                                      path, "the scene's"))
    looks = [replace(look, **with_lod_thresholds(thresholds, look.lod_volume_px, look.lod_raster_px, path,
                                                 f"object {s.name!r}'s")) for look, s in zip(looks, sets)]
    return settings, looks


def _render_blend(args, thresholds: dict) -> int:
    from ..jobs import render_job
    from .png_output import write_png

    shown, scene = _blend_frame(args)
    sets = shown.sets
    settings, looks = with_thresholds(shown.settings, shown.looks, sets, thresholds, args.lod_thresholds)
    labels = ("--width" if args.width else args.input, "--height" if args.height else args.input)
    report = render_job.render_to_files(sets, shown.view, shown.lights, settings, args.out, args.report,
                                        lambda path, rgba: write_png(path, rgba, scene), args.png, settings.lod,
                                        source=args.input, size_labels=labels, looks=looks, meshes=shown.meshes)
    from ..notices import warn
    for s in sets:
        for message in s.meta.get("warnings", ()):
            warn(f"object {s.name!r}: {message}", args.input)
    for message in report.get("warnings", ()):
        warn(message, args.out)
    return 0


def report_blend(args) -> int:
    """The quality report of a .blend's previewed hair from its camera (quality_report)."""
    from .properties import registered
    from ..jobs.quality_report import ReportScene
    from ..render import HairObject
    from ..jobs.render_job import check_hair_scale
    with registered():
        shown, _scene = _blend_frame(args, mesh_version=1)
    check_hair_scale(shown.sets, args.input)
    hair = [HairObject(s.name or f"hair {i}", s, version=1, look=look)
            for i, (s, look) in enumerate(zip(shown.sets, shown.looks))]
    from ..jobs.report_job import write_quality_report
    return write_quality_report(args, ReportScene(os.path.basename(args.input), hair, shown.view, shown.lights,
                                                  shown.settings, shown.meshes))


def opened_blend() -> str:
    """The .blend Blender opened before running this command (blender -b SCENE.blend -c ...)."""
    if not bpy.data.filepath:
        raise HairError("name the SCENE.blend to render (or open it: blender -b SCENE.blend -c hair_preview ...)",
                        "regress")
    return bpy.data.filepath


def regress_blend(args) -> int:
    """``regress``: render this shard's shots (every frame evaluated in turn: animation,
    modifiers, simulation; one Renderer kept across them) and compare them with the
    baselines, or write the baselines (``--update``, all or none)."""
    from .properties import registered
    from .regress_run import run_regress
    with registered():
        return run_regress(args)
