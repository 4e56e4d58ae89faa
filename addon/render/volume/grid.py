"""The voxel grid of the volume path: its placement, and what a voxelization returns.

Layout (shared with gpu_shaders/volume/volume_common.glsl and the CPU code):

* the grid is N x N x N voxels (the same N on every axis) over an axis-aligned box
  ``origin .. origin + N * voxel_size``; ``voxel_size`` may differ per axis (the box is
  the hair's bounding box plus a small padding, not a cube);
* a world point p has grid coordinates ``g = (p - origin) * (1 / voxel_size)`` (float32,
  in that order of operations everywhere) and lies in voxel ``floor(g)``;
* the box is closed: a point on the grid's max face (g == N) belongs to voxel N - 1;
  anything with g < 0 or g > N on any axis is outside and is not counted;
* numpy arrays are indexed ``[x, y, z]`` (GL textures store x fastest; readback transposes).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ...strands import HairError

MIN_RESOLUTION = 32
MAX_RESOLUTION = 512
DEFAULT_RESOLUTION = 256
DEFAULT_PADDING = 0.02      # of the largest bbox side, added on every side
METHODS = ("vertex", "segment")
FILTERS = ("none", "mean", "max")


class VolumeError(HairError):
    """A bad request to the volume passes (resolution, method, filter, inputs)."""


def check_resolution(resolution) -> int:
    try:
        n = int(resolution)
    except (TypeError, ValueError):
        raise VolumeError(f"voxel grid resolution {resolution!r} is not an integer") from None
    if n != resolution or not MIN_RESOLUTION <= n <= MAX_RESOLUTION:
        raise VolumeError(f"voxel grid resolution {resolution!r} is outside "
                          f"{MIN_RESOLUTION}..{MAX_RESOLUTION}")
    return n


def check_strand_stride(stride) -> int:
    """Every stride-th strand is voxelized, counted stride times: an integer >= 1."""
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise VolumeError(f"strand_stride must be an integer >= 1, got {stride!r}")
    return int(stride)


def check_method(method: str) -> str:
    if method not in METHODS:
        raise VolumeError(f"voxelization method {method!r}: use one of {', '.join(METHODS)}")
    return method


def resolve_filter(filter_mode: Optional[str], method: str) -> str:
    """None picks the default: 'max' closes the vertex method's gaps, 'none' for segments."""
    if filter_mode is None:
        return "max" if method == "vertex" else "none"
    if filter_mode not in FILTERS:
        raise VolumeError(f"volume filter {filter_mode!r}: use one of {', '.join(FILTERS)}")
    return filter_mode


def fit_grid(lo, hi, resolution: int, padding: float = DEFAULT_PADDING):
    """(origin, voxel_size) of an N^3 grid around the box lo..hi.

    Each side grows by ``padding`` x the largest side; a flat or empty box still gets a
    thickness of 1/N of the largest side (or 1 mm for a single point) so voxels stay finite.
    """
    n = check_resolution(resolution)
    lo = np.asarray(lo, dtype=np.float64).reshape(3)
    hi = np.asarray(hi, dtype=np.float64).reshape(3)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        raise VolumeError("hair bounds are not finite")
    extent = np.maximum(hi - lo, 0.0)
    largest = float(extent.max())
    if largest <= 0.0:
        largest = 1e-3
    pad = max(float(padding), 0.0) * largest
    size = np.maximum(extent + 2.0 * pad, largest / n)
    center = (lo + hi) / 2.0
    origin = (center - size / 2.0).astype(np.float32)
    voxel_size = (size / n).astype(np.float32)
    return origin, voxel_size


def grid_from_bounds(lo, hi, resolution: int):
    """(origin, voxel_size) of an N^3 grid exactly over lo..hi (no padding)."""
    n = check_resolution(resolution)
    lo = np.asarray(lo, dtype=np.float64).reshape(3)
    hi = np.asarray(hi, dtype=np.float64).reshape(3)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or (hi <= lo).any():
        raise VolumeError(f"grid bounds {lo.tolist()} .. {hi.tolist()} are empty or not finite")
    return lo.astype(np.float32), ((hi - lo) / n).astype(np.float32)


def to_grid(points, origin, voxel_size) -> np.ndarray:
    """float32 grid coordinates, the same operations as the shaders."""
    inv = (np.float32(1.0) / np.asarray(voxel_size, np.float32)).astype(np.float32)
    return ((np.asarray(points, np.float32) - np.asarray(origin, np.float32)) * inv).astype(np.float32)


def texture_to_xyz(raw: bytes, n: int, dtype, components: int = 1) -> np.ndarray:
    """GL 3-D texture bytes (x fastest) -> numpy [x, y, z(, c)]."""
    a = np.frombuffer(raw, dtype=dtype)
    if components == 1:
        return np.ascontiguousarray(a.reshape(n, n, n).transpose(2, 1, 0))
    return np.ascontiguousarray(a.reshape(n, n, n, components).transpose(2, 1, 0, 3))


def xyz_to_texture(array: np.ndarray) -> np.ndarray:
    """numpy [x, y, z(, c)] -> C-contiguous (z, y, x(, c)) for texture uploads."""
    axes = (2, 1, 0) if array.ndim == 3 else (2, 1, 0, 3)
    return np.ascontiguousarray(array.transpose(axes))


@dataclass
class MipLevel:
    level: int        # 1 = blocks of 2^3 voxels, ... ; the last level is 1^3
    size: int         # cells per axis: ceil(N / 2^level)
    offset: int       # first cell in the mip buffer (vec2 min/max per cell)


@dataclass
class VoxelGrid:
    """One voxelization. Readbacks (``density``, ``tangent``, ``filtered``) are lazy and
    cached: a frame that only raymarches never copies the volume back to the CPU.

    GPU handles (None for a CPU-built grid until :meth:`upload`):
      accumulators      SSBO of int32, ``accumulator_stride`` per voxel (x fastest):
                        component 0 the raw strand count (atomicAdd target), then the
                        tensor sums while the Voxelizer has tangents
      tangent_texture   rgba16f N^3: xyz unit principal tangent axis (0 where empty),
                        w = anisotropy lambda_max / trace in [1/3, 1]
      filtered_texture  r16f N^3: the density after the 3^3 filter, sampled by the raymarch
      mip_buffer        SSBO of vec2(min, max) per cell, levels in ``mip_levels``
    """

    resolution: int
    origin: np.ndarray
    voxel_size: np.ndarray
    method: str
    filter: str
    accumulators: object = None
    accumulator_stride: int = 1
    tangent_texture: object = None
    filtered_texture: object = None
    mip_buffer: object = None
    mip_levels: list = field(default_factory=list)
    timings_ms: dict = field(default_factory=dict)   # GPU timer queries, one per pass run
    wall_ms: dict = field(default_factory=dict)      # ctx.finish()-bracketed CPU clock (software GL)
    point_count: int = 0
    segment_count: int = 0            # segments voxelized (of every strand_stride-th strand)
    strand_stride: int = 1            # each voxelized strand counted this many times
    rebuilt: bool = True              # False: the strands had not changed, the last grid stands
    gpu: object = field(default=None, repr=False)  # the GpuContext owning the textures
    owner: object = field(default=None, repr=False)  # what frees them (voxelize()'s Voxelizer)
    _density: Optional[np.ndarray] = field(default=None, repr=False)
    _tangent: Optional[np.ndarray] = field(default=None, repr=False)
    _filtered: Optional[np.ndarray] = field(default=None, repr=False)

    @property
    def shape(self) -> tuple:
        return (self.resolution,) * 3

    @property
    def bounds(self) -> tuple:
        lo = np.asarray(self.origin, np.float64)
        return lo, lo + np.asarray(self.voxel_size, np.float64) * self.resolution

    @property
    def density(self) -> np.ndarray:
        """(N, N, N) uint32 raw counts, [x, y, z]."""
        if self._density is None:
            raw = np.frombuffer(self._read(self.accumulators), np.int32)
            counts = raw.reshape(-1, self.accumulator_stride)[:, 0]
            self._density = texture_to_xyz(counts.tobytes(), self.resolution, np.int32).astype(np.uint32)
        return self._density

    @property
    def tangent(self) -> np.ndarray:
        """(N, N, N, 3) float32, unit where density > 0, else zero. Sign is arbitrary
        (an axis, not a direction: Kajiya-Kay does not depend on it)."""
        if self._tangent is None:
            raw = texture_to_xyz(self._read(self.tangent_texture), self.resolution, np.float16, 4)
            t = raw[..., :3].astype(np.float32)
            length = np.linalg.norm(t, axis=-1, keepdims=True)
            self._tangent = np.where(length > 0.5, t / np.maximum(length, 1e-12), 0.0).astype(np.float32)
        return self._tangent

    @property
    def filtered(self) -> np.ndarray:
        """(N, N, N) float32 density after the 3^3 filter (what the raymarch samples)."""
        if self._filtered is None:
            self._filtered = texture_to_xyz(self._read(self.filtered_texture), self.resolution,
                                            np.float16).astype(np.float32)
        return self._filtered

    def _read(self, resource) -> bytes:
        """Read back a texture or buffer with the owning context current (another GL user may
        have taken over)."""
        if self.gpu is not None:
            self.gpu.make_current()
        return resource.read()

    def release(self):
        """Free the GPU resources of a grid that owns them (from ``voxelize()``)."""
        if self.owner is not None:
            self.owner.release()
            self.owner = None

    def invalidate(self):
        """Forget cached readbacks (the textures were rewritten)."""
        self._density = self._tangent = self._filtered = None

    def world_to_grid(self, points) -> np.ndarray:
        return to_grid(points, self.origin, self.voxel_size)
