"""The frame's last pass: the strand layer and the volume layer composited by depth on the
GPU (lod/depth_sorted_over.frag) into the frame's target -- the renderer's own (colour and
camera depth, for readback) or the host's framebuffer, "over" its image and depth-tested
against its depth, the colour encoded as the host's image holds it (HostTarget's display
fields). Only the rect the hair can cover is drawn."""
from __future__ import annotations

import moderngl

from ..shader_interface import TEXTURE
from ..targets import HostTarget
from .base import ProgramVariants, RenderPass, set_uniforms


def depth_projection(projection) -> tuple:
    """Rows 2 and 3 of the projection, z and w columns: z_ndc of a camera depth."""
    p = projection
    return float(p[2, 2]), float(p[2, 3]), float(p[3, 2]), float(p[3, 3])


class LodCompositePass(RenderPass):
    name = "lod_composite"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, "common/fullscreen.vert", "lod/depth_sorted_over.frag")
        self.programs.get()

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        plan = frame.plan
        host = isinstance(frame.target, HostTarget)
        if host:
            encode = {"HP_HOST_DISPLAY": 1} if frame.target.encodes else {}
            program, vao = self.programs.get(HP_HOST_DEPTH=1, **encode)
        elif frame.mesh_layer is not None and plan.settings.meshes_in_image:
            program, vao = self.programs.get(HP_SCENE=1)
        else:
            program, vao = self.programs.get()
        units = {"hp_raster_color": TEXTURE["LAYER_COLOR"], "hp_raster_aux": TEXTURE["LAYER_AUX"],
                 "hp_volume_color": TEXTURE["VOLUME_COLOR"], "hp_volume_depth": TEXTURE["VOLUME_DEPTH"]}
        raster, volume = frame.raster_layer if plan.raster else None, frame.volume_layer if plan.volume else None
        if raster is not None:
            raster.color.use(units["hp_raster_color"])
            raster.aux.use(units["hp_raster_aux"])
        if volume is not None:
            volume.color.use(units["hp_volume_color"])
            volume.depth.use(units["hp_volume_depth"])
        if frame.mesh_layer is not None and not host and plan.settings.meshes_in_image:   # HP_SCENE
            frame.mesh_layer.color.use(TEXTURE["SCENE_COLOR"])
            frame.mesh_layer.depth.use(TEXTURE["SCENE_DEPTH"])
            set_uniforms(program, {"hp_scene_color": TEXTURE["SCENE_COLOR"], "hp_scene_depth": TEXTURE["SCENE_DEPTH"]})
        x0, y0, w, h = frame.target_viewport
        set_uniforms(program, {**units, "hp_has_raster": int(raster is not None),
                               "hp_has_volume": int(volume is not None), "hp_layer_offset": (x0, y0),
                               "hp_background_depth": plan.settings.background_depth})
        if host:                                        # the HP_HOST_DEPTH variants
            box, alpha = frame.target.passepartout_uniforms
            set_uniforms(program, {"hp_depth_projection": depth_projection(plan.view.projection),
                                   "hp_depth_bias": frame.target.depth_bias,
                                   "hp_passepartout": box, "hp_passepartout_alpha": alpha})
            if frame.target.encodes:                    # HP_HOST_DISPLAY
                set_uniforms(program, {"hp_display": frame.target.display_uniform})
        fbo = frame.target.framebuffer if host else frame.target.fbo
        fbo.use()
        own_rect = not plan.raster and frame.volume_rect and not (frame.mesh_layer and plan.settings.meshes_in_image)
        rect = frame.volume_rect if own_rect else frame.composite_rect
        rx, ry, rw, rh = rect
        ctx.viewport = (x0, y0, w, h)
        ctx.scissor = (x0 + rx, y0 + ry, rw, rh)
        ctx.disable(moderngl.CULL_FACE)
        if host:
            ctx.enable(moderngl.BLEND | moderngl.DEPTH_TEST)
            ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
            ctx.depth_func = "<="
            fbo.depth_mask = False
        else:
            ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        vao.render(moderngl.TRIANGLES, vertices=3)
        if host:
            fbo.depth_mask = True
        ctx.scissor = None

    def release(self):
        self.programs.release()
