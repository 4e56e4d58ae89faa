"""Hair curves as Blender evaluates them, on the CPU (no bpy): the uniform Catmull-Rom spline
through each strand's points with its ends doubled (Blender's curve_catmull_rom.cc), each
control segment cut into ``resolution`` pieces, so a strand of n points becomes
(n − 1) × resolution + 1 points. What ``export --evaluated-curves`` writes; the overlay
evaluates the same spline on the GPU (gpu_shaders/raster/curve_pieces.glsl). Bézier curves by
their handles, the form the overlay and headless frames draw them in."""
from __future__ import annotations

import numpy as np

from .strands import HairError, StrandSet


def catmull_rom(p: np.ndarray, j: np.ndarray, f: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Points on segment j (from point j to j + 1) at parameter f, with the neighbours clamped
    to each strand's ``first`` and ``last`` points (the doubled ends)."""
    p0, p1, p2, p3 = (p[np.maximum(j - 1, first)], p[j], p[j + 1], p[np.minimum(j + 2, last)])
    t = f[..., None]
    s = 1.0 - t
    return 0.5 * (p0 * (-t * s * s) + p1 * (2.0 + t * t * (3.0 * t - 5.0))
                  + p2 * (2.0 + s * s * (3.0 * s - 5.0)) + p3 * (-s * t * t))


def _pieces(strands: StrandSet, resolution: int):
    """Each strand cut into ``resolution`` pieces per control segment: the new point counts
    (n − 1) × resolution + 1, and for every new point its segment j and parameter f on it."""
    if not 1 <= resolution <= 1024:
        raise HairError(f"a curve resolution must be 1..1024, got {resolution}")
    strands.validate()
    counts = strands.points_per_strand
    new_counts = (counts - 1) * resolution + 1
    strand = np.repeat(np.arange(strands.strand_count), new_counts)
    local = np.arange(int(new_counts.sum())) - np.repeat(np.cumsum(new_counts) - new_counts, new_counts)
    first, last = strands.offsets[:-1][strand], strands.offsets[1:][strand] - 1
    j = np.minimum(first + local // resolution, last - 1)
    f = np.where(first + local // resolution > last - 1, 1.0, (local % resolution) / resolution)
    return new_counts, j, f, first, last


def _with_points(strands: StrandSet, points: np.ndarray, new_counts, j, f) -> StrandSet:
    """The evaluated strands: ``points``, per-point arrays interpolated linearly along each
    segment (as Blender interpolates attributes to evaluated points), tangents recomputed."""
    extra = {}
    for key in ("thickness", "transparency", "color", "uv"):
        value = getattr(strands, key)
        if value is not None:
            v = value.astype(np.float64)
            w = f if v.ndim == 1 else f[:, None]
            extra[key] = v[j] + w * (v[j + 1] - v[j])
    meta = {k: v for k, v in strands.meta.items() if k != "curve"}
    return StrandSet.from_counts(points, new_counts, name=strands.name, meta=meta, **extra)


def evaluated(strands: StrandSet, resolution: int) -> StrandSet:
    """``strands`` evaluated as Catmull-Rom curves of ``resolution`` pieces per segment."""
    new_counts, j, f, first, last = _pieces(strands, resolution)
    points = catmull_rom(strands.points.astype(np.float64), j, f, first, last)
    return _with_points(strands, points, new_counts, j, f)


def bezier_evaluated(strands: StrandSet, left: np.ndarray, right: np.ndarray, resolution: int) -> StrandSet:
    """``strands`` evaluated as Bézier curves of ``resolution`` pieces per segment: segment j
    is the cubic from point j (its ``right`` handle) to point j + 1 (its ``left`` handle), at
    uniform parameter steps as Blender's curve_bezier.cc evaluates it. (Blender draws a segment
    whose two handles are both of type Vector as one straight piece; its cubic is that line.)"""
    if left.shape != strands.points.shape or right.shape != strands.points.shape:
        raise HairError(f"Bézier handles of {len(left)} and {len(right)} points for {strands.point_count} points")
    new_counts, j, f, _, _ = _pieces(strands, resolution)
    p = strands.points.astype(np.float64)
    t = f[:, None]
    s = 1.0 - t
    points = (p[j] * (s * s * s) + right[j].astype(np.float64) * (3.0 * s * s * t)
              + left[j + 1].astype(np.float64) * (3.0 * s * t * t) + p[j + 1] * (t * t * t))
    return _with_points(strands, points, new_counts, j, f)
