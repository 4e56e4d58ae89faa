"""Close-up strand hair renderer (moderngl, no bpy).

``render_frame(strands, view, lights, settings, ctx=None) -> Frame`` is the entry point.
"""
from .frame_graph import (DEFAULT_PASSES, Frame, FrameGraph, FramePlan, PassSpec, frame_graph_for,
                          register_pass, render_frame)
from .gl_context import (TIER_33, TIER_43, GpuContext, Tier, as_gpu_context, attach_current_context,
                         create_headless_context)
from .lights import Light, LightCamera, light_camera
from .settings import Settings
from .strand_buffers import StrandBuffers
from .view import View

__all__ = ["render_frame", "Frame", "FrameGraph", "FramePlan", "PassSpec", "DEFAULT_PASSES",
           "register_pass", "frame_graph_for", "View", "Light", "LightCamera", "light_camera",
           "Settings", "GpuContext", "Tier", "TIER_33", "TIER_43", "create_headless_context",
           "attach_current_context", "as_gpu_context", "StrandBuffers"]
