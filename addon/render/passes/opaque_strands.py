"""Opaque strands: strand expansion + Kajiya-Kay + ADSM, depth-tested, no lists, no blending.
Used when the hair is fully opaque and coverage AA is off (and as the GL 3.3 fallback)."""
from __future__ import annotations

import moderngl

from .base import FrameState, RenderPass
from .strand_shading import EXPANSION_VERTEX, bind_strand_program
from ..settings import MAX_LIGHTS


class OpaqueStrandPass(RenderPass):
    name = "opaque_strands"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.program = gpu.program(EXPANSION_VERTEX, "raster/strand_opaque.frag", tier,
                                   {"HP_MAX_LIGHTS": MAX_LIGHTS})
        self.vao = gpu.ctx.vertex_array(self.program, [])

    def run(self, frame: FrameState) -> None:
        ctx = self.gpu.ctx
        targets = frame.targets
        targets.fbo.use()
        targets.fbo.viewport = (0, 0, *targets.size)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        bind_strand_program(frame, self.program, aa=False)
        self.vao.render(moderngl.TRIANGLES, vertices=6 * frame.buffers.segment_count)
        ctx.disable(moderngl.DEPTH_TEST)

    def release(self):
        self.vao.release()
