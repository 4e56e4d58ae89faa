"""The far LoD's voxelize pass: each volume object's strands into its own grid, kept while
the object's hair and the grid's knobs stay. The grid and the strand stride follow the
object's size on screen (the policy below); tier 4.3 voxelizes on the GPU, tier 3.3 with
numpy (vertex method) and uploads, as DESIGN.md's capability tiers say."""
from __future__ import annotations

import math
from typing import Optional

from ...strands import StrandSet
from .base import RenderPass


def grid_resolution(look, projected_px: float) -> int:
    """The object's fixed ``volume_resolution`` (its ObjectLook's, or a Settings'), or (0)
    about one voxel per two pixels of the object's projected size: the nearest power of two
    to half of it, 64..256. A far object then rebuilds a small grid each frame instead of a
    256³ one it cannot show. Measured
    (tests/bench/bench_lod.py, block tone error against the strands): at 165 px 64³ is
    within 0.006 of 128³ for 1.6x less rebuild; at 334 px 64³, 128³ and 256³ agree; 32³ is
    up to 0.017 worse, hence the floor."""
    if look.volume_resolution:
        return look.volume_resolution
    if not math.isfinite(projected_px):
        return 256
    return int(min(max(2 ** round(math.log2(max(projected_px / 2.0, 1.0))), 64), 256))


MAX_AUTO_STRAND_STRIDE = 32
STRANDS_PER_FACE_VOXEL = 2


def strand_stride(settings, strands: StrandSet, resolution: int, projected_px: float = math.inf) -> int:
    """The fixed Settings.volume_strand_stride, or (0) how many strands one voxelized strand
    stands for: one per STRANDS_PER_FACE_VOXEL x N^2 strands, at most 32, where N is the grid
    or, when the grid is finer than two pixels a voxel (its 64³ floor under a tiny object),
    half the object's size in pixels: what the screen can show. A small grid under a dense
    groom holds many strands per voxel, so every k-th strand at weight k gives the same
    density for 1/k of the work. Measured (block tone error against the strands, ponytail and
    bear at 82 to 334 px): up to the rule's k, 16 and 32 stay within 0.005 of k = 4 (the
    bear's fur a little more speckled); past it (the ponytail at 165 px at k = 32 where the
    rule says 16) the locks turn stringy. At 82 px the ponytail's k = 32 (by the screen)
    looks as k = 16 (by the 64³ grid), 0.002 apart."""
    if settings.volume_strand_stride:
        return settings.volume_strand_stride
    cells = min(float(resolution), max(projected_px / 2.0, 1.0))
    per_voxel = strands.strand_count / (STRANDS_PER_FACE_VOXEL * cells * cells)
    return int(min(max(math.floor(per_voxel), 1), MAX_AUTO_STRAND_STRIDE))


def _ordinal(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 13 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def ordinal(k: int) -> str:
    suffix = "th" if 10 <= k % 100 <= 13 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def volume_key(frame, obj) -> Optional[tuple]:
    if obj.token is None:
        return None
    s = frame.plan.settings
    return (obj.token, frame.plan.tier.name, obj.volume_resolution, s.volume_method, obj.volume_stride,
            s.volume_empty_space_skipping)


def describe_voxelize(plan, obj) -> str:
    stride = obj.volume_stride
    every = "every strand" if stride == 1 else f"every {ordinal(stride)} strand (weight {stride})"
    n = obj.volume_resolution
    if plan.tier.compute:
        return f"{plan.settings.volume_method}-based voxelization of {every} into {n}\u00b3 on the GPU"
    return f"tier {plan.tier.name}: vertex-based voxelization of {every} into {n}\u00b3 with numpy, uploaded"


class VoxelizePass(RenderPass):
    name = "voxelize"

    def kept(self, frame, obj=None) -> Optional[str]:
        grid = obj.state.volume
        if not grid.kept(volume_key(frame, obj)):
            return None
        obj.volume_grid = grid.grid
        return (f"left out: the strands and the {obj.volume_resolution}\u00b3 grid did not change "
                f"since the last frame")

    def run(self, frame, obj=None) -> None:
        s = frame.plan.settings
        on_gpu = frame.plan.tier.compute
        grid = obj.state.volume
        obj.volume_grid = grid.build(obj.strands, volume_key(frame, obj), on_gpu, obj.volume_resolution,
                                     s.volume_method if on_gpu else "vertex", None,
                                     mip=on_gpu and s.volume_empty_space_skipping,
                                     strand_stride=obj.volume_stride, bbox=obj.bbox)
        frame.uploaded_bytes += grid.uploaded_bytes
