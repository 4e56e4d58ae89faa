"""Strand hair renderer (moderngl, no bpy).

``Renderer(ctx).render(objects, view, lights, settings, target=None, read=())`` draws a frame
and keeps the GPU state for the next; ``render_frame(...)`` is the one-shot convenience.
"""
from .techniques import builtin  # noqa: F401 (registers the shipped OIT techniques before any Settings)
from ..gpu.gl_context import (TIER_33, TIER_43, GpuContext, Tier, as_gpu_context, attach_current_context,
                              create_headless_context)
from .frame_graph import DEFAULT_PASSES, Frame, FramePlan, PassSpec
from .lights import Light, LightCamera, light_camera
from .object_look import ObjectLook
from .renderer import HairObject, Renderer, render_frame
from .settings import Settings
from .strand_buffers import StrandBuffers
from .targets import HostTarget
from .view import View

__all__ = ["Renderer", "HairObject", "HostTarget", "render_frame", "Frame", "FramePlan", "PassSpec",
           "DEFAULT_PASSES", "View", "Light", "LightCamera", "light_camera", "ObjectLook", "Settings", "GpuContext",
           "Tier", "TIER_33", "TIER_43", "create_headless_context", "attach_current_context",
           "as_gpu_context", "StrandBuffers"]
