"""Render passes: each owns its programs and buffers and has one run(frame)."""
from .ambient_occlusion import AmbientOcclusionGrid, AmbientOcclusionPass
from .base import FrameState, RenderPass
from .fragment_lists import FragmentListBuildPass, FragmentListResolvePass
from .light_depth import LightDepthPass, ShadowAtlas
from .opaque_strands import OpaqueStrandPass

__all__ = ["FrameState", "RenderPass", "LightDepthPass", "ShadowAtlas", "OpaqueStrandPass",
           "FragmentListBuildPass", "FragmentListResolvePass", "AmbientOcclusionPass",
           "AmbientOcclusionGrid"]
