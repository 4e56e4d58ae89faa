"""Command-line verbs, the same from ``python -m hair_preview`` and from
``blender -b file.blend -c hair_preview``.

Bad input exits with status 2 and one line on stderr,
``error: <path or --flag>: <what is wrong>``, checked before any work where
the arguments show it; nothing is written then and an existing output is left
as it was. ``warning: <path>: …`` lines (values clamped, an empty frame) come
only after a run that succeeded. An interrupt (SIGINT, SIGTERM, SIGHUP) exits
with 128 + the signal, its temporaries removed.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import numpy as np

from . import cli_tfx, notices
from .files import safe_input
from .files.atomic_write import check_distinct, check_target, interrupts_unwind
from .formats import registry
from .formats.base import WriteOptions
from .formats.loading import check_read_options, load_strands, units_per_metre, y_up
from .jobs.calibration import lod_thresholds, with_lod_thresholds
from .jobs.limits import MAX_FRAME
from .notices import warn
from .cli_choices import LOD_CHOICES, OIT_CHOICES
from .strands import DEFAULT_STRAND_DIAMETER, HairError


DEFAULT_SIZE = (1280, 720)  # render size for hair files (a .blend brings its own)
REPORT_SIZE = (640, 360)    # a report renders every configuration and a supersampled reference of each
MAX_REPORT_SIZE = 2048


OIT_FLAGS = ("--oit-technique", "--transparency")   # --transparency: the earlier name, kept


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise HairError(message, self.prog)


def _at_least(args, name: str, minimum: int) -> None:
    value = getattr(args, name, None)
    if value is not None and value < minimum:
        raise HairError(f"must be {minimum} or more (got {value})", "--" + name.replace("_", "-"))


def _check_size(args, cap: int, what: str, why: str = "") -> None:
    """--width / --height: 1 or more, at most ``cap`` (``what``, ``why`` in the message)."""
    for name in ("width", "height"):
        _at_least(args, name, 1)
        value = getattr(args, name)
        if value is not None and value > cap:
            raise HairError(f"{value} pixels is more than {what} of {cap}{why}", f"--{name}")


def _diameter(args) -> float | None:
    value = getattr(args, "thickness", None)
    if value is not None and not (np.isfinite(value) and value > 0.0):
        raise HairError(f"must be a finite diameter > 0 (got {value})", "--thickness")
    return value


def cmd_info(args) -> int:
    loaded = load_strands(args.file, allow_outside=args.allow_outside)
    strands, info = loaded.strands, loaded.info
    lo, hi = strands.bbox()
    out = {"format": info["format"], "strands": strands.strand_count, "points": strands.point_count,
           "segments": strands.segment_count, "arrays": info["arrays"],
           "bbox_min": [float(x) for x in lo], "bbox_max": [float(x) for x in hi]}
    for key in ("groups", "notes"):
        if info.get(key):
            out[key] = info[key]
    try:
        text = json.dumps(out, allow_nan=False)
    except ValueError:
        raise HairError("holds a non-finite number that JSON cannot carry", args.file) from None
    print(text)
    return 0


def cmd_convert(args) -> int:
    _at_least(args, "follow", 0)
    _at_least(args, "seed", 0)
    thickness = _diameter(args)
    check_target(args.output, "OUT")
    check_distinct([(args.output, "OUT")], [args.input])
    tfx = cli_tfx.options(args, args.output, [args.input])
    fmt = registry.get(registry.detect(args.input))
    if fmt.opened_by_blender:
        # the format convert writes by default named last: "reads .tfx, .tfxproj or .hair"
        readable = sorted((f.kind for f in registry.formats() if f.read is not None),
                          key=lambda kind: kind == registry.DEFAULT_OUTPUT)
        raise HairError(f"convert reads {registry.labels(readable)}; for a {fmt.label} use export", args.input)
    loaded = load_strands(args.input, args.follow, args.seed, args.allow_outside)
    check_distinct([(args.output, "OUT")], loaded.sources)
    if tfx is not None:
        return cli_tfx.convert(args, loaded, tfx, thickness)
    strands = loaded.strands
    if thickness is not None:
        strands.thickness = None
    default = thickness or DEFAULT_STRAND_DIAMETER * units_per_metre(loaded.kind)
    registry.for_output(args.output).write(args.output, strands,
                                           WriteOptions(extended=not args.plain, default_thickness=default))
    return 0


def cmd_render(args) -> int:
    from .jobs import render_job
    _check_size(args, render_job.MAX_RENDER_SIZE, "the cap")
    outputs = [(args.out, "--out"), (args.png, "--png"), (args.report, "--report")]
    for path, label in outputs:
        if path is not None:
            check_target(path, label)
    kind = registry.detect(args.input)
    check_distinct(outputs, [args.input] + ([args.lod_thresholds] if args.lod_thresholds else []))
    _check_frame(args.frame, kind, args.input)
    thresholds = lod_thresholds(args.lod_thresholds)
    if kind == "blend":
        check_read_options(registry.get(kind), args.input, allow_outside=args.allow_outside or None)
        from .blender import cli_verbs
        return cli_verbs.render_blend(args, thresholds)
    if args.camera:
        raise HairError("--camera needs a .blend input", args.input)
    from .render.settings import Settings
    loaded = load_strands(args.input, allow_outside=args.allow_outside)
    check_distinct(outputs, loaded.sources)
    view = render_job.auto_view(loaded.strands, args.width or DEFAULT_SIZE[0], args.height or DEFAULT_SIZE[1],
                                y_up=y_up(kind))
    png_writer = None
    if args.png is not None:
        from .blender.png_output import write_png
        png_writer = write_png
    # TressFX assets are in centimetres: the default strand diameter and the deep shadows' strand
    # spacing are lengths in those units, not 2e-4 cm.
    settings = Settings(lod=args.lod or "raster", oit_technique=args.oit_technique or Settings.oit_technique,
                        **with_lod_thresholds(thresholds, Settings.lod_volume_px, Settings.lod_raster_px,
                                              args.lod_thresholds, "the default"))
    settings = settings.in_scene_units(units_per_metre(kind))
    report = render_job.render_to_files(loaded.strands, view, render_job.default_lights(view), settings, args.out,
                                        args.report, png_writer, args.png, settings.lod, source=args.input)
    for message in report.get("warnings", ()):
        warn(message, args.out)
    return 0


def cmd_report(args) -> int:
    from .jobs import render_job, report_job
    from .jobs.report_page import check_report_folder
    from .render.settings import Settings
    _check_size(args, MAX_REPORT_SIZE, "a report's cap", f" (the reference renders {MAX_REPORT_SIZE * 4} per side)")
    _at_least(args, "follow", 0)
    _at_least(args, "seed", 0)
    check_report_folder(args.out)
    kind = registry.detect(args.input)
    _check_frame(args.frame, kind, args.input)
    if kind == "blend":
        check_read_options(registry.get(kind), args.input, follow=args.follow, seed=args.seed)
        from .blender import cli_verbs
        return cli_verbs.report_blend(args)
    if args.camera:
        raise HairError("--camera needs a .blend input", args.input)
    from .jobs.quality_report import ReportScene
    loaded = load_strands(args.input, args.follow, args.seed, args.allow_outside)
    render_job.check_hair_scale([loaded.strands], args.input)
    view = render_job.auto_view(loaded.strands, args.width or REPORT_SIZE[0], args.height or REPORT_SIZE[1],
                                y_up=y_up(kind))
    settings = Settings(lod=args.lod or "raster", oit_technique=args.oit_technique or Settings.oit_technique)
    settings = settings.in_scene_units(units_per_metre(kind))
    scene = ReportScene(os.path.basename(args.input), [loaded.strands], view, render_job.default_lights(view),
                        settings)
    return report_job.write_quality_report(args, scene)


def cmd_regress(args) -> int:
    if args.input is None:
        from .blender import cli_verbs
        args.input = cli_verbs.opened_blend()
    if registry.detect(args.input) != "blend":
        raise HairError("regress renders a .blend scene", args.input)
    from .jobs import regress
    from .jobs.render_job import MAX_RENDER_SIZE
    _check_size(args, MAX_RENDER_SIZE, "the cap")
    for frame in args.frame or ():
        _check_frame(frame, "blend", args.input)
    for text in args.frames or ():
        regress.frame_range(text)
    outputs = [(args.junit, "--junit"), (args.html, "--html"), (args.result, "--result")]
    check_distinct(outputs, [args.input])
    from .blender import cli_verbs
    return cli_verbs.regress_blend(args)


def cmd_regress_merge(args) -> int:
    from .jobs import regress
    outputs = [(args.junit, "--junit"), (args.html, "--html"), (args.result, "--result")]
    check_distinct(outputs, args.results)
    return regress.merge_files(args.results, args.junit, args.html, args.result)


def cmd_simulate(args) -> int:
    from .jobs import sim_job
    kind = registry.detect(args.input)
    if kind == "blend":
        raise HairError("simulate a .blend in Blender (the panel's Bake), or export its hair first", args.input)
    check_read_options(registry.get(kind), args.input, follow=args.follow, seed=args.seed)
    _at_least(args, "follow", 0)
    _at_least(args, "seed", 0)
    from .sim.params import SimError
    try:
        return sim_job.run(args, units_per_metre(kind), kind)
    except SimError as exc:
        raise HairError(str(exc), args.input) from None


def cmd_voxelize(args) -> int:
    from .render.volume import VolumeError, voxelize
    from .jobs.voxel_job import check_grid_range, points_lost, write_grid
    if not 32 <= args.res <= 512:
        raise HairError(f"{args.res} voxels per side is outside 32..512", "--res")
    check_target(args.out, "--out")
    out = args.out if args.out.endswith(".npz") else args.out + ".npz"
    check_target(out, "--out")
    check_distinct([(out, "--out")], [args.input])
    loaded = load_strands(args.input, allow_outside=args.allow_outside)
    check_distinct([(out, "--out")], loaded.sources)
    strands = loaded.strands
    check_grid_range(strands, args.res, args.input)
    try:
        grid = voxelize(strands, args.res, args.method)
    except VolumeError as exc:
        raise HairError(exc.message, args.input) from None
    lost = points_lost(strands, grid)
    if lost:
        raise HairError(f"{lost} of {strands.point_count} points fell in no voxel of the {args.res}^3 grid "
                        f"(float32 at this hair's scale); nothing written", args.input)
    write_grid(out, grid)
    return 0


def cmd_demo_scene(args) -> int:
    _at_least(args, "strands", 1)
    _at_least(args, "points", 2)
    _at_least(args, "seed", 0)
    safe_input.check_point_count(args.strands * args.points, "--strands", f"{args.strands} strands of {args.points}")
    check_target(args.output, "OUT")
    from .blender import cli_verbs
    return cli_verbs.demo_scene(args)


def cmd_export(args) -> int:
    _diameter(args)
    _check_frame(args.frame, "blend", args.scene)
    check_target(args.output, "OUT")
    check_distinct([(args.output, "OUT")], [args.scene])
    args.tfx = cli_tfx.options(args, args.output, [args.scene])
    from .blender import cli_verbs
    return cli_verbs.export(args)


def _add_frame(p, verb: str) -> None:
    p.add_argument("--frame", type=int, default=None,
                   help=f"the .blend's frame to {verb} (default: the frame it was saved at); simulated hair "
                        "shows that frame, baked or replayed from the simulation's start")


def _check_frame(frame, kind: str, path: str) -> None:
    """--frame: a .blend's, within Blender's frame range."""
    if frame is None:
        return
    if kind != "blend":
        raise HairError(f"applies to a .blend input only ({path} is a {registry.get(kind).label} file)", "--frame")
    if not -MAX_FRAME <= frame <= MAX_FRAME:
        raise HairError(f"frame {frame} is outside Blender's {-MAX_FRAME}..{MAX_FRAME}", "--frame")


def _add_allow_outside(p) -> None:
    p.add_argument("--allow-outside", action="store_true",
                   help=".tfxproj: read files it names outside its own folder (absolute or ../ paths)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hair_preview", description="Hair Preview command-line verbs")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    for add in (_info_parser, _convert_parser, _render_parser, _report_parser, _regress_parser,
                _regress_merge_parser, _simulate_parser, _voxelize_parser, _demo_scene_parser, _export_parser):
        add(sub)
    return parser


def _info_parser(sub) -> None:
    p = sub.add_parser("info", help="print a hair file's header as JSON")
    p.add_argument("file")
    _add_allow_outside(p)
    p.set_defaults(run=cmd_info)


def _convert_parser(sub) -> None:
    p = sub.add_parser("convert", help="convert .tfx/.tfxproj/.hair to .hair or .tfx (points unmoved)")
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--follow", type=int, default=None, help="follow hairs per guide (.tfxproj; 0 = guides only)")
    p.add_argument("--seed", type=int, default=None, help="follow hair seed (.tfxproj; default 0)")
    p.add_argument("--thickness", type=float, default=None,
                   help="every strand's diameter, in the file's units (default: the input's own; "
                        "hair without: 2e-4 m, 0.02 for TressFX centimetres)")
    p.add_argument("--plain", action="store_true", help="classic Cem Yuksel (bits 0-4 only)")
    _add_allow_outside(p)
    cli_tfx.add_flags(p)
    p.set_defaults(run=cmd_convert)


def _render_parser(sub) -> None:
    p = sub.add_parser("render", help="render a .blend or a hair file to EXR (+ PNG, report)")
    p.add_argument("input")
    p.add_argument("--out", required=True, help="FRAME.exr")
    p.add_argument("--png", default=None)
    p.add_argument("--width", type=int, default=None)
    p.add_argument("--height", type=int, default=None)
    p.add_argument("--lod", choices=LOD_CHOICES, default=None,
                   help="level of detail: every strand (raster), a share of them widened by their width on "
                        "screen (thinned), volume raymarch, or per object by screen size (auto; the report "
                        "says each object's tier and share) (default: raster for a hair file, the objects' "
                        "own for a .blend)")
    p.add_argument(*OIT_FLAGS, dest="oit_technique", choices=OIT_CHOICES, default=None,
                   help="order-independent transparency technique: per-pixel linked lists, ShortCut (bounded "
                        "memory) or opaque strands (default: lists for a hair file, the scene's for a .blend)")
    p.add_argument("--report", default=None, help="REPORT.json")
    p.add_argument("--camera", default="", help="camera object name (.blend input)")
    p.add_argument("--no-meshes", dest="no_meshes", action="store_true",
                   help="draw the hair alone (.blend input: its meshes are drawn with the hair by default)")
    p.add_argument("--lod-thresholds", default=None, metavar="CALIBRATION.json",
                   help="lod_raster_px and lod_volume_px from a report's --calibrate (over the defaults for a "
                        "hair file, over the scene's and every object's for a .blend)")
    _add_frame(p, "render")
    _add_allow_outside(p)
    p.set_defaults(run=cmd_render)


def _report_parser(sub) -> None:
    p = sub.add_parser("report", help="error against time of every quality knob: report.json, a plot, a page")
    p.add_argument("input")
    p.add_argument("--out", required=True, help="DIR (made, or an earlier report replaced)")
    p.add_argument("--quick", action="store_true", help="a small sweep (2x2 reference, fewer values)")
    p.add_argument("--width", type=int, default=None)
    p.add_argument("--height", type=int, default=None)
    p.add_argument("--lod", choices=LOD_CHOICES, default=None)
    p.add_argument(*OIT_FLAGS, dest="oit_technique", choices=OIT_CHOICES, default=None)
    p.add_argument("--camera", default="", help="camera object name (.blend input)")
    p.add_argument("--no-meshes", dest="no_meshes", action="store_true",
                   help="draw the hair alone (.blend input: its meshes are drawn with the hair by default)")
    p.add_argument("--calibrate", action="store_true",
                   help="also write calibration.json: the LoD thresholds the distance sweep supports")
    p.add_argument("--follow", type=int, default=None, help="follow hairs per guide (.tfxproj; 0 = guides only)")
    p.add_argument("--seed", type=int, default=None, help="follow hair seed (.tfxproj; default 0)")
    _add_frame(p, "report on")
    _add_allow_outside(p)
    p.set_defaults(run=cmd_report)


def _regress_parser(sub) -> None:
    p = sub.add_parser("regress", help="render a .blend's frames x cameras and compare them with baselines "
                                        "(exit 1 when any fails)")
    p.add_argument("input", nargs="?", default=None,
                   help="SCENE.blend (default: the file Blender opened, blender -b SCENE.blend -c hair_preview ...)")
    p.add_argument("--baseline", required=True, metavar="DIR", help="one EXR per shot and baseline.json")
    p.add_argument("--frames", action="append", default=None, metavar="A..B", help="a frame range (repeatable)")
    p.add_argument("--frame", action="append", type=int, default=None, metavar="N", help="a frame (repeatable)")
    p.add_argument("--camera", action="append", default=None, metavar="NAME",
                   help="a camera object (repeatable; default: the scene camera)")
    p.add_argument("--lod", choices=LOD_CHOICES, default=None)
    p.add_argument(*OIT_FLAGS, dest="oit_technique", choices=OIT_CHOICES, default=None)
    p.add_argument("--width", type=int, default=None)
    p.add_argument("--height", type=int, default=None)
    p.add_argument("--no-meshes", dest="no_meshes", action="store_true",
                   help="draw the hair alone (.blend input: its meshes are drawn with the hair by default)")
    p.add_argument("--threshold", type=float, default=0.05, metavar="FLIP", help="the largest mean FLIP that passes")
    p.add_argument("--pixel-threshold", type=float, default=0.01, metavar="P",
                   help="the largest share of pixels above --pixel-level that passes")
    p.add_argument("--pixel-level", type=float, default=0.1, help="the per-pixel FLIP level (default 0.1)")
    p.add_argument("--update", action="store_true", help="write or replace the baselines (all or none)")
    p.add_argument("--junit", default=None, metavar="RESULTS.xml")
    p.add_argument("--html", default=None, metavar="REPORT.html")
    p.add_argument("--result", default=None, metavar="RESULT.json", help="this run's result (regress-merge joins them)")
    p.add_argument("--out", default="regress-out", metavar="DIR", help="thumbnails and failure pictures")
    p.add_argument("--shard", default=None, metavar="I/N", help="render only the I-th of N slices of the shots")
    p.add_argument("--keep-going", action="store_true", help="exit 0 when shots fail (a farm's shard: the merge decides)")
    p.add_argument("--tier", choices=("4.3", "3.3"), default=None, help="render at this GL tier (default: the context's)")
    p.add_argument("--allow-tier-change", action="store_true", help="compare with baselines of another GL tier")
    p.set_defaults(run=cmd_regress)


def _regress_merge_parser(sub) -> None:
    p = sub.add_parser("regress-merge", help="join regress shards' RESULT.json files: one summary, JUnit, exit status")
    p.add_argument("results", nargs="+", metavar="RESULT.json")
    p.add_argument("--junit", default=None, metavar="RESULTS.xml")
    p.add_argument("--html", default=None, metavar="REPORT.html")
    p.add_argument("--result", default=None, metavar="MERGED.json")
    p.set_defaults(run=cmd_regress_merge)


def _simulate_parser(sub) -> None:
    p = sub.add_parser("simulate", help="step a groom's guides through frames while the head moves (SIM.npz, report)")
    p.add_argument("input")
    p.add_argument("--frames", type=int, required=True, help="frames to step (frame 0 is the rest pose)")
    p.add_argument("--fps", type=float, default=24.0, help="frames per second, 0.001..10000 (default 24)")
    p.add_argument("--substeps", type=int, default=None, help="substeps per frame, 1..32 (default: the profile's)")
    p.add_argument("--iterations", type=int, default=None,
                   help="local shape and length constraint iterations, 0..50 (default: the .tfxsim's)")
    p.add_argument("--motion", default="still", metavar="SPEC",
                   help="shake|turn|jump|teleport|still[:AMPLITUDE[:PERIOD]]: up to +-3600 degrees (shake, "
                        "turn) or +-10000 metres (jump, teleport), a period of 0.001..1e6 seconds")
    p.add_argument("--profile", choices=("dry", "wet", "stiff"), default="dry",
                   help="the parameters a .tfxsim does not set")
    p.add_argument("--backend", choices=("auto", "gpu", "numpy"), default="auto",
                   help="compute shaders or the numpy reference (auto: the GPU where it has compute shaders)")
    p.add_argument("--param", action="append", default=None, metavar="NAME=VALUE",
                   help="set any simulation setting (sim/params.py SimParams: damping=0.3, collisions=off, "
                        "gravity_direction=0,0,-1, ...) over the profile, the files and --substeps/--iterations; "
                        "repeatable, the last of one name wins")
    p.add_argument("--out", default=None, help="SIM.npz: every frame's points")
    p.add_argument("--report", default=None, help="REPORT.json: per-frame errors, energy and timings")
    p.add_argument("--follow", type=int, default=None, help="follow hairs per guide (.tfxproj; 0 = guides only)")
    p.add_argument("--seed", type=int, default=None, help="follow hair seed (.tfxproj; default 0)")
    _add_allow_outside(p)
    p.set_defaults(run=cmd_simulate)


def _voxelize_parser(sub) -> None:
    p = sub.add_parser("voxelize", help="strand density and tangent grid of a hair file (.npz)")
    p.add_argument("input")
    p.add_argument("--res", type=int, default=256, help="voxels per side, 32..512")
    p.add_argument("--method", choices=("vertex", "segment"), default="segment")
    p.add_argument("--out", required=True, help="GRID.npz")
    _add_allow_outside(p)
    p.set_defaults(run=cmd_voxelize)


def _demo_scene_parser(sub) -> None:
    p = sub.add_parser("demo-scene", help="build the procedural demo groom into a .blend")
    p.add_argument("output")
    p.add_argument("--strands", type=int, default=20000)
    p.add_argument("--points", type=int, default=16)
    p.add_argument("--style", choices=("straight", "wavy", "curly"), default="wavy")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(run=cmd_demo_scene)


def _export_parser(sub) -> None:
    p = sub.add_parser("export", help="export a .blend's hair to .hair or .tfx")
    p.add_argument("scene")
    p.add_argument("output")
    p.add_argument("--object", default="")
    p.add_argument("--plain", action="store_true")
    p.add_argument("--up", choices=("Z", "Y"), default=None, help="the file's up axis (default: Z, Y for .tfx)")
    p.add_argument("--evaluated-curves", action="store_true", help="the points Blender draws the curves through, "
                   "not their control points (every format's default)")
    p.add_argument("--thickness", type=float, default=None,
                   help="every strand's diameter, in scene units (default: the curves' radius x 2)")
    _add_frame(p, "export")
    cli_tfx.add_flags(p, scene=True)
    p.set_defaults(run=cmd_export)


def _subject(args) -> str | None:
    """The file an error without a path of its own is about: the verb's input."""
    for name in ("file", "input", "scene", "output"):
        if getattr(args, name, None):
            return getattr(args, name)
    return None


def main(argv: list[str]) -> int:
    args = None
    notices.clear()
    try:
        with interrupts_unwind():
            args = build_parser().parse_args(argv)
            code = args.run(args)
    except HairError as exc:
        path = exc.path or _subject(args)
        print(f"error: {path}: {exc.message}" if path else f"error: {exc.message}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"error: {_subject(args) or 'hair_preview'}: not enough memory (set "
              f"{safe_input.MAX_POINTS_ENV} lower to refuse such input before it is read)", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"error: interrupted by {signal.Signals(signum).name}; unfinished outputs removed", file=sys.stderr)
        return 128 + signum
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    for line in notices.pending():
        print(line, file=sys.stderr)
    return code
