"""Opaque strands: strand expansion + Kajiya-Kay + ADSM, depth-tested, no lists, no blending.
Used when the hair is fully opaque and coverage AA is off (and as the GL 3.3 fallback). Each
raster object draws from its own buffers; with its AO grid an HP_AO variant also writes the
AO AOV (FrameTargets.ao)."""
from __future__ import annotations

import moderngl

from .base import ProgramVariants, RenderPass
from .strand_shading import EXPANSION_VERTEX, bind_strand_program, strand_uniforms


class OpaqueStrandPass(RenderPass):
    name = "opaque_strands"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "raster/strand_opaque.frag")
        self.programs.get()

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        targets = frame.raster_layer
        with_ao = any(o.ambient_occlusion is not None for o in frame.plan.raster)
        fbo = targets.ao_framebuffer(depth=True) if with_ao else targets.fbo
        fbo.use()
        fbo.viewport = (0, 0, *targets.size)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        values = strand_uniforms(frame, aa=False)
        for hair in frame.plan.raster:
            program, vao = self.programs.for_object(hair, HP_PCF_RADIUS=frame.plan.settings.pcf_radius)
            bind_strand_program(frame, hair, program, values)
            vao.render(moderngl.TRIANGLES, vertices=6 * hair.state.buffers.segment_count)

    def release(self):
        self.programs.release()
