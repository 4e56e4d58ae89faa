"""Opaque strands: strand expansion + Kajiya-Kay + ADSM, depth-tested, no lists, no blending;
with shadows read through PCF, a depth pre-pass first so that each pixel is shaded once.
Used when the hair is fully opaque and coverage AA is off (and as the GL 3.3 fallback). Each
raster object draws from its own buffers; with its AO grid an HP_AO variant also writes the
AO AOV (FrameTargets.ao)."""
from __future__ import annotations

import moderngl

from ..settings import Settings
from ..slicing import draw_segments
from .base import ProgramVariants, RenderPass
from .strand_shading import EXPANSION_VERTEX, bind_strand_program, drawn_pieces, scene_defines, strand_uniforms


class OpaqueStrandPass(RenderPass):
    name = "opaque_strands"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "raster/strand_opaque.frag")
        self.programs.get(HP_PCF_RADIUS=Settings.pcf_radius)     # built now: the default kernel
        self.depth_programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "raster/strand_depth.frag")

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
        values = strand_uniforms(frame, aa=None)
        prepass = frame.shadow is not None and frame.plan.settings.pcf_radius > 0
        frame.stats["opaque_depth_prepass"] = prepass
        if prepass:
            self._draw_depth(frame, fbo, strand_uniforms(frame, aa=None, shaded=False))
            ctx.depth_func = "<="
        for hair in frame.plan.raster:
            program, vao = self.programs.for_object(hair, HP_PCF_RADIUS=frame.plan.settings.pcf_radius,
                                                    **scene_defines(frame))
            bind_strand_program(frame, hair, program, values)
            draw_segments(frame, vao, moderngl.TRIANGLES, 6, drawn_pieces(hair))

    def _draw_depth(self, frame, fbo, values) -> None:
        """The nearest strand's depth per pixel, colour writes off: with a PCF shadow lookup per
        fragment the shaded draw costs more than a second rasterization (measured on llvmpipe,
        20k strands filling 1280x720: 1104 -> 813 ms at PCF radius 2; 614 -> 639 ms at radius
        0, hence only then)."""
        mask = fbo.color_mask
        fbo.color_mask = tuple((False,) * 4 for _ in mask)
        for hair in frame.plan.raster:
            program, vao = self.depth_programs.for_object(hair, **scene_defines(frame, shaded=False))
            bind_strand_program(frame, hair, program, values, shaded=False)
            draw_segments(frame, vao, moderngl.TRIANGLES, 6, drawn_pieces(hair))
        fbo.color_mask = mask

    def release(self):
        self.programs.release()
        self.depth_programs.release()
