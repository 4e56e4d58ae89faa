"""The TressFX output flags of ``convert`` and ``export`` (OUT.tfx): vertices per strand,
smoothing, the tolerance resampling is judged by, the ``.tfxproj`` and its follow hairs,
and (``export``) the ``.tfxbone``. Flags for a ``.tfx`` output given with another output
are refused, naming the flag; every companion file is checked as an output before work."""
from __future__ import annotations

import numpy as np

from .files.atomic_write import check_distinct, check_target
from .formats import registry
from .formats.tfx_export import TfxOptions, bone_path, export_tfx
from .formats.tfx_write import project_path
from .notices import note
from .resample import DEFAULT_TOLERANCE, VERTEX_COUNTS, check_vertex_count
from .strands import HairError

FLAGS = {"vertices": "--vertices", "smooth": "--smooth", "tolerance": "--tolerance", "project": "--project",
         "follow_hairs": "--follow-hairs", "follow_radius": "--follow-radius",
         "tip_separation": "--tip-separation", "bones": "--bones", "scale": "--scale"}
PROJECT_FLAGS = ("follow_hairs", "follow_radius", "tip_separation")


def add_flags(p, scene: bool = False) -> None:
    """The flags; ``scene``: with those of an export from a scene (bones, scale)."""
    g = p.add_argument_group("TressFX output (OUT.tfx)")
    g.add_argument("--vertices", type=int, default=None,
                   help=f"vertices per strand, one of {', '.join(map(str, VERTEX_COUNTS))} (default: the smallest "
                        f"at or above the median points per strand); other strands are resampled by arc length")
    g.add_argument("--smooth", action="store_true", help="resample on the Catmull-Rom spline through the points")
    g.add_argument("--tolerance", type=float, default=None,
                   help=f"deviation, as a share of a strand's length, above which resampled strands are "
                        f"counted (default {DEFAULT_TOLERANCE})")
    g.add_argument("--project", action="store_true", help="also write OUT.tfxproj naming OUT.tfx")
    g.add_argument("--follow-hairs", type=int, default=None, help="follow hairs per guide in the .tfxproj (0)")
    g.add_argument("--follow-radius", type=float, default=None, help="their root radius, file units (0)")
    g.add_argument("--tip-separation", type=float, default=None, help="their tip separation factor (0)")
    if scene:
        g.add_argument("--bones", action="store_true",
                       help="also write OUT.tfxbone: each root's four bones from its skinned surface")
        g.add_argument("--scale", type=float, default=None,
                       help="file units per scene unit (default 100: TressFX assets are in centimetres)")


def _given(args) -> list:
    return [name for name in FLAGS if getattr(args, name, None) not in (None, False)]


def options(args, out: str, inputs=()) -> TfxOptions | None:
    """The TressFX options the flags ask for (None: ``out`` is no .tfx), checked, and the
    companion files checked as outputs that are none of ``inputs``."""
    fmt = registry.for_output(out)
    given = _given(args)
    if fmt.kind != "tfx":
        if given:
            raise HairError(f"applies to a .tfx output only ({out} is a {fmt.label} file)", FLAGS[given[0]])
        return None
    if getattr(args, "plain", False):
        raise HairError("applies to a .hair output only", "--plain")
    if not args.project and set(given) & set(PROJECT_FLAGS):
        raise HairError("sets the .tfxproj's follow hairs: give --project too",
                        FLAGS[next(n for n in given if n in PROJECT_FLAGS)])
    if args.vertices is not None:
        check_vertex_count(args.vertices)
    for name in ("tolerance", "follow_radius", "tip_separation"):
        value = getattr(args, name)
        if value is not None and not (np.isfinite(value) and value >= 0.0):
            raise HairError(f"must be finite and 0 or more (got {value})", FLAGS[name])
    scale = getattr(args, "scale", None)
    if scale is not None and not (np.isfinite(scale) and scale > 0.0):
        raise HairError(f"must be finite and > 0 (got {scale})", FLAGS["scale"])
    if (args.follow_hairs or 0) < 0:
        raise HairError(f"must be 0 or more (got {args.follow_hairs})", FLAGS["follow_hairs"])
    for path, label in companions(args, out):
        check_target(path, label)
    check_distinct([(out, "OUT")] + companions(args, out), inputs)
    tolerance = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    return TfxOptions(args.vertices, args.smooth, tolerance, args.project, args.follow_hairs or 0,
                      args.follow_radius or 0.0, args.tip_separation or 0.0)


def companions(args, out: str) -> list:
    """(path, label) of the files beside OUT.tfx the flags ask for."""
    paths = [(project_path(out), "the .tfxproj")] if getattr(args, "project", False) else []
    return paths + ([(bone_path(out), "the .tfxbone")] if getattr(args, "bones", False) else [])


def convert(args, loaded, tfx: TfxOptions, thickness: float | None) -> int:
    """``convert`` to OUT.tfx (and companions) from ``loaded`` (formats.loading.Loaded), noting
    what resampling cost; ``thickness``: every strand's diameter instead of the input's."""
    check_distinct([(args.output, "OUT")] + companions(args, args.output), loaded.sources)
    strands = loaded.strands
    if thickness is not None:
        strands.thickness = np.full(strands.point_count, thickness, np.float32)
    note(export_tfx(args.output, strands, tfx).resampled.summary(), args.output)
    return 0

