"""The far LoD's raymarch pass (vkhr's minified path): each volume object's grid box drawn
as a proxy, the ray marched to the density isosurface (with min/max-mip empty-space
skipping), shaded like the strands (the object's look: its Kajiya-Kay lobes, tints and base
colour; the frame's deep shadow and AO knobs). Volume objects blend "over" far to near into one volume layer:
premultiplied colour, and the camera depth replaced by the nearer object's. A band object
keeps only the pixels its strands leave (the Bayer dither, HP_LOD_DITHER).

``RaymarchPass.draw`` draws one grid into the bound framebuffer; ``run`` is the graph's step.
"""
from __future__ import annotations

import math
from typing import Optional

import moderngl
import numpy as np

from ..lights import light_uniforms
from ..object_look import ObjectLook
from ...gpu.uniforms import UniformBlock
from ..shader_interface import CAMERA_BLOCK, CAMERA_BLOCK_NAME, MAX_LIGHTS, MAX_MIP_LEVELS, SSBO, TEXTURE, UBO
from ..targets import union
from ..volume.coverage import layers_per_count
from ..volume.grid import VolumeError, VoxelGrid
from .base import ProgramVariants, RenderPass, set_uniforms
from .frame_camera import camera_values
from .strand_shading import look_uniforms

DENSITY_UNIT, TANGENT_UNIT = TEXTURE["VOLUME_DENSITY"], TEXTURE["VOLUME_TANGENT"]
MIP_BINDING = SSBO["VOLUME_MIP"]
MIN_SHADOW_STEP_VOXELS = 0.1


def camera_inside_box(view_matrix, projection, lo, hi) -> bool:
    """True when the eye is in the box or the near-plane rectangle cuts it: then the proxy's
    front faces may be clipped away, and back faces are drawn instead (the fragment shader
    starts every ray at the eye either way). Separating-axis test of the quad and the box."""
    inv = np.linalg.inv(np.asarray(projection, np.float64) @ np.asarray(view_matrix, np.float64))
    quad = []
    for x, y in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)):
        c = inv @ np.array([x, y, -1.0, 1.0])
        quad.append(c[:3] / c[3])
    quad = np.array(quad)
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    eye = np.linalg.inv(np.asarray(view_matrix, np.float64))[:3, 3]
    if np.all((eye >= lo) & (eye <= hi)):
        return True
    center, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    edges = [quad[(i + 1) % 4] - quad[i] for i in range(4)]
    axes = list(np.eye(3)) + [np.cross(edges[0], edges[1])]
    axes += [np.cross(e, a) for e in edges[:2] for a in np.eye(3)]
    for axis in axes:
        length = np.linalg.norm(axis)
        if length < 1e-12:
            continue
        axis = axis / length
        proj = (quad - center) @ axis
        radius = float(np.abs(axis) @ half)
        if proj.min() > radius * 1.001 + 1e-9 or proj.max() < -radius * 1.001 - 1e-9:
            return False
    return True


def screen_rect(view_matrix, projection, lo, hi, width: int, height: int) -> Optional[tuple]:
    """The pixels the grid box can cover, (x, y, w, h) with y up from the bottom row as GL
    counts it, one pixel of margin; None (the whole target) when a corner is at or behind the
    eye plane, where a projected corner says nothing. The proxy draws nothing outside it, so a
    far object clears and reads back its own few pixels, not the whole frame."""
    mvp = np.asarray(projection, np.float64).reshape(4, 4) @ np.asarray(view_matrix, np.float64).reshape(4, 4)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    clip = corners @ mvp.T
    if not (np.isfinite(clip).all() and (clip[:, 3] > 1e-9).all()):
        return None
    ndc = clip[:, :2] / clip[:, 3:4]
    size = np.array([width, height], np.float64)
    px_lo = np.clip(np.floor((ndc.min(axis=0) * 0.5 + 0.5) * size) - 1, 0, size)
    px_hi = np.clip(np.ceil((ndc.max(axis=0) * 0.5 + 0.5) * size) + 1, 0, size)
    x0, y0 = int(px_lo[0]), int(px_lo[1])
    return x0, y0, max(int(px_hi[0]) - x0, 0), max(int(px_hi[1]) - y0, 0)


def _mip_uniforms(grid: VoxelGrid, use_mip: bool) -> dict:
    levels = grid.mip_levels if use_mip else []
    if len(levels) > MAX_MIP_LEVELS:
        raise VolumeError(f"{len(levels)} mip levels exceed {MAX_MIP_LEVELS}")
    offsets = np.zeros(MAX_MIP_LEVELS, np.int32)
    sizes = np.ones(MAX_MIP_LEVELS, np.int32)
    for i, level in enumerate(levels):
        offsets[i], sizes[i] = level.offset, level.size
    return {"hp_use_mip": 1 if use_mip else 0, "hp_mip_levels": len(levels),
            "hp_mip_offset": offsets.tobytes(), "hp_mip_size": sizes.tobytes()}


def raymarch_uniforms(grid: VoxelGrid, view, lights, settings, hair_color, strand_layers: float,
                      use_mip: bool, look: Optional[ObjectLook] = None) -> dict:
    """Grid, march and shading uniforms of volume/raymarch.frag (``look``: the object's; None,
    the one ``settings`` give); the camera is the camera block (RaymarchPass.draw)."""
    s = settings
    look = look if look is not None else ObjectLook.of(settings)
    n = grid.resolution
    # The light march steps at most one strand spacing: a coarse voxel spans several, and
    # the deep shadow counts strands per spacing (coarser steps band the shadow).
    spacing_voxels = s.strand_spacing / float(np.max(grid.voxel_size))
    shadow_step = min(max(spacing_voxels, MIN_SHADOW_STEP_VOXELS), s.volume_shadow_step_voxels)
    brute = int(math.ceil(math.sqrt(3.0) * n / min(s.volume_step_voxels, shadow_step))) + 8
    mip = _mip_uniforms(grid, use_mip)
    lo, hi = grid.bounds
    return {
        "hp_box_lo": tuple(map(float, lo)), "hp_box_hi": tuple(map(float, hi)),
        "hp_grid_origin": tuple(map(float, grid.origin)),
        "hp_grid_inv_voxel": tuple(float(np.float32(1.0) / np.float32(v)) for v in grid.voxel_size),
        "hp_grid_n": n, "hp_density": DENSITY_UNIT, "hp_tangent": TANGENT_UNIT,
        **mip, "hp_max_steps": brute * (mip["hp_mip_levels"] + 2),
        "hp_step_voxels": s.volume_step_voxels, "hp_threshold": s.volume_density_threshold,
        "hp_hair_color": tuple(float(c) for c in np.asarray(hair_color, np.float64).reshape(3)),
        "hp_ambient": s.ambient, "hp_kk_diffuse": s.diffuse,
        **look_uniforms(look),
        "hp_shadows": 1 if s.shadows and look.shadows else 0,
        "hp_shadow_opacity": min(max(s.shadow_opacity, 0.0), 1.0),
        "hp_inv_strand_spacing": 1.0 / s.strand_spacing,
        "hp_shadow_epsilon": max(s.shadow_epsilon, 0.0), "hp_shadow_step_voxels": shadow_step,
        # The AO taps sit as far from the point in world units as on the strands, whose AO grid
        # has ao_resolution voxels across the same box.
        "hp_ao": 1 if s.ambient_occlusion else 0,
        "hp_ao_radius": s.ao_radius_voxels * n / s.ao_resolution,
        "hp_ao_strength": s.ao_strength, "hp_strand_layers": max(float(strand_layers), 0.0),
        **light_uniforms(list(lights)[:MAX_LIGHTS], MAX_LIGHTS),
    }


class RaymarchPass(RenderPass):
    name = "volume_raymarch"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, "volume/raymarch.vert", "volume/raymarch.frag")
        self.programs.get()
        self._camera: Optional[UniformBlock] = None   # the camera block of a draw outside a frame

    def draw(self, grid: VoxelGrid, view, lights, settings, hair_color, strand_layers: float,
             fallbacks, raster_weight: Optional[float] = None, look: Optional[ObjectLook] = None,
             camera: Optional[UniformBlock] = None, scene_depth=None) -> dict:
        """Draw ``grid`` into the bound framebuffer, "over" what it holds. ``raster_weight``
        (a band object): keep only the pixels the strands leave; ``look``: the object's (None:
        the one ``settings`` give); ``camera``: the frame's camera block, holding ``view`` (None:
        the pass's own, written from ``view``); ``scene_depth``: the meshes' camera depth (a
        texture of the view's size: the volume behind them is dropped). Returns what it chose."""
        if grid.filtered_texture is None:
            raise VolumeError("the grid has no GPU textures: upload a CPU grid first (upload_grid)")
        ctx = self.gpu.ctx
        lo, hi = grid.bounds
        inside = camera_inside_box(view.view_matrix, view.projection, lo, hi)
        use_mip = bool(settings.volume_empty_space_skipping and grid.mip_buffer is not None
                       and self.tier.storage_buffers and grid.mip_levels)
        defines = {"HP_LOD_DITHER": 1} if raster_weight is not None else {}
        if scene_depth is not None:
            defines["HP_SCENE_DEPTH"] = 1
        program, vao = self.programs.get(**defines)
        values = raymarch_uniforms(grid, view, lights, settings, hair_color, strand_layers, use_mip, look)
        if raster_weight is not None:                   # the HP_LOD_DITHER variant
            values["hp_lod_raster_weight"] = float(raster_weight)
        if scene_depth is not None:                     # the HP_SCENE_DEPTH variant
            scene_depth.use(TEXTURE["SCENE_DEPTH"])
            values["hp_scene_depth"] = TEXTURE["SCENE_DEPTH"]
        set_uniforms(program, values)
        if camera is None:
            if self._camera is None:
                self._camera = UniformBlock(ctx, CAMERA_BLOCK_NAME, CAMERA_BLOCK, UBO["CAMERA"])
            self._camera.write(camera_values(view))
            camera = self._camera
        camera.bind(program)
        grid.filtered_texture.use(DENSITY_UNIT)
        (grid.tangent_texture or fallbacks.zero_tangent()).use(TANGENT_UNIT)
        if use_mip:
            grid.mip_buffer.bind_to_storage_buffer(MIP_BINDING)
        ctx.viewport = (0, 0, view.width, view.height)
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.CULL_FACE | moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.cull_face = "front" if inside else "back"
        vao.render(moderngl.TRIANGLES, vertices=36)
        return {"empty_space_skipping": use_mip, "faces": "back" if inside else "front"}

    def run(self, frame, obj=None) -> None:
        plan = frame.plan
        layer = frame.volume_layer
        if frame.volume_rect is None:
            rects = [screen_rect(plan.view.view_matrix, plan.view.projection, *o.volume_grid.bounds,
                                 plan.view.width, plan.view.height) for o in plan.volume]
            rect = rects[0]
            for r in rects[1:]:
                rect = union(rect, r, layer.size)
            layer.clear(plan.settings.background_depth, union(rect, frame.last_volume_rect, layer.size))
            frame.volume_rect = rect if rect is not None else (0, 0, *layer.size)
        layer.fbo.use()
        grid = obj.volume_grid
        diameter = obj.look.strand_diameter
        layers = obj.state.memo("strand_layers", (obj.token, tuple(map(float, grid.voxel_size)), grid.method,
                                                  diameter),
                                lambda: layers_per_count(obj.strands, grid.voxel_size, diameter, grid.method))
        weight = obj.lod.raster_weight if obj.lod.lod == "blend" else None
        chose = self.draw(grid, plan.view, plan.shaded_lights, plan.settings, obj.hair_color, layers,
                          frame.fallbacks, weight, obj.look, frame.camera_block,
                          frame.mesh_layer.depth if frame.mesh_layer is not None else None)
        obj.volume_report = chose

    def release(self):
        self.programs.release()
        if self._camera is not None:
            self._camera.release()
            self._camera = None
