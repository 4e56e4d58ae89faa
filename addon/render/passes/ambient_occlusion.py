"""Local ambient occlusion for the raster path: voxelize each raster object's strands into a
small density grid (vertex method, 3^3 mean filter), kept on the object while its hair and
the AO knobs stay; the strand programs (opaque, fragment lists) then sample it with the
volume engineer's ``volume/ambient_occlusion.glsl`` (Hernell et al. 2010 as in vkhr) and
multiply the ambient and diffuse terms by it.

Tier 4.3: the object's GPU Voxelizer. Tier 3.3 (no compute): numpy and an upload
(DESIGN.md: "volume built on the CPU with numpy and uploaded").

Units: the grid holds strand points per voxel (after the mean filter); volume/coverage.py turns
one count into strand layers (optical depth) across a voxel. The shader gets
``Settings.ao_strength`` times that factor, so AO = exp(-ao_strength * mean strand layers per
voxel in the tap shell): the same look whatever the resolution or point spacing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..shader_interface import TEXTURE
from ..volume.coverage import layers_per_count
from .base import RenderPass, set_uniforms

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


def bind_ambient_occlusion(ao: AmbientOcclusionGrid, program, unit: int = TEXTURE["AO_DENSITY"]):
    """Texture and uniforms of raster/strand_ao.glsl (programs built with HP_AO)."""
    ao.texture.use(unit)
    set_uniforms(program, {"hp_ao_density": unit, "hp_ao_grid_origin": ao.origin,
                           "hp_ao_grid_inv_voxel": ao.inv_voxel, "hp_ao_grid_n": float(ao.resolution),
                           "hp_ao_radius": ao.radius_voxels, "hp_ao_strength": ao.strength})


def _key(frame, obj) -> tuple:
    s = frame.plan.settings
    token = obj.token
    return None if token is None else (token, frame.plan.tier.name, s.ao_resolution, s.ao_strength,
                                       s.ao_radius_voxels, obj.look.strand_diameter)


class AmbientOcclusionPass(RenderPass):
    name = "ambient_occlusion"

    def kept(self, frame, obj=None):
        state = obj.state
        if state.ao_grid is None or not state.ao.kept(_key(frame, obj)):
            return None
        obj.ambient_occlusion = state.ao_grid
        frame.stats["ambient_occlusion"] = state.ao_stats
        return f"left out for {obj.name}: its hair did not change, the {state.ao_grid.resolution}\u00b3 AO grid holds"

    def run(self, frame, obj=None) -> None:
        plan, state = frame.plan, obj.state
        s = plan.settings
        n = s.ao_resolution
        on_gpu = plan.tier.compute
        grid = state.ao.build(obj.strands, _key(frame, obj), on_gpu, n, AO_METHOD, AO_FILTER, mip=False,
                              bbox=obj.bbox, buffers=state.buffers if on_gpu else None)
        frame.uploaded_bytes += state.ao.uploaded_bytes
        scale = layers_per_count(obj.strands, grid.voxel_size, obj.look.strand_diameter, AO_METHOD)
        inv = tuple(float(np.float32(1.0) / np.float32(v)) for v in grid.voxel_size)
        source = "gpu" if on_gpu else "cpu"
        state.ao_grid = obj.ambient_occlusion = AmbientOcclusionGrid(
            texture=grid.filtered_texture, resolution=n, origin=tuple(map(float, grid.origin)),
            inv_voxel=inv, strength=float(s.ao_strength * scale), radius_voxels=float(s.ao_radius_voxels),
            source=source, grid=grid)
        state.ao_stats = frame.stats["ambient_occlusion"] = {
            "resolution": n, "method": AO_METHOD, "filter": AO_FILTER, "voxelized_on": source,
            "layers_per_count": float(scale), "strength": float(s.ao_strength),
            "radius_voxels": float(s.ao_radius_voxels)}
