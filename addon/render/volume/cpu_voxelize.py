"""CPU voxelization for the GL 3.3 tier (DESIGN.md: "volume built on the CPU with numpy and
uploaded"): vectorized numpy, no per-point Python loops.

* vertex: exact, the same binning as voxelize_vertex.comp (float32 grid coordinates);
* segment: APPROXIMATE. Each segment is sampled at sub-voxel steps (``SEGMENT_SAMPLES_PER_VOXEL``
  samples per voxel of length, both endpoints included) and each voxel a segment's samples fall
  in is counted once for that segment. A segment that only clips a voxel corner between two
  samples can miss it; the exact DDA (cpu_reference.py) is kept as a test reference only.
* tangents: the structure tensor sum(t t^T) in float64 (no fixed point), principal eigenvector
  by numpy.linalg.eigh, the same sign rule as the GPU (largest |component| positive).
"""
from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

from ...gpu.gl_context import as_gpu_context
from ...strands import StrandSet
from .grid import (DEFAULT_PADDING, DEFAULT_RESOLUTION, VoxelGrid, check_method, check_resolution,
                   check_strand_stride, fit_grid, grid_from_bounds, resolve_filter, to_grid,
                   xyz_to_texture)
from .mip import mip_cpu, mip_layout

SEGMENT_SAMPLES_PER_VOXEL = 4


def _inside_voxels(g: np.ndarray, n: int):
    inside = np.all((g >= 0.0) & (g <= np.float32(n)), axis=1)
    v = np.clip(np.floor(g[inside]).astype(np.int64), 0, n - 1)
    return inside, (v[:, 0] * n + v[:, 1]) * n + v[:, 2]


def _segment_samples(g: np.ndarray, seg: np.ndarray, n: int):
    """(segment id, flat voxel) pairs, unique per segment, for the sampled segments."""
    g0 = g[seg[:, 0]].astype(np.float64)
    g1 = g[seg[:, 1]].astype(np.float64)
    length = np.linalg.norm(g1 - g0, axis=1)
    count = np.minimum(np.ceil(length * SEGMENT_SAMPLES_PER_VOXEL).astype(np.int64), 4 * n) + 1
    ids = np.repeat(np.arange(len(seg)), count)
    starts = np.cumsum(count) - count
    j = np.arange(int(count.sum())) - np.repeat(starts, count)
    frac = j / np.maximum(np.repeat(count, count) - 1, 1)
    p = (g0[ids] + (g1 - g0)[ids] * frac[:, None]).astype(np.float32)
    inside, flat = _inside_voxels(p, n)
    key = np.unique(ids[inside] * (n ** 3) + flat)
    return key // (n ** 3), key % (n ** 3)


def _principal_axes(tensor: np.ndarray) -> tuple:
    """tensor (K, 3, 3) -> unit axes (K, 3) with the GPU sign rule, anisotropy (K,)."""
    w, vecs = np.linalg.eigh(tensor)
    axis = vecs[:, :, -1]
    trace = np.maximum(np.trace(tensor, axis1=1, axis2=2), 1e-30)
    big = axis[np.arange(len(axis)), np.argmax(np.abs(axis), axis=1)]
    axis = axis * np.where(big < 0.0, -1.0, 1.0)[:, None]
    return axis, np.clip(w[:, -1] / trace, 0.0, 1.0)


def filter_cpu(density: np.ndarray, mode: str) -> np.ndarray:
    """3^3 mean or max of an [x, y, z] array (outside = 0), float32."""
    d = density.astype(np.float32)
    if mode == "none":
        return d
    n = d.shape[0]
    p = np.pad(d, 1)
    out = np.zeros_like(d)
    for x in range(3):
        for y in range(3):
            for z in range(3):
                view = p[x:x + n, y:y + n, z:z + n]
                if mode == "mean":
                    out += view
                else:
                    np.maximum(out, view, out=out)
    return out / 27.0 if mode == "mean" else out


def voxelize_cpu(strands: StrandSet, resolution: int = DEFAULT_RESOLUTION, method: str = "vertex",
                 filter: Optional[str] = None, bounds=None, padding: float = DEFAULT_PADDING,
                 tangents: bool = True, strand_stride: int = 1) -> VoxelGrid:
    """The GL 3.3 fallback: same grid placement and outputs as Voxelizer.run (strand_stride
    included: strands 0, k, 2k, ... each counted k times), no textures (call
    :func:`upload_grid` to raymarch it)."""
    n = check_resolution(resolution)
    method = check_method(method)
    filter_mode = resolve_filter(filter, method)
    strand_stride = check_strand_stride(strand_stride)
    if bounds is not None:
        origin, voxel = grid_from_bounds(bounds[0], bounds[1], n)
    else:
        origin, voxel = fit_grid(*strands.bbox(), n, padding)
    point_count = strands.point_count
    if strand_stride > 1:
        strands = strands.select(np.arange(0, strands.strand_count, strand_stride))
    g = to_grid(strands.points, origin, voxel)
    cells = n ** 3
    if method == "vertex":
        inside, flat = _inside_voxels(g, n)
        t = strands.tangents_or_computed()[inside].astype(np.float64) if strands.point_count else \
            np.zeros((0, 3))
    else:
        seg = strands.segment_indices().astype(np.int64)
        ids, flat = _segment_samples(g, seg, n)
        p = strands.points.astype(np.float64)
        d = p[seg[:, 1]] - p[seg[:, 0]]
        length = np.linalg.norm(d, axis=1, keepdims=True)
        fallback = strands.tangents_or_computed()[seg[:, 0]].astype(np.float64) if len(seg) else d
        t = np.where(length > 1e-30, d / np.maximum(length, 1e-30), fallback)[ids]
    density = (np.bincount(flat, minlength=cells) * strand_stride).astype(np.uint32).reshape(n, n, n)
    tangent = np.zeros((n, n, n, 3), np.float32)
    if tangents and len(flat):
        norm = np.linalg.norm(t, axis=1, keepdims=True)
        t = np.where(norm > 1e-30, t / np.maximum(norm, 1e-30), [0.0, 0.0, 1.0])
        occupied = np.flatnonzero(density.ravel())
        tensor = np.zeros((len(occupied), 3, 3))
        where = np.searchsorted(occupied, flat)
        for i in range(3):
            for j in range(i, 3):
                comp = np.bincount(where, weights=t[:, i] * t[:, j], minlength=len(occupied))
                tensor[:, i, j] = tensor[:, j, i] = comp
        axis, _ = _principal_axes(tensor)
        tangent.reshape(-1, 3)[occupied] = axis
    grid = VoxelGrid(resolution=n, origin=origin, voxel_size=voxel, method=method,
                     filter=filter_mode, point_count=point_count,
                     segment_count=strands.segment_count, strand_stride=int(strand_stride))
    grid._density = density
    grid._tangent = tangent
    grid._filtered = filter_cpu(density, filter_mode)
    return grid


def upload_grid(ctx, grid: VoxelGrid, mip: bool = True) -> VoxelGrid:
    """Create the textures (and, on 4.3 contexts, the mip SSBO) the raymarch reads, from a
    CPU-built grid. The grid owns them: ``release_grid`` frees them."""
    gpu = as_gpu_context(ctx)
    c = gpu.ctx
    n = grid.resolution
    shape = (n, n, n)
    filtered = c.texture3d(shape, 1, xyz_to_texture(np.minimum(grid.filtered, 65000.0)
                                                    .astype(np.float16)).tobytes(), dtype="f2")
    filtered.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tan = np.zeros((n, n, n, 4), np.float16)
    tan[..., :3] = grid.tangent
    tan[..., 3] = np.where(grid.density > 0, 1.0, 0.0)
    tangent = c.texture3d(shape, 4, xyz_to_texture(tan).tobytes(), dtype="f2")
    tangent.filter = (moderngl.NEAREST, moderngl.NEAREST)
    for tex in (filtered, tangent):
        tex.repeat_x = tex.repeat_y = tex.repeat_z = False
    grid.filtered_texture = filtered
    grid.tangent_texture = tangent
    if mip and gpu.tier.storage_buffers:
        chain = mip_cpu(grid.filtered)
        data = b"".join(np.ascontiguousarray(level.transpose(2, 1, 0, 3)).astype(np.float32).tobytes()
                        for level in chain)
        grid.mip_buffer = c.buffer(data)
        grid.mip_levels = mip_layout(n)
    return grid


def release_grid(grid: VoxelGrid):
    """Free the textures upload_grid made (not for grids a Voxelizer owns)."""
    for name in ("filtered_texture", "tangent_texture", "mip_buffer"):
        res = getattr(grid, name)
        if res is not None:
            res.release()
            setattr(grid, name, None)
    grid.mip_levels = []
