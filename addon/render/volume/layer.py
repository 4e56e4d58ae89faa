"""One hair object drawn by the far level of detail: voxelize, then raymarch
into an offscreen target. The frame graph calls this per volume object and
composites the result with the raster layer."""
from __future__ import annotations

import math

import numpy as np

from ...strands import StrandSet
from .coverage import layers_per_count
from .cpu_voxelize import release_grid, upload_grid, voxelize_cpu
from .raymarch import RaymarchPass, VolumeSettings, screen_rect, volume_target
from .voxelize import voxelize


def volume_settings(settings, resolution: int) -> VolumeSettings:
    """The raster Settings' shared knobs carried over to the raymarch: the same Kajiya-Kay
    lobes, ambient, shadows and ambient occlusion, so far and near objects match. The AO taps
    sit as far from the point in world units as on the strands, whose AO grid has
    ``ao_resolution`` voxels across the same box."""
    return VolumeSettings(diffuse=settings.diffuse, ambient=settings.ambient,
                          primary=(settings.primary_shift, settings.primary_exponent,
                                   settings.primary_strength),
                          secondary=(settings.secondary_shift, settings.secondary_exponent,
                                     settings.secondary_strength),
                          shadows=settings.shadows, shadow_opacity=settings.shadow_opacity,
                          strand_spacing=settings.strand_spacing,
                          shadow_epsilon=settings.shadow_epsilon,
                          ambient_occlusion=settings.ambient_occlusion,
                          ao_strength=settings.ao_strength,
                          ao_radius_voxels=settings.ao_radius_voxels * resolution / settings.ao_resolution,
                          background_depth=settings.background_depth,
                          timing=settings.timing)


def hair_colour(strands: StrandSet, settings) -> tuple:
    if strands.color is None or not strands.point_count:
        return tuple(settings.default_color)
    return tuple(float(c) for c in strands.color.mean(axis=0))


def _raymarch_pass(gpu, tier) -> RaymarchPass:
    key = f"volume_raymarch_{tier.name}"
    rp = gpu.cache.get(key)
    if rp is None:
        rp = gpu.cache[key] = RaymarchPass(gpu, version=430 if tier.linked_lists else 330)
    return rp


def grid_resolution(settings, projected_px: float) -> int:
    """The fixed Settings.volume_resolution, or (0) about one voxel per two pixels of the
    object's projected size: the nearest power of two to half of it, 64..256. A far object
    then rebuilds a small grid each frame instead of a 256³ one it cannot show. Measured
    (tests/bench/bench_lod.py, block tone error against the strands): at 165 px 64³ is
    within 0.006 of 128³ for 1.6x less rebuild; at 334 px 64³, 128³ and 256³ agree; 32³ is
    up to 0.017 worse, hence the floor."""
    if settings.volume_resolution:
        return settings.volume_resolution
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


def _pass_ms(gpu_ms: dict, wall_ms: dict | None) -> float:
    """A pass's time: the glFinish-bracketed wall clock where the volume code kept one
    (software GL, whose timer queries read ~0), else the GPU timer queries."""
    times = wall_ms or gpu_ms or {}
    return float(times["total"] if "total" in times else sum(times.values()))


def render_volume_layer(gpu, strands: StrandSet, view, lights, settings, tier, projected_px: float,
                        bbox=None) -> tuple:
    """(color (H,W,4) premultiplied, depth (H,W), pass records) for one object (``bbox``: its
    bounding box, when the frame has it already).

    GL 4.3 voxelizes on the GPU; GL 3.3 builds the grid with numpy (vertex
    method) and uploads it, as DESIGN.md's capability tiers say.
    """
    res, method = grid_resolution(settings, projected_px), settings.volume_method
    vs = volume_settings(settings, res)
    on_gpu = tier.linked_lists
    stride = strand_stride(settings, strands, res, projected_px)
    every = "every strand" if stride == 1 else f"every {_ordinal(stride)} strand (weight {stride})"
    if on_gpu:
        grid = voxelize(strands, res, method, ctx=gpu, mip=vs.empty_space_skipping, strand_stride=stride,
                        bbox=bbox)
        voxel_reason = f"{method}-based voxelization of {every} into {res}³ on the GPU"
        if not grid.rebuilt:
            voxel_reason = f"left out: the strands and the {res}³ grid did not change since the last frame"
    else:
        grid = upload_grid(gpu, voxelize_cpu(strands, res, "vertex", strand_stride=stride), mip=False)
        voxel_reason = (f"tier {tier.name}: vertex-based voxelization of {every} into {res}³ with "
                        f"numpy, uploaded")
    voxel_ms = _pass_ms(grid.timings_ms, grid.wall_ms)
    vs = vs.replace(strand_layers=layers_per_count(strands, grid.voxel_size, settings.default_thickness,
                                                   grid.method))
    target = volume_target(gpu, view.width, view.height)
    rect = screen_rect(view.view_matrix, view.projection, *grid.bounds, view.width, view.height)
    try:
        target.clear(vs.background_depth, rect)
        report = _raymarch_pass(gpu, tier).run(grid, view.view_matrix, view.projection, view.width,
                                               view.height, lights, hair_colour(strands, settings),
                                               target.fbo, vs)
        color, depth = target.read(vs.background_depth, rect)
    finally:
        if not on_gpu:
            release_grid(grid)
    march_ms = _pass_ms(report["gpu_ms"], report.get("wall_ms"))
    skipping = "with min/max mip empty-space skipping" if report["empty_space_skipping"] else "brute force"
    records = [
        {"name": "voxelize", "ran": bool(grid.rebuilt), "reason": voxel_reason, "gpu_ms": round(voxel_ms, 4)},
        {"name": "volume_raymarch", "ran": True,
         "reason": f"isosurface march {skipping}, {report['faces']} faces of the grid box",
         "gpu_ms": round(march_ms, 4)},
    ]
    return color, depth, records
