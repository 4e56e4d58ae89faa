"""Opaque strands: strand expansion + Kajiya-Kay + ADSM, depth-tested, no lists, no blending.
Used when the hair is fully opaque and coverage AA is off (and as the GL 3.3 fallback).
When the ambient occlusion pass ran, an HP_AO variant also writes the AO AOV (FrameTargets.ao)."""
from __future__ import annotations

import moderngl

from .ambient_occlusion import bind_ambient_occlusion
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
        self._ao_program = self._ao_vao = None

    def _ao_variant(self):
        if self._ao_program is None:
            self._ao_program = self.gpu.program(EXPANSION_VERTEX, "raster/strand_opaque.frag", self.tier,
                                                {"HP_MAX_LIGHTS": MAX_LIGHTS, "HP_AO": 1})
            self._ao_vao = self.gpu.ctx.vertex_array(self._ao_program, [])
        return self._ao_program, self._ao_vao

    def run(self, frame: FrameState) -> None:
        ctx = self.gpu.ctx
        targets = frame.targets
        if frame.ambient_occlusion is not None:
            program, vao = self._ao_variant()
            fbo = targets.ao_framebuffer(depth=True)
        else:
            program, vao, fbo = self.program, self.vao, targets.fbo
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
        self.vao.release()
        if self._ao_vao is not None:
            self._ao_vao.release()
