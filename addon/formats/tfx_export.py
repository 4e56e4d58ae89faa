"""Hair out to TressFX: strands resampled to one power-of-two vertex count, the ``.tfx``
written, and beside it on request the ``.tfxproj`` naming it and the ``.tfxbone``
binding its roots to a skeleton — all renamed into place together or none (a failed
export leaves every old file as it was). The CLI's ``convert``/``export`` and the
Blender operator share this; the bones come from addon/blender (the skinned surface)."""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from ..files.atomic_write import staged_outputs
from ..resample import DEFAULT_TOLERANCE, Resampled, check_vertex_count, default_vertex_count, resample
from ..strands import HairError, StrandSet
from .base import Format, WriteOptions
from .tfx_write import encode_tfxproj, pieces, project_path, tfx_layout
from .tfxbone import BoneBinding, encode_tfxbone
from .tressfx import UNITS_PER_METRE, TfxProjGroup, is_tfx, read_tfx_format


@dataclass(frozen=True)
class TfxOptions:
    """``vertices``: per strand (None: the smallest of 4..64 at or above the median count);
    ``project``: write the ``.tfxproj`` with these follow-hair settings (file units)."""

    vertices: int | None = None
    smooth: bool = False
    tolerance: float = DEFAULT_TOLERANCE
    project: bool = False
    follow: int = 0
    follow_radius: float = 0.0
    tip_separation: float = 0.0


@dataclass
class TfxExport:
    """What one export wrote and what resampling cost."""

    resampled: Resampled
    paths: list = field(default_factory=list)
    bytes: int = 0

    def as_dict(self) -> dict:
        return {"paths": self.paths, "bytes": self.bytes, **self.resampled.as_dict()}


def bone_path(tfx_path: str) -> str:
    return os.path.splitext(tfx_path)[0] + ".tfxbone"


def export_tfx(path: str, strands: StrandSet, options: TfxOptions = TfxOptions(),
               bones: BoneBinding | None = None) -> TfxExport:
    """Resample ``strands`` and write them to ``path`` (+ .tfxproj, + .tfxbone for ``bones``,
    one binding per strand in strand order)."""
    vertices = check_vertex_count(options.vertices) if options.vertices is not None \
        else default_vertex_count(strands)
    if options.follow < 0:
        raise HairError(f"follow hairs per guide must be 0 or more, got {options.follow}", "--follow")
    if bones is not None and len(bones.bones) != strands.strand_count:
        raise HairError(f"{len(bones.bones)} bone bindings for {strands.strand_count} strands")
    done = resample(strands, vertices, options.smooth, options.tolerance)
    outputs = [(path, tfx_layout(done.strands))]
    if options.project:
        group = TfxProjGroup(os.path.basename(path), options.follow, options.follow_radius, options.tip_separation)
        outputs.append((project_path(path), [encode_tfxproj([group], os.path.splitext(os.path.basename(path))[0])]))
    if bones is not None:
        outputs.append((bone_path(path), [encode_tfxbone(bones)]))
    result = TfxExport(done)
    with staged_outputs() as batch:
        for target, parts in outputs:
            tmp = batch.add(target)
            try:
                with open(tmp, "wb") as handle:
                    for part in parts:
                        for piece in pieces(part):
                            handle.write(piece)
            except OSError as exc:
                raise HairError(f"cannot write ({exc.strerror})", target) from None
            result.paths.append(target)
            result.bytes += sum(len(part) for part in parts)
    return result


def _write_format(path: str, strands: StrandSet, options: WriteOptions) -> int:
    return export_tfx(path, strands, TfxOptions(vertices=options.vertices, smooth=options.smooth)).bytes


TFX = Format("tfx", "TressFX", (".tfx",), detect=is_tfx, read=read_tfx_format, write=_write_format, up="Y",
             units_per_metre=UNITS_PER_METRE)
