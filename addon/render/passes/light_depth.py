"""ADSM light-space depth maps: for each shadowed light, the linear depth of the strand
nearest to the light, in one tile of a shared atlas (tiles side by side)."""
from __future__ import annotations

from dataclasses import dataclass

import moderngl

from ..lights import light_camera
from .base import FrameState, RenderPass, mat4_bytes, set_uniforms


@dataclass
class ShadowAtlas:
    texture: object          # R32F, linear light depth, 1e10 where no hair
    tile_texels: int
    cameras: dict            # light index -> LightCamera
    tiles: dict              # light index -> (u offset, v offset, u size, v size)


class LightDepthPass(RenderPass):
    name = "light_depth_maps"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.program = gpu.program("shadow/light_depth.vert", "shadow/light_depth.frag", tier)
        self.vao = gpu.ctx.vertex_array(self.program, [])
        self._atlas_key = None
        self.texture = self.depth = self.fbo = None

    def _atlas(self, size: int, tiles: int):
        key = (size, tiles)
        if key != self._atlas_key:
            self.release_targets()
            ctx = self.gpu.ctx
            self.texture = ctx.texture((size * tiles, size), 1, dtype="f4")
            self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.texture.repeat_x = self.texture.repeat_y = False
            self.depth = ctx.depth_renderbuffer((size * tiles, size))
            self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
            self._atlas_key = key
        return self.fbo

    def run(self, frame: FrameState) -> None:
        plan = frame.plan
        size = plan.settings.shadow_map_size
        max_width = self.gpu.max_texture_size
        size = min(size, max_width // max(len(plan.shadow_lights), 1))
        fbo = self._atlas(size, len(plan.shadow_lights))
        ctx = self.gpu.ctx
        fbo.use()
        fbo.viewport = (0, 0, size * len(plan.shadow_lights), size)
        fbo.clear(1e10, 1e10, 1e10, 1e10, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        frame.buffers.bind(self.program)
        lo, hi = plan.bbox
        cameras, tiles = {}, {}
        n = len(plan.shadow_lights)
        for tile, index in enumerate(plan.shadow_lights):
            cam = light_camera(plan.shaded_lights[index], lo, hi)
            fbo.viewport = (tile * size, 0, size, size)
            set_uniforms(self.program, {"hp_light_view_projection": mat4_bytes(cam.view_projection),
                                        "hp_light_view": mat4_bytes(cam.view_matrix)})
            self.vao.render(moderngl.LINES, vertices=2 * frame.buffers.segment_count)
            cameras[index] = cam
            tiles[index] = (tile / n, 0.0, 1.0 / n, 1.0)
        ctx.disable(moderngl.DEPTH_TEST)
        frame.shadow = ShadowAtlas(self.texture, size, cameras, tiles)
        frame.stats["shadow_map"] = {"tile_texels": size, "lights": [int(i) for i in plan.shadow_lights],
                                     "projections": [cameras[i].note for i in plan.shadow_lights]}

    def release_targets(self):
        for res in (self.fbo, self.depth, self.texture):
            if res is not None:
                res.release()
        self.fbo = self.depth = self.texture = None
        self._atlas_key = None

    def release(self):
        self.release_targets()
        self.vao.release()
