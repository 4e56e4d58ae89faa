"""Uniforms of the strand expansion + Kajiya-Kay + ADSM programs (opaque and list build)."""
from __future__ import annotations


import numpy as np

from ..lights import light_uniforms, vec4_array
from ..settings import MAX_LIGHTS
from .base import FrameState, mat4_bytes, set_uniforms

EXPANSION_VERTEX = "raster/strand_quad.vert"



def strand_uniforms(frame: FrameState, aa: bool) -> dict:
    plan = frame.plan
    view, s = plan.view, plan.settings
    values = {
        "hp_view": mat4_bytes(view.view_matrix),
        "hp_projection": mat4_bytes(view.projection),
        "hp_eye": tuple(float(x) for x in view.camera_position),
        "hp_eye_forward": tuple(float(x) for x in view.forward),
        "hp_orthographic": 1 if view.is_orthographic else 0,
        "hp_viewport": (float(view.width), float(view.height)),
        "hp_min_half_width_px": 0.5 * s.min_width_px,
        "hp_aa_pad_px": s.aa_pad_px if aa else 0.0,
        "hp_coverage_aa": 1 if aa else 0,
        "hp_ambient": s.ambient,
        "hp_kk_diffuse": s.diffuse,
        "hp_kk_primary": (s.primary_shift, s.primary_exponent, s.primary_strength),
        "hp_kk_secondary": (s.secondary_shift, s.secondary_exponent, s.secondary_strength),
        "hp_inv_strand_spacing": 1.0 / s.strand_spacing,
        "hp_shadow_opacity": s.shadow_opacity,
        "hp_shadow_epsilon": s.shadow_epsilon,
        "hp_pcf_radius": s.pcf_radius,
        "hp_pcf_stride": s.pcf_stride,
    }
    values.update(light_uniforms(plan.shaded_lights, MAX_LIGHTS))
    shadowed = [0] * MAX_LIGHTS
    matrices = [np.eye(4)] * MAX_LIGHTS
    light_views = [np.eye(4)] * MAX_LIGHTS
    tiles = [(0.0, 0.0, 1.0, 1.0)] * MAX_LIGHTS
    atlas = frame.shadow
    if atlas is not None:
        for i, cam in atlas.cameras.items():
            shadowed[i] = 1
            matrices[i] = cam.view_projection
            light_views[i] = cam.view_matrix
            tiles[i] = atlas.tiles[i]
        values["hp_shadow_tile_texels"] = float(atlas.tile_texels)
    values["hp_light_shadowed"] = np.asarray(shadowed, np.int32).tobytes()
    values["hp_light_shadow_matrix"] = b"".join(mat4_bytes(m) for m in matrices)
    values["hp_light_shadow_view"] = b"".join(mat4_bytes(m) for m in light_views)
    values["hp_light_shadow_tile"] = vec4_array(tiles, MAX_LIGHTS)
    return values


def bind_strand_program(frame: FrameState, program, aa: bool, shadow_unit: int = 4):
    """Strand buffers, shadow atlas and uniforms for a strand-drawing program."""
    frame.buffers.bind(program)
    values = strand_uniforms(frame, aa)
    if frame.shadow is not None:
        frame.shadow.texture.use(shadow_unit)
    else:
        if "dummy_shadow_map" not in frame.gpu.cache:
            frame.gpu.cache["dummy_shadow_map"] = _dummy_texture(frame.gpu)
        frame.gpu.cache["dummy_shadow_map"].use(shadow_unit)
    values["hp_shadow_atlas"] = shadow_unit
    set_uniforms(program, values)


def _dummy_texture(gpu):
    tex = gpu.ctx.texture((1, 1), 1, np.full(1, 1e10, np.float32).tobytes(), dtype="f4")
    return tex
