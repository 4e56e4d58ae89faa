"""Slow, exact CPU references for the voxelization tests (tiny inputs only).

``segment_dda_reference`` is the 3-D DDA of voxelize_segment.comp written out per segment in
numpy float32 scalars, operation for operation (the shader marks those values ``precise``),
so GPU and CPU agree voxel for voxel, ties included. ``vertex_reference`` bins points one by
one. Neither is used by the renderer: see cpu_voxelize.py for the vectorized fallback.
"""
from __future__ import annotations

import math

import numpy as np

from ...strands import StrandSet
from .grid import to_grid

F = np.float32
NO_CROSSING = F(3.0e38)


def _inside(g, n) -> bool:
    return all(F(0.0) <= c <= F(n) for c in g)


def _voxel(g, n) -> tuple:
    return tuple(min(max(int(math.floor(c)), 0), n - 1) for c in g)


def vertex_reference(strands: StrandSet, n: int, origin, voxel_size) -> np.ndarray:
    out = np.zeros((n, n, n), np.uint32)
    for g in to_grid(strands.points, origin, voxel_size):
        if _inside(g, n):
            out[_voxel(g, n)] += 1
    return out


def segment_voxels(g0, g1, n: int) -> list:
    """Voxels (x, y, z) one segment in grid coordinates covers, in traversal order."""
    g0 = np.asarray(g0, F)
    g1 = np.asarray(g1, F)
    d = (g1 - g0).astype(F)
    fn = F(n)
    if (d == 0).all():
        return [_voxel(g0, n)] if _inside(g0, n) else []
    inv_d = [F(0.0)] * 3
    t0, t1 = F(0.0), F(1.0)
    for a in range(3):
        if d[a] == 0:
            if g0[a] < 0 or g0[a] > fn:
                return []
        else:
            inv_d[a] = F(1.0) / d[a]
            ta = (F(0.0) - g0[a]) * inv_d[a]
            tb = (fn - g0[a]) * inv_d[a]
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
    if t0 > t1:
        return []
    ps = [F(g0[a] + F(d[a] * t0)) for a in range(3)]
    v, stp, t_max = [0, 0, 0], [0, 0, 0], [NO_CROSSING] * 3
    for a in range(3):
        if d[a] > 0:
            v[a], stp[a] = int(math.floor(ps[a])), 1
        elif d[a] < 0:
            v[a], stp[a] = int(math.ceil(ps[a])) - 1, -1
        else:
            v[a] = int(math.floor(ps[a]))
        v[a] = min(max(v[a], 0), n - 1)
    for a in range(3):
        if stp[a]:
            t_max[a] = (F(v[a] + (1 if stp[a] > 0 else 0)) - g0[a]) * inv_d[a]
    out = []
    for _ in range(3 * n + 3):
        out.append(tuple(v))
        tm = min(t_max)
        if not tm < t1:
            break
        outside = False
        for a in range(3):
            if t_max[a] == tm:
                v[a] += stp[a]
                if v[a] < 0 or v[a] >= n:
                    outside = True
                t_max[a] = (F(v[a] + (1 if stp[a] > 0 else 0)) - g0[a]) * inv_d[a]
        if outside:
            break
    return out


def segment_dda_reference(strands: StrandSet, n: int, origin, voxel_size) -> np.ndarray:
    """Per-voxel count of segments passing through it (each segment counts a voxel once)."""
    g = to_grid(strands.points, origin, voxel_size)
    out = np.zeros((n, n, n), np.uint32)
    for i0, i1 in strands.segment_indices():
        for v in set(segment_voxels(g[i0], g[i1], n)):
            out[v] += 1
    return out
