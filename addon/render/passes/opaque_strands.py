"""Opaque strands: strand expansion + Kajiya-Kay + ADSM, depth-tested, no lists, no blending.
Used when the hair is fully opaque and coverage AA is off (and as the GL 3.3 fallback).
When the ambient occlusion pass ran, an HP_AO variant also writes the AO AOV (FrameTargets.ao)."""
from __future__ import annotations

import moderngl

from .ambient_occlusion import bind_ambient_occlusion
from .base import FrameState, ProgramVariants, RenderPass
from .strand_shading import EXPANSION_VERTEX, bind_strand_program
from ..settings import MAX_LIGHTS


class OpaqueStrandPass(RenderPass):
    name = "opaque_strands"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "raster/strand_opaque.frag",
                                        {"HP_MAX_LIGHTS": MAX_LIGHTS})
        self.programs.get()

    def run(self, frame: FrameState) -> None:
        ctx = self.gpu.ctx
        targets = frame.targets
        program, vao = self.programs.for_frame(frame)
        fbo = targets.ao_framebuffer(depth=True) if frame.ambient_occlusion is not None else targets.fbo
        fbo.use()
        fbo.viewport = (0, 0, *targets.size)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        bind_strand_program(frame, program, aa=False)
        if frame.ambient_occlusion is not None:
            bind_ambient_occlusion(frame, program)
        vao.render(moderngl.TRIANGLES, vertices=6 * frame.buffers.segment_count)
        ctx.disable(moderngl.DEPTH_TEST)

    def release(self):
        self.programs.release()
