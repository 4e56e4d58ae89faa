"""Command-line verbs, the same from ``python -m hair_preview`` and from
``blender -b file.blend -c hair_preview``.

Bad input exits with status 2 and one line on stderr:
``error: <path>: <what is wrong>``. No output file is written on error.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from ..exporters import hair_format, tressfx
from .strands import HairError, concatenate


DEFAULT_SIZE = (1280, 720)  # render size for hair files (a .blend brings its own)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise HairError(f"{self.prog}: {message}")


def _exists(path: str) -> str:
    if not os.path.exists(path):
        raise HairError("no such file", path)
    return path


def detect_format(path: str) -> str:
    _exists(path)
    if path.lower().endswith(".tfxproj"):
        return "tfxproj"
    with open(path, "rb") as handle:
        head = handle.read(4)
    if head == hair_format.MAGIC:
        return "hair"
    if len(head) == 4 and np.frombuffer(head, "<f4")[0] in (3.0, 4.0):
        return "tfx"
    if head.startswith(b"BLEN") or head[:2] in (b"\x1f\x8b", b"\x28\xb5"):
        return "blend"
    raise HairError("unknown file type (not .hair, .tfx, .tfxproj or .blend)", path)


def load_strands(path: str, follow: int | None = None, seed: int = 0):
    """Any hair file as one StrandSet, plus its info dict for ``info``."""
    kind = detect_format(path)
    if kind == "hair":
        hf = hair_format.read(path)
        return hf.strands, {"format": hf.format, "arrays": hf.arrays, "notes": hf.notes}
    if kind == "tfx":
        asset = tressfx.read_tfx(path)
        return asset.strands, {"format": f"tfx{asset.version}", "arrays": asset.arrays}
    if kind == "tfxproj":
        sets = tressfx.read_tfxproj(path, follow, seed)
        return concatenate(sets, name=os.path.basename(path)), {
            "format": "tfxproj", "arrays": ["vertices"], "groups": [s.name for s in sets]}
    raise HairError("a .blend file is not a hair file here; use export or render", path)


def cmd_info(args) -> int:
    strands, info = load_strands(args.file)
    lo, hi = strands.bbox()
    out = {"format": info["format"], "strands": strands.strand_count, "points": strands.point_count,
           "segments": strands.segment_count, "arrays": info["arrays"],
           "bbox_min": [float(x) for x in lo], "bbox_max": [float(x) for x in hi]}
    for key in ("groups", "notes"):
        if info.get(key):
            out[key] = info[key]
    print(json.dumps(out))
    return 0


def cmd_convert(args) -> int:
    kind = detect_format(args.input)
    if kind == "blend":
        raise HairError("convert reads .tfx, .tfxproj or .hair; for a .blend use export", args.input)
    strands, _ = load_strands(args.input, args.follow, args.seed)
    hair_format.write(args.output, strands, extended=not args.plain)
    return 0


TRESSFX_UNITS_PER_METRE = 100.0


def cmd_render(args) -> int:
    for name in ("width", "height"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise HairError(f"--{name} must be positive (got {getattr(args, name)})")
    kind = detect_format(args.input)
    if kind == "blend":
        from .blender import cli_verbs
        return cli_verbs.render_blend(args)
    if args.camera:
        raise HairError("--camera needs a .blend input", args.input)
    from . import render_job
    from .render.settings import Settings
    strands, _ = load_strands(args.input)
    view = render_job.auto_view(strands, args.width or DEFAULT_SIZE[0], args.height or DEFAULT_SIZE[1],
                                y_up=kind in ("tfx", "tfxproj"))
    png_writer = None
    if args.png:
        from .blender.png_output import write_png
        png_writer = write_png
    # TressFX assets are in centimetres (the importer scales them by 0.01): the default strand
    # diameter and the deep shadows' strand spacing are lengths in those units, not 2e-4 cm.
    units_per_metre = TRESSFX_UNITS_PER_METRE if kind in ("tfx", "tfxproj") else 1.0
    settings = Settings(lod=args.lod).in_scene_units(units_per_metre)
    render_job.render_to_files(strands, view, render_job.default_lights(view), settings, args.out,
                               args.report, png_writer, args.png, args.lod)
    return 0


def cmd_voxelize(args) -> int:
    from .render.volume import VolumeError, voxelize
    strands, _ = load_strands(args.input)
    try:
        grid = voxelize(strands, args.res, args.method)
    except VolumeError as exc:
        raise HairError(str(exc), args.input) from None
    from .frame_files import replaced_on_success
    out = args.out if args.out.endswith(".npz") else args.out + ".npz"
    with replaced_on_success(out, ".npz") as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, density=grid.density.astype(np.uint32),
                                tangent=grid.tangent.astype(np.float32),
                                origin=np.asarray(grid.origin, np.float32),
                                voxel_size=np.asarray(grid.voxel_size, np.float32))
    return 0


def cmd_demo_scene(args) -> int:
    from .blender import cli_verbs
    return cli_verbs.demo_scene(args)


def cmd_export(args) -> int:
    from .blender import cli_verbs
    return cli_verbs.export(args)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hair_preview", description="Hair Preview command-line verbs")
    sub = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)
    p = sub.add_parser("info", help="print a hair file's header as JSON")
    p.add_argument("file")
    p.set_defaults(run=cmd_info)
    p = sub.add_parser("convert", help="convert .tfx/.tfxproj/.hair to .hair")
    p.add_argument("input")
    p.add_argument("output")
    p.add_argument("--follow", type=int, default=None, help="follow hairs per guide (.tfxproj; 0 = guides only)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--plain", action="store_true", help="classic Cem Yuksel (bits 0-4 only)")
    p.set_defaults(run=cmd_convert)
    p = sub.add_parser("render", help="render a .blend or a hair file to EXR (+ PNG, report)")
    p.add_argument("input")
    p.add_argument("--out", required=True, help="FRAME.exr")
    p.add_argument("--png", default=None)
    p.add_argument("--width", type=int, default=None)
    p.add_argument("--height", type=int, default=None)
    p.add_argument("--lod", choices=("raster", "volume", "auto"), default="raster",
                   help="level of detail: strands, volume raymarch, or per object by screen size")
    p.add_argument("--report", default=None, help="REPORT.json")
    p.add_argument("--camera", default="", help="camera object name (.blend input)")
    p.set_defaults(run=cmd_render)
    p = sub.add_parser("voxelize", help="strand density and tangent grid of a hair file (.npz)")
    p.add_argument("input")
    p.add_argument("--res", type=int, default=256, help="voxels per side, 32..512")
    p.add_argument("--method", choices=("vertex", "segment"), default="segment")
    p.add_argument("--out", required=True, help="GRID.npz")
    p.set_defaults(run=cmd_voxelize)
    p = sub.add_parser("demo-scene", help="build the procedural demo groom into a .blend")
    p.add_argument("output")
    p.add_argument("--strands", type=int, default=20000)
    p.add_argument("--points", type=int, default=16)
    p.add_argument("--style", choices=("straight", "wavy", "curly"), default="wavy")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(run=cmd_demo_scene)
    p = sub.add_parser("export", help="export a .blend's hair to .hair")
    p.add_argument("scene")
    p.add_argument("output")
    p.add_argument("--object", default="")
    p.add_argument("--plain", action="store_true")
    p.add_argument("--up", choices=("Z", "Y"), default="Z")
    p.set_defaults(run=cmd_export)
    return parser


def main(argv: list[str]) -> int:
    try:
        args = build_parser().parse_args(argv)
        if getattr(args, "follow", None) is not None and args.follow < 0:
            raise HairError("--follow must be 0 or more")
        return args.run(args)
    except HairError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
