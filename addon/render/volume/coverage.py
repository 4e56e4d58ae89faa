"""How much of a voxel's face one density count covers: the link between the grid's strand
counts and optical depth, shared by local ambient occlusion (both paths) and the raymarch's
visible layer.

A count stands for a piece of strand of length ``l`` and diameter ``d``; across a voxel of mean
side ``v`` it covers ``l * d / v^2`` of the face (strand layers = optical depth). Vertex
voxelization counts points, each standing for one segment length ``L``; segment voxelization
counts (segment, voxel) crossings, each covering ``L / (L / v + 1)`` of strand -- a segment
spreads its length over about ``L / v + 1`` voxels.
"""
from __future__ import annotations

import numpy as np

SAMPLED_STRANDS = 4096    # strands measured for the mean segment length and diameter (evenly spaced)


def _sampled_points(strands) -> tuple:
    """(point indices, points per strand) of at most SAMPLED_STRANDS evenly spaced strands:
    the grid is rebuilt every frame, and exact means over millions of points are not needed."""
    chosen = np.unique(np.linspace(0, strands.strand_count - 1,
                                   min(strands.strand_count, SAMPLED_STRANDS)).astype(np.int64))
    return strands.point_indices(chosen), strands.points_per_strand[chosen]


def _mean_segment_length(strands, index: np.ndarray, counts: np.ndarray) -> float:
    p = np.take(strands.points, index, axis=0).astype(np.float64)
    inside = np.ones(len(p) - 1, bool)                 # consecutive points of one strand
    inside[np.cumsum(counts)[:-1] - 1] = False
    length = np.linalg.norm(np.diff(p, axis=0)[inside], axis=1)
    value = float(length.mean()) if len(length) else 0.0
    return value if np.isfinite(value) else 0.0


def mean_segment_length(strands) -> float:
    """Mean segment length over at most SAMPLED_STRANDS evenly spaced strands."""
    if strands.segment_count == 0:
        return 0.0
    return _mean_segment_length(strands, *_sampled_points(strands))


def layers_per_count(strands, voxel_size, default_thickness: float, method: str = "vertex") -> float:
    """Strand layers (projected strand area / voxel face area) one density count adds."""
    if strands.point_count == 0:
        return 0.0
    v = float(np.prod(np.asarray(voxel_size, np.float64))) ** (1.0 / 3.0)
    if not (v > 0.0) or not np.isfinite(v):
        return 0.0
    index, counts = _sampled_points(strands)
    if strands.thickness is not None and len(strands.thickness):
        diameter = float(np.mean(np.maximum(np.take(strands.thickness, index), 0.0)))
    else:
        diameter = float(default_thickness)
    seg_len = _mean_segment_length(strands, index, counts) if strands.segment_count else 0.0
    if method == "vertex":
        piece = seg_len * strands.segment_count / strands.point_count
    else:
        piece = seg_len / (seg_len / v + 1.0)
    value = piece * diameter / (v * v)
    return value if np.isfinite(value) and value >= 0.0 else 0.0
