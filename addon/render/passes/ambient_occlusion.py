"""Local ambient occlusion for the raster path: voxelize the frame's strands into a small
density grid (vertex method, 3^3 mean filter) and leave it on ``FrameState.ambient_occlusion``;
the strand programs (opaque, fragment lists) then sample it with the volume engineer's
``volume/ambient_occlusion.glsl`` (Hernell et al. 2010 as in vkhr) and multiply the ambient and
diffuse terms by it.

Tier 4.3: the GPU :class:`~..volume.voxelize.Voxelizer`, fed from the StrandBuffers SSBOs the
raster passes already use (no second upload). Tier 3.3 (no compute): ``voxelize_cpu`` with numpy
and ``upload_grid`` (DESIGN.md: "volume built on the CPU with numpy and uploaded").

Units: the grid holds strand points per voxel (after the mean filter); volume/coverage.py turns
one count into strand layers (optical depth) across a voxel. The shader gets
``Settings.ao_strength`` times that factor, so AO = exp(-ao_strength * mean strand layers per
voxel in the tap shell): the same look whatever the resolution or point spacing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..volume.coverage import layers_per_count
from ..volume.cpu_voxelize import release_grid, upload_grid, voxelize_cpu
from .base import FrameState, RenderPass, set_uniforms

AO_TEXTURE_UNIT = 5     # StrandBuffers (3.3) use 8..11, the shadow atlas 4
AO_FILTER = "mean"
AO_METHOD = "vertex"


@dataclass
class AmbientOcclusionGrid:
    """What the strand programs sample: a sampler3D of filtered density (counts per voxel,
    normalized coordinates, linear filtering) and the grid placement."""

    texture: object          # r16f N^3, the grid's filtered_texture
    resolution: int
    origin: tuple            # world position of the grid's corner
    inv_voxel: tuple         # 1 / voxel size per axis
    strength: float          # Settings.ao_strength x strand layers per count
    radius_voxels: float
    source: str              # "gpu" | "cpu"
    grid: object = None      # the VoxelGrid (density / filtered readbacks for tests and tools)


def bind_ambient_occlusion(frame: FrameState, program, unit: int = AO_TEXTURE_UNIT):
    """Texture and uniforms of raster/strand_ao.glsl (programs built with HP_AO)."""
    ao = frame.ambient_occlusion
    ao.texture.use(unit)
    set_uniforms(program, {"hp_ao_density": unit, "hp_ao_grid_origin": ao.origin,
                           "hp_ao_grid_inv_voxel": ao.inv_voxel, "hp_ao_grid_n": float(ao.resolution),
                           "hp_ao_radius": ao.radius_voxels, "hp_ao_strength": ao.strength})


class AmbientOcclusionPass(RenderPass):
    name = "ambient_occlusion"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.voxelizer = None
        self._cpu_grid = None
        if tier.compute and gpu.tier.compute:
            from ..volume.voxelize import Voxelizer
            # No timer queries of its own: the frame graph already times this pass, and
            # GL_TIME_ELAPSED queries do not nest.
            self.voxelizer = Voxelizer(gpu, tangents=False, timing=False, wall_clock=False)

    def run(self, frame: FrameState) -> None:
        plan = frame.plan
        s = plan.settings
        n = s.ao_resolution
        if self.voxelizer is not None:
            buffers = frame.buffers if (frame.buffers is not None and frame.buffers.tier.storage_buffers) else None
            grid = self.voxelizer.run(plan.strands, resolution=n, method=AO_METHOD, filter=AO_FILTER,
                                      buffers=buffers, mip=False)
            source = "gpu"
        else:
            grid = voxelize_cpu(plan.strands, resolution=n, method=AO_METHOD, filter=AO_FILTER,
                                tangents=False)
            if self._cpu_grid is not None:
                release_grid(self._cpu_grid)
            grid = upload_grid(self.gpu, grid, mip=False)
            self._cpu_grid = grid
            source = "cpu"
        scale = layers_per_count(plan.strands, grid.voxel_size, s.default_thickness, AO_METHOD)
        inv = tuple(float(np.float32(1.0) / np.float32(v)) for v in grid.voxel_size)
        frame.ambient_occlusion = AmbientOcclusionGrid(
            texture=grid.filtered_texture, resolution=n, origin=tuple(map(float, grid.origin)),
            inv_voxel=inv, strength=float(s.ao_strength * scale), radius_voxels=float(s.ao_radius_voxels),
            source=source, grid=grid)
        frame.stats["ambient_occlusion"] = {
            "resolution": n, "method": AO_METHOD, "filter": AO_FILTER, "voxelized_on": source,
            "layers_per_count": float(scale), "strength": float(s.ao_strength),
            "radius_voxels": float(s.ao_radius_voxels)}

    def release(self):
        if self.voxelizer is not None:
            self.voxelizer.release()
            self.voxelizer = None
        if self._cpu_grid is not None:
            release_grid(self._cpu_grid)
            self._cpu_grid = None
