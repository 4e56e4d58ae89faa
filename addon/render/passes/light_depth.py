"""ADSM light-space depth maps: for each shadowed light, the linear depth of the strand
nearest to the light, in one tile of a shared atlas (tiles side by side). Every raster
object whose look casts shadows draws into the same atlas (objects shadow one another), from
its own buffers. A light's tile is redrawn only when that light, or a raster object (the
light cameras fit them all), changed; when none did, the whole pass is left out."""
from __future__ import annotations

from dataclasses import astuple, dataclass
from typing import Optional

import moderngl

from ..lights import light_camera
from ..shader_interface import FAR_DEPTH, render_defines
from ..slicing import draw_segments
from .base import RenderPass, mat4_bytes, set_uniforms
from .strand_shading import shadow_segments


@dataclass
class ShadowAtlas:
    texture: object          # R32F, linear light depth, FAR_DEPTH where no hair
    tile_texels: int
    cameras: dict            # light index -> LightCamera
    tiles: dict              # light index -> (u offset, v offset, u size, v size)
    far_texture: object = None   # R32F, the farthest strand's light depth (-FAR_DEPTH where none): meshes' bound


def far_wanted(plan) -> bool:
    """Whether the frame's meshes read the hair's shadow: the atlas then keeps the farthest strand
    too, so a mesh behind the whole hair counts only the strands between (not the air past them)."""
    return bool(plan.meshes) and plan.settings.hair_shadow_on_meshes


def casters(plan) -> list:
    """The raster objects that draw into the atlas."""
    return [obj for obj in plan.raster if obj.look.shadows]


def tile_keys(plan) -> Optional[tuple]:
    """What each shadowed light's tile depends on, in tile order: the light, every raster
    object's version (together they fit the light cameras), which of them cast and at what
    share, the map size and the tier. None when a raster object has no version (it may have changed without saying so)."""
    tokens = tuple(obj.token for obj in plan.raster)
    if any(t is None for t in tokens):
        return None
    cast = tuple((obj.name, obj.lod.shadow_share) for obj in casters(plan))
    return tuple((astuple(plan.shaded_lights[i]), tokens, cast, plan.settings.shadow_map_size, plan.tier.name,
                  far_wanted(plan)) for i in plan.shadow_lights)


def depth_atlas(ctx, size: int, tiles: int):
    """An R32F light-depth atlas of ``tiles`` square tiles side by side, read texel by texel."""
    texture = ctx.texture((size * tiles, size), 1, dtype="f4")
    texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
    texture.repeat_x = texture.repeat_y = False
    return texture


class LightDepthPass(RenderPass):
    name = "light_depth_maps"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.program = gpu.programs.program("shadow/light_depth.vert", "shadow/light_depth.frag", tier,
                                            render_defines())
        self.vao = gpu.ctx.vertex_array(self.program, [])
        self._atlas_key = None
        self._kept_for = None
        self._atlas: Optional[ShadowAtlas] = None
        self._stats: dict = {}
        self.texture = self.depth = self.fbo = self.far = self.far_fbo = None

    def _target(self, size: int, tiles: int):
        key = (size, tiles)
        if key != self._atlas_key:
            self.release_targets()
            ctx = self.gpu.ctx
            self.texture = depth_atlas(ctx, size, tiles)
            self.depth = ctx.depth_renderbuffer((size * tiles, size))
            self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
            self.far = depth_atlas(ctx, size, tiles)
            self.far_fbo = ctx.framebuffer(color_attachments=[self.far])
            self._atlas_key = key
        return self.fbo

    def kept(self, frame, obj=None) -> Optional[str]:
        keys = tile_keys(frame.plan)
        if keys is None or keys != self._kept_for or self._atlas is None:
            return None
        frame.shadow = self._atlas
        frame.stats["shadow_map"] = dict(self._stats, rebuilt=[], reused=list(self._stats["lights"]))
        return "left out: no raster object and no shadowed light changed, last frame's depth maps hold"

    def run(self, frame, obj=None) -> None:
        plan = frame.plan
        n = len(plan.shadow_lights)
        size = min(plan.settings.shadow_map_size, self.gpu.max_texture_size // max(n, 1))
        held = self._atlas_key == (size, n) and self._atlas is not None and plan.settings.keep_outputs
        before = self._kept_for if held else None
        fbo = self._target(size, n)
        keys = tile_keys(plan)
        ctx = self.gpu.ctx
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        lo, hi = plan.bbox
        cameras, tiles, rebuilt, reused = {}, {}, [], []
        self._kept_for = None        # an abandoned frame (slicing.py) leaves no half-drawn map kept
        for tile, index in enumerate(plan.shadow_lights):
            cam = light_camera(plan.shaded_lights[index], lo, hi)
            cameras[index] = cam
            tiles[index] = (tile / n, 0.0, 1.0 / n, 1.0)
            if before is not None and keys is not None and before[tile] == keys[tile]:
                reused.append(int(index))
                continue
            rebuilt.append(int(index))
            fbo.viewport = (tile * size, 0, size, size)
            fbo.clear(FAR_DEPTH, FAR_DEPTH, FAR_DEPTH, FAR_DEPTH, depth=1.0, viewport=(tile * size, 0, size, size))
            set_uniforms(self.program, {"hp_light_view_projection": mat4_bytes(cam.view_projection),
                                        "hp_light_view": mat4_bytes(cam.view_matrix)})
            self._draw_casters(frame)
            if far_wanted(plan):
                self._draw_farthest(frame, tile, size)
                fbo.use()
                ctx.enable(moderngl.DEPTH_TEST)
        far = self.far if far_wanted(plan) else None
        self._atlas = frame.shadow = ShadowAtlas(self.texture, size, cameras, tiles, far)
        self._stats = {"tile_texels": size, "lights": [int(i) for i in plan.shadow_lights],
                       "projections": [cameras[i].note for i in plan.shadow_lights]}
        frame.stats["shadow_map"] = dict(self._stats, rebuilt=rebuilt, reused=reused)
        self._kept_for = keys

    def _draw_casters(self, frame) -> None:
        for hair in casters(frame.plan):
            hair.state.buffers.bind(self.program)
            draw_segments(frame, self.vao, moderngl.LINES, 2, shadow_segments(hair))

    def _draw_farthest(self, frame, tile: int, size: int) -> None:
        """The tile's farthest strand per texel: the same lines, no depth test, a MAX blend."""
        ctx = self.gpu.ctx
        self.far_fbo.use()
        self.far_fbo.viewport = (tile * size, 0, size, size)
        self.far_fbo.clear(-FAR_DEPTH, 0.0, 0.0, 0.0, viewport=(tile * size, 0, size, size))
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.MAX
        self._draw_casters(frame)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.disable(moderngl.BLEND)

    def release_targets(self):
        for res in (self.fbo, self.far_fbo, self.depth, self.texture, self.far):
            if res is not None:
                res.release()
        self.fbo = self.far_fbo = self.depth = self.texture = self.far = None
        self._atlas_key = self._kept_for = self._atlas = None

    def release(self):
        self.release_targets()
        self.vao.release()
