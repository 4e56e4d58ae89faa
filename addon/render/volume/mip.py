"""Min/max mip chain of the filtered density (empty-space skipping for the raymarch).

Level k (1..L) has ceil(N / 2^k) cells per axis, down to 1^3; each cell holds vec2(min, max)
of the filtered density over its block plus a one-voxel apron (see minmax_mip.comp), so a
block whose max is below the iso threshold holds no trilinear sample that reaches it. All
levels live in one SSBO (binding 8), packed level after level, x fastest.
"""
from __future__ import annotations

import numpy as np

from ...gpu.dispatch import grid_groups
from ...gpu.gl_context import TIER_43, as_gpu_context
from ...gpu.uniforms import set_uniforms
from ..shader_interface import GROUP, IMAGE, SSBO, render_defines
from .grid import MipLevel

MIP_BINDING = SSBO["VOLUME_MIP"]
FILTERED_IMAGE_BINDING = IMAGE["VOLUME_FILTERED"]


def mip_layout(n: int) -> list:
    levels = []
    offset = 0
    k = 1
    while True:
        size = -(-n // (1 << k))
        levels.append(MipLevel(k, size, offset))
        offset += size ** 3
        if size == 1:
            return levels
        k += 1


class MinMaxMip:
    """Owns the mip SSBO for one resolution; ``run`` rebuilds it from a filtered texture."""

    def __init__(self, gpu):
        self.gpu = as_gpu_context(gpu)
        self.buffer = None
        self.resolution = 0
        self.levels: list = []

    def ensure(self, n: int):
        if self.buffer is not None and self.resolution == n:
            return
        self.release()
        self.levels = mip_layout(n)
        cells = self.levels[-1].offset + 1
        self.buffer = self.gpu.ctx.buffer(reserve=cells * 8)
        self.resolution = n

    def run(self, filtered_texture, n: int, timed=None):
        """Rebuild the chain; ``timed(name, work)`` (optional) times each level's dispatch."""
        self.ensure(n)
        ctx = self.gpu.ctx
        prog = self.gpu.programs.compute("volume/minmax_mip.comp", TIER_43, render_defines())
        filtered_texture.bind_to_image(FILTERED_IMAGE_BINDING, read=True, write=False)
        self.buffer.bind_to_storage_buffer(MIP_BINDING)
        prev = None
        for level in self.levels:
            set_uniforms(prog, {
                "hp_grid_n": n, "hp_mip_level": level.level,
                "hp_mip_dst_offset": level.offset, "hp_mip_dst_size": level.size,
                "hp_mip_src_offset": prev.offset if prev else 0,
                "hp_mip_src_size": prev.size if prev else n})
            groups = grid_groups((level.size,) * 3, GROUP["MIP"])
            if timed is not None:
                timed("mip", lambda: prog.run(*groups))
            else:
                prog.run(*groups)
            ctx.memory_barrier()
            prev = level
        return self.buffer

    def read_level(self, k: int) -> np.ndarray:
        """(s, s, s, 2) float32 [x, y, z, (min, max)] of level k (for tests)."""
        level = self.levels[k - 1]
        raw = np.frombuffer(self.buffer.read(size=level.size ** 3 * 8, offset=level.offset * 8), np.float32)
        return np.ascontiguousarray(raw.reshape(level.size, level.size, level.size, 2).transpose(2, 1, 0, 3))

    def release(self):
        if self.buffer is not None:
            self.buffer.release()
        self.buffer = None
        self.resolution = 0
        self.levels = []


def mip_cpu(filtered: np.ndarray) -> list:
    """The same chain on the CPU from an [x, y, z] float array: list of (s, s, s, 2)."""
    n = filtered.shape[0]
    levels = mip_layout(n)
    out = []
    # Level 1: apron [2b-1, 2b+2] -> 3-voxel max/min over pairs, built from a padded array.
    pad_lo = np.pad(filtered, 1, mode="constant", constant_values=np.inf)
    pad_hi = np.pad(filtered, 1, mode="constant", constant_values=-np.inf)
    s1 = levels[0].size
    size_padded = 2 * s1 + 2
    lo = np.full((size_padded,) * 3, np.inf, np.float32)
    hi = np.full((size_padded,) * 3, -np.inf, np.float32)
    lo[:n + 2, :n + 2, :n + 2] = pad_lo
    hi[:n + 2, :n + 2, :n + 2] = pad_hi

    def reduce4(a, fn):
        # cell b covers padded indices [2b, 2b + 3] (voxels 2b-1 .. 2b+2)
        r = a
        for axis in range(3):
            idx = np.arange(s1) * 2
            r = fn.reduce(np.stack([np.take(r, idx + j, axis=axis) for j in range(4)]), axis=0)
        return r

    cur = np.stack([reduce4(lo, np.minimum), reduce4(hi, np.maximum)], axis=-1).astype(np.float32)
    cur[..., 0] = np.where(np.isinf(cur[..., 0]), 3.0e38, cur[..., 0])
    out.append(cur)
    for level in levels[1:]:
        s = level.size
        prev = cur
        ps = prev.shape[0]
        lo = np.full((2 * s,) * 3, np.inf, np.float32)
        hi = np.full((2 * s,) * 3, -np.inf, np.float32)
        lo[:ps, :ps, :ps] = prev[..., 0]
        hi[:ps, :ps, :ps] = prev[..., 1]
        lo = lo.reshape(s, 2, s, 2, s, 2).min(axis=(1, 3, 5))
        hi = hi.reshape(s, 2, s, 2, s, 2).max(axis=(1, 3, 5))
        cur = np.stack([lo, hi], axis=-1).astype(np.float32)
        out.append(cur)
    return out
