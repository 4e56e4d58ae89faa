"""Uniforms of the strand expansion + Kajiya-Kay + ADSM programs (opaque and list build): the
frame's (camera block, lights, shadow atlas, ambient) once, each object's look per object."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..lights import light_uniforms, vec4_array
from ..shader_interface import MAX_LIGHTS, TEXTURE
from .ambient_occlusion import bind_ambient_occlusion
from .base import mat4_bytes, set_uniforms
from .frame_camera import bind_camera
from ..thinning import strands_drawn

EXPANSION_VERTEX = "raster/strand_quad.vert"


def look_uniforms(look) -> dict:
    """One object's highlights (strands and volume alike); ObjectLook or Settings' look."""
    return {"hp_kk_primary": (look.primary_shift, look.primary_exponent, look.primary_strength),
            "hp_kk_secondary": (look.secondary_shift, look.secondary_exponent, look.secondary_strength),
            "hp_kk_primary_tint": look.primary_tint, "hp_kk_secondary_tint": look.secondary_tint}


def strand_uniforms(frame, aa: Optional[bool], shaded: bool = True) -> dict:
    """The frame's uniforms of a strand-drawing program (the same for every object; the camera
    is the frame's camera block, bound by bind_strand_program): the quad's AA padding and, with
    ``aa`` a bool, the coverage AA switch of the programs that have one (None: the opaque ones,
    unpadded); ``shaded``: the shading, lights and shadows
    too (False: the programs that only rasterize, ShortCut's depths and the opaque pre-pass)."""
    s = frame.plan.settings
    values = {"hp_aa_pad_px": s.aa_pad_px if aa else 0.0}
    if aa is not None:
        values["hp_coverage_aa"] = 1 if aa else 0
    if shaded:
        values.update(shading_uniforms(frame))
    return values


def shading_uniforms(frame) -> dict:
    """Write the frame's shading block (frame.shading_block: uploaded when it changed; bound by
    bind_shading) and return the plain shading uniform every shading program gets alike: which
    lights have a shadow map (an object may turn its own off: bind_strand_program)."""
    values = shading_values(frame)
    shadowed = values.pop("hp_light_shadowed")
    frame.shading_block.write(values)
    return {"hp_light_shadowed": shadowed}


def shading_values(frame) -> dict:
    """The frame's shading, lights and shadow parameters (raster/frame_shading.glsl's block,
    SHADING_BLOCK) and hp_light_shadowed."""
    plan = frame.plan
    s = plan.settings
    values = {
        "hp_ambient": s.ambient,
        "hp_kk_diffuse": s.diffuse,
        "hp_inv_strand_spacing": 1.0 / s.strand_spacing,
        "hp_shadow_opacity": s.shadow_opacity,
        "hp_shadow_epsilon": s.shadow_epsilon,
        "hp_pcf_stride": s.pcf_stride,
    }
    values.update(light_uniforms(plan.shaded_lights, MAX_LIGHTS))
    shadowed = [0] * MAX_LIGHTS
    matrices = [np.eye(4)] * MAX_LIGHTS
    light_views = [np.eye(4)] * MAX_LIGHTS
    tiles = [(0.0, 0.0, 1.0, 1.0)] * MAX_LIGHTS
    values["hp_shadow_tile_texels"] = 0.0          # read only for a light with a map
    atlas = frame.shadow if frame.shadow is not None else frame.mesh_shadow   # the same cameras and tiles
    if atlas is not None:
        for i, cam in atlas.cameras.items():
            shadowed[i] = int(frame.shadow is not None)
            matrices[i] = cam.view_projection
            light_views[i] = cam.view_matrix
            tiles[i] = atlas.tiles[i]
        values["hp_shadow_tile_texels"] = float(atlas.tile_texels)
    values["hp_light_shadowed"] = np.asarray(shadowed, np.int32).tobytes()
    values["hp_light_shadow_matrix"] = b"".join(mat4_bytes(m) for m in matrices)
    values["hp_light_shadow_view"] = b"".join(mat4_bytes(m) for m in light_views)
    values["hp_light_shadow_tile"] = vec4_array(tiles, MAX_LIGHTS)
    return values


def bind_shading(frame, program) -> None:
    """The frame's shading block (written by shading_uniforms) and the shadow atlas (or the far
    fallback: no shadow) on its unit for a shading ``program``; the meshes' depth maps too for a
    program built with scene_defines' HP_MESH_SHADOWS."""
    frame.shading_block.bind(program)
    unit = TEXTURE["SHADOW_ATLAS"]
    atlas = frame.shadow.texture if frame.shadow is not None else frame.fallbacks.far_depth_map()
    atlas.use(unit)
    set_uniforms(program, {"hp_shadow_atlas": unit})
    meshes = frame.mesh_shadow
    if meshes is not None and "hp_mesh_shadow_atlas" in program:
        unit = TEXTURE["MESH_SHADOW_ATLAS"]
        meshes.texture.use(unit)
        cast = np.zeros(MAX_LIGHTS, np.int32)
        cast[list(meshes.cameras)] = 1
        set_uniforms(program, {"hp_mesh_shadow_atlas": unit, "hp_mesh_shadowed": cast.tobytes(),
                               "hp_mesh_shadow_bias": frame.plan.settings.mesh_shadow_bias})


def scene_defines(frame, strands: bool = True, shaded: bool = True) -> dict:
    """The defines the frame's meshes add to a hair program: HP_SCENE_DEPTH for a program that
    draws strands or the volume in a frame with a mesh layer (its fragments behind a mesh are
    dropped), HP_MESH_SHADOWS for one that shades where the meshes cast onto the hair."""
    out = {}
    if strands and frame.mesh_layer is not None:
        out["HP_SCENE_DEPTH"] = 1
    if shaded and frame.mesh_shadow is not None:
        out["HP_MESH_SHADOWS"] = 1
    return out


def bind_scene_depth(frame, program) -> None:
    """The mesh layer's camera depth (common/scene_depth.glsl) for a program built with HP_SCENE_DEPTH."""
    if frame.mesh_layer is not None:
        unit = TEXTURE["SCENE_DEPTH"]
        frame.mesh_layer.depth.use(unit)
        set_uniforms(program, {"hp_scene_depth": unit})


def look_arrays(objects, length: int) -> dict:
    """The looks of ``objects`` as uniform arrays indexed by object (the deferred resolve
    shades fragments of every raster object in one draw); unused entries are zero."""
    rows = [(o.look.primary_shift, o.look.primary_exponent, o.look.primary_strength,
             o.look.secondary_shift, o.look.secondary_exponent, o.look.secondary_strength,
             *o.look.primary_tint, *o.look.secondary_tint) for o in objects][:length]
    table = np.zeros((length, 12), np.float32)
    if rows:
        table[:len(rows)] = rows
    shadowed = np.zeros(length, np.int32)
    shadowed[:len(rows)] = [1 if o.look.shadows else 0 for o in objects[:length]]
    return {"hp_object_primary": table[:, 0:3].tobytes(), "hp_object_secondary": table[:, 3:6].tobytes(),
            "hp_object_primary_tint": table[:, 6:9].tobytes(), "hp_object_secondary_tint": table[:, 9:12].tobytes(),
            "hp_object_shadowed": shadowed.tobytes()}


def drawn_segments(obj) -> int:
    """The segments an object's strand draw covers: its thinned share's prefix of the order."""
    buffers = obj.state.buffers
    return buffers.segments_drawn(strands_drawn(obj.lod.thinning, buffers.strand_count))


def drawn_pieces(obj) -> int:
    """The quads of an object's strand draw (six vertices each): its drawn segments' pieces."""
    return drawn_segments(obj) * obj.subdivisions


def shadow_segments(obj) -> int:
    """The segments it casts into the shadow maps: the prefix of its shadow share."""
    buffers = obj.state.buffers
    return buffers.segments_drawn(math.ceil(obj.lod.shadow_share * buffers.strand_count))


def bind_strand_program(frame, obj, program, values: dict, shaded: bool = True):
    """One hair object's buffers, the frame's camera block, its LoD weight (the LoD dither variant: ProgramVariants.for_object)
    and the frame's ``values`` for a strand-drawing program; ``shaded``: its look and AO grid and
    the shadow atlas (or the far fallback) too. An object whose look has shadows off reads no
    light's map."""
    obj.state.buffers.bind(program)
    bind_camera(frame, program)
    bind_scene_depth(frame, program)
    own = {"hp_min_half_width_px": 0.5 * obj.look.min_width_px, "hp_thinning": obj.lod.thinning.uniform(),
           "hp_curve_subdivisions": obj.subdivisions, "hp_segment_total": obj.state.buffers.segment_count}
    if obj.lod.lod == "blend":
        own["hp_lod_raster_weight"] = obj.lod.raster_weight
    if shaded:
        bind_shading(frame, program)
        own.update(look_uniforms(obj.look))
        if not obj.look.shadows:
            own["hp_light_shadowed"] = np.zeros(MAX_LIGHTS, np.int32).tobytes()
    set_uniforms(program, {**values, **own})
    if shaded and obj.ambient_occlusion is not None:
        bind_ambient_occlusion(obj.ambient_occlusion, program)
