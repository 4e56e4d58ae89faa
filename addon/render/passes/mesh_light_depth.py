"""The meshes' shadow on the hair: for each shadowed light, the linear light depth of the mesh
nearest to it, in the tiles and light cameras the hair's deep shadow map uses (fit to the raster
hair: only the hair receives these shadows). The strands read it through
shadow/mesh_visibility.glsl (opaque, 3x3 PCF). Kept while the lights, the hair's versions and
the meshes' versions hold."""
from __future__ import annotations

from typing import Optional

import moderngl

from ..lights import light_camera
from ..shader_interface import FAR_DEPTH, render_defines
from .base import RenderPass, mat4_bytes, set_uniforms
from .light_depth import ShadowAtlas, depth_atlas, tile_keys


def mesh_tile_keys(plan) -> Optional[tuple]:
    """What the mesh atlas depends on: the hair's tile keys and every mesh's version (None when
    any is unversioned: it may have changed without saying so)."""
    keys = tile_keys(plan)
    versions = tuple((m.name, m.mesh.version) for m in plan.meshes)
    if keys is None or any(v is None for _, v in versions):
        return None
    return keys, versions


class MeshLightDepthPass(RenderPass):
    name = "mesh_light_depth"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.program = gpu.programs.program("meshes/mesh_light_depth.vert", "shadow/light_depth.frag", tier,
                                            render_defines())
        self._size = None
        self._kept_for = None
        self._atlas: Optional[ShadowAtlas] = None
        self.texture = self.depth = self.fbo = None

    def _target(self, size: int, tiles: int):
        if (size, tiles) != self._size:
            self.release_targets()
            ctx = self.gpu.ctx
            self.texture = depth_atlas(ctx, size, tiles)
            self.depth = ctx.depth_renderbuffer((size * tiles, size))
            self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
            self._size = (size, tiles)
        return self.fbo

    def kept(self, frame, obj=None) -> Optional[str]:
        keys = mesh_tile_keys(frame.plan)
        if keys is None or keys != self._kept_for or self._atlas is None:
            return None
        frame.mesh_shadow = self._atlas
        return "left out: no mesh, raster object or shadowed light changed, last frame's mesh depth maps hold"

    def run(self, frame, obj=None) -> None:
        plan = frame.plan
        n = len(plan.shadow_lights)
        size = min(plan.settings.shadow_map_size, self.gpu.max_texture_size // max(n, 1))
        fbo = self._target(size, n)
        ctx = self.gpu.ctx
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.depth_func = "<"
        lo, hi = plan.bbox
        cameras, tiles = {}, {}
        for tile, index in enumerate(plan.shadow_lights):
            cam = cameras[index] = light_camera(plan.shaded_lights[index], lo, hi)
            tiles[index] = (tile / n, 0.0, 1.0 / n, 1.0)
            fbo.viewport = (tile * size, 0, size, size)
            fbo.clear(FAR_DEPTH, FAR_DEPTH, FAR_DEPTH, FAR_DEPTH, depth=1.0, viewport=(tile * size, 0, size, size))
            set_uniforms(self.program, {"hp_light_view_projection": mat4_bytes(cam.view_projection),
                                        "hp_light_view": mat4_bytes(cam.view_matrix)})
            for mesh in plan.meshes:
                mesh.buffers.vertex_array(self.program).render(moderngl.TRIANGLES)
        self._atlas = frame.mesh_shadow = ShadowAtlas(self.texture, size, cameras, tiles)
        self._kept_for = mesh_tile_keys(plan)

    def release_targets(self):
        for res in (self.fbo, self.depth, self.texture):
            if res is not None:
                res.release()
        self.fbo = self.depth = self.texture = None
        self._size = self._kept_for = self._atlas = None

    def release(self):
        self.release_targets()
