"""Render passes: each owns its programs and buffers and has one run(frame, obj)."""
from .ambient_occlusion import AmbientOcclusionGrid, AmbientOcclusionPass
from .base import RenderPass
from .fragment_lists import FragmentListBuildPass, FragmentListResolvePass
from .light_depth import LightDepthPass, ShadowAtlas
from .lod_composite import LodCompositePass
from .opaque_strands import OpaqueStrandPass
from .shortcut import ShortCutAccumulationPass, ShortCutNearestDepthsPass, ShortCutResolvePass
from .volume_raymarch import RaymarchPass
from .voxelize import VoxelizePass

__all__ = ["RenderPass", "LightDepthPass", "ShadowAtlas", "OpaqueStrandPass", "FragmentListBuildPass",
           "FragmentListResolvePass", "AmbientOcclusionPass", "AmbientOcclusionGrid", "VoxelizePass",
           "RaymarchPass", "LodCompositePass", "ShortCutNearestDepthsPass", "ShortCutAccumulationPass",
           "ShortCutResolvePass"]
