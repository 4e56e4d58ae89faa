"""The scene's meshes beside the hair (meshes/mesh_surface.*): in a headless frame, drawn
depth-tested into the mesh layer, Lambert on their base colour under the frame's lights,
darkened by the hair's deep shadow (Settings.hair_shadow_on_meshes) -- the strand passes then
drop every fragment behind them and the composite puts the hair over them. In a host frame
(Blender's viewport draws its own meshes) only the hair's shadow: the factor it leaves of each
mesh pixel's light, multiplied onto the host's image where the host's depth says the mesh is."""
from __future__ import annotations

import moderngl
import numpy as np

from ..shader_interface import MAX_LIGHTS, TEXTURE, render_defines
from ..targets import HostTarget
from .base import RenderPass, set_uniforms
from .frame_camera import bind_camera
from .strand_shading import bind_shading, shading_uniforms

HOST_DEPTH_PULL = 1e-3    # fraction of its depth a mesh is pulled forward to pass the host's own depth


class MeshSurfacePass(RenderPass):
    name = "mesh_surfaces"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self._programs: dict = {}

    def _program(self, **defines):
        key = tuple(sorted(defines.items()))
        if key not in self._programs:
            self._programs[key] = self.gpu.programs.program(
                "meshes/mesh_surface.vert", "meshes/mesh_surface.frag", self.tier, render_defines(defines))
        return self._programs[key]

    def run(self, frame, obj=None) -> None:
        plan = frame.plan
        host = isinstance(frame.target, HostTarget)
        defines = {"HP_PCF_RADIUS": plan.settings.pcf_radius}
        far = frame.shadow.far_texture if frame.shadow is not None else None
        if far is not None:
            defines["HP_ADSM_FAR"] = 1
        if host or not plan.settings.meshes_in_image:
            defines["HP_SHADOW_ONLY"] = 1
        if host:
            defines["HP_HOST"] = 1
        program = self._program(**defines)
        values = shading_uniforms(frame)
        if not plan.settings.hair_shadow_on_meshes:
            values["hp_light_shadowed"] = np.zeros(MAX_LIGHTS, np.int32).tobytes()
        if "HP_SHADOW_ONLY" in defines:     # a host's display-space image takes the factor encoded
            values["hp_factor_srgb"] = int(host and frame.target.display == "srgb" and not frame.target.framebuffer_srgb)
        bind_camera(frame, program)
        bind_shading(frame, program)
        if far is not None:                 # the HP_ADSM_FAR variant
            far.use(TEXTURE["SHADOW_FAR_ATLAS"])
            values["hp_shadow_far_atlas"] = TEXTURE["SHADOW_FAR_ATLAS"]
        set_uniforms(program, {**values, "hp_depth_pull": HOST_DEPTH_PULL if host else 0.0})
        ctx = self.gpu.ctx
        ctx.disable(moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        if host:
            fbo = frame.target.framebuffer
            fbo.use()
            ctx.viewport = frame.target_viewport
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = moderngl.ZERO, moderngl.SRC_COLOR
            ctx.depth_func = "<="
            fbo.depth_mask = False
        else:
            layer = frame.mesh_layer
            layer.clear(plan.settings.background_depth)
            fbo = layer.fbo_tested
            fbo.use()
            ctx.viewport = (0, 0, *layer.size)
            ctx.disable(moderngl.BLEND)
            ctx.depth_func = "<"
        for mesh in plan.meshes:
            mesh.buffers.vertex_array(program).render(moderngl.TRIANGLES)
        fbo.depth_mask = True

    def release(self) -> None:
        """The programs belong to the context's program cache; each mesh's VAOs to its buffers."""
        self._programs.clear()
