"""The numbers the renderer's Python and its GLSL must agree on, written once: every render
program is compiled with ``render_defines()`` (these as ``#define HP_<NAME> value``, then the
pass's own), so the shaders use the names and never a literal, and have no fallback values (a
define a program lacks is a compile error naming it). Change a number here and both sides
follow. The machinery (literals, block layouts) is addon/gpu/shader_interface.py; the solver's
kernels have their own interface (addon/sim/gpu.py sim_defines)."""
from __future__ import annotations

from ..gpu.shader_interface import BlockLayout, Member, prefixed

MAX_LIGHTS = 4                 # lights shaded per frame (the rest are ignored and reported)
DATA_TEXTURE_WIDTH = 2048      # texels per row of the GL 3.3 strand data textures
FAR_DEPTH = 1e10               # camera depth where no hair is (finite, like Blender's Z pass)
MAX_MIP_LEVELS = 12            # min/max mip levels of a volume grid (4096^3 would need 12)
TENSOR_SCALE = 1024.0          # fixed point of the voxel tangent tensor (t t^T * scale)
ACCUMULATOR_COMPONENTS = 6     # per voxel: count, then the tensor's xx, yy, xy, xz, yz

# Compute work group sizes (HP_GROUP_<NAME>): the kernels' local size, the dispatches' divisor.
GROUP = {
    "SHORTCUT_CLEAR": 8,   # 8 x 8 pixels: shortcut/nearest_depths_clear.comp
    "LIST_CLEAR": 8,       # 8 x 8 pixels: linked_lists/fragment_list_clear.comp
    "VOLUME": 64,          # voxels or segment chunks: volume/{clear,filter,tangent_resolve,voxelize_*}.comp
    "MIP": 4,              # 4 x 4 x 4 cells: volume/minmax_mip.comp
}

# Per-pixel linked lists (linked_lists/fragment_list.glsl, deferred_node.glsl).
LIST_END = 0xFFFFFFFF          # an empty list's head and the last node's next (HP_LIST_END)
NODE_WORDS = 4                 # a shaded node: one uvec4 (rgb + alpha + shadow, depth, next)
DEFERRED_NODE_WORDS = 5        # a deferred node: depth, next, tangent + object, colour, offsets

# ShortCut's depth layers after the K nearest (HP_SHORTCUT_SLOT_<NAME>, added to the layer count).
SHORTCUT_SLOTS = {"COUNT": 0, "FARTHEST": 1}      # the pixel's fragment count, its farthest key

# volume/strand_tangent.glsl's topology: HP_POINT_END_BITS (root, tip) per point, packed
# HP_POINTS_PER_END_WORD to a uint (volume/voxelize.py point_end_bits).
POINT_END_BITS = 2
POINTS_PER_END_WORD = 32 // POINT_END_BITS
# volume/voxel_list.glsl packs an occupied voxel's x, y, z in HP_VOXEL_CODE_BITS each.
VOXEL_CODE_BITS = 10

# Codes the shaders read (HP_LIGHT_<KIND>, HP_FILTER_<MODE>).
LIGHT_KINDS = {"sun": 0, "point": 1, "spot": 2}   # hp_light_position[i].w
FILTER_MODES = {"none": 0, "mean": 1, "max": 2}   # volume/filter.comp's hp_filter_mode

# The occupied-voxel list's header (volume/voxel_list.glsl, members HP_VOXEL_LIST_HEADER): the
# indirect dispatch size of a walk, then the count of voxels appended; the voxels follow.
VOXEL_LIST_HEADER = BlockLayout([Member("hp_list_groups", "uint", 3), Member("hp_list_count", "uint")], "std430")

# The frame's shading parameters, one uniform block per frame (raster/frame_shading.glsl: block
# HpShading, members HP_SHADING_BLOCK): what every strand-shading program reads alike, written
# once a frame (passes/strand_shading.py shading_values) and bound on UBO["SHADING"].
SHADING_BLOCK_NAME = "HpShading"
SHADING_BLOCK = BlockLayout([
    Member("hp_light_position", "vec4", MAX_LIGHTS),       # xyz position (point/spot), w kind (HP_LIGHT_*)
    Member("hp_light_direction", "vec4", MAX_LIGHTS),      # xyz from the light toward the scene, w cos(outer)
    Member("hp_light_radiance", "vec4", MAX_LIGHTS),       # rgb colour * intensity, w cos(inner half angle)
    Member("hp_light_shadow_matrix", "mat4", MAX_LIGHTS),  # world -> light clip
    Member("hp_light_shadow_view", "mat4", MAX_LIGHTS),    # world -> light camera (linear depth)
    Member("hp_light_shadow_tile", "vec4", MAX_LIGHTS),    # atlas uv offset.xy, size.zw
    Member("hp_ambient", "vec3"),
    Member("hp_kk_diffuse", "float"),
    Member("hp_light_count", "int"),
    Member("hp_shadow_tile_texels", "float"),
    Member("hp_pcf_stride", "float"),
    Member("hp_inv_strand_spacing", "float"),
    Member("hp_shadow_opacity", "float"),
    Member("hp_shadow_epsilon", "float"),
], "std140")
# The frame's camera, one uniform block per frame (common/frame_camera.glsl: block HpCamera,
# members HP_CAMERA_BLOCK): what every program drawn from the frame's view reads alike (the strand
# passes, the resolves, the volume raymarch), written once a frame (passes/strand_shading.py
# camera_values) and bound on UBO["CAMERA"].
CAMERA_BLOCK_NAME = "HpCamera"
CAMERA_BLOCK = BlockLayout([
    Member("hp_view", "mat4"),              # world -> camera (OpenGL, looks down -Z)
    Member("hp_projection", "mat4"),        # camera -> clip
    Member("hp_eye", "vec3"),               # camera position (world)
    Member("hp_orthographic", "int"),       # 1: the view vector is -forward everywhere
    Member("hp_eye_forward", "vec3"),       # camera viewing direction (world)
    Member("hp_near", "float"),             # near plane distance along the view axis (>= 0)
    Member("hp_viewport", "vec2"),          # width, height in pixels
], "std140")
# Uniform block binding points (set from the host: GLSL 3.30 has no binding qualifier).
UBO = {"SHADING": 0, "CAMERA": 1}

# Shader storage buffer bindings.
SSBO = {
    "STRAND_POSITIONS": 0, "STRAND_COLORS": 1, "STRAND_TANGENTS": 2, "STRAND_SEGMENTS": 3,
    "FRAGMENT_NODES": 4, "FRAGMENT_COUNTER": 5,
    "VOLUME_MIP": 8, "VOXEL_LIST": 9, "POINT_ENDS": 10, "ACCUMULATORS": 11,
}
# Image units.
IMAGE = {"FRAGMENT_HEADS": 0, "SHORTCUT_DEPTHS": 1, "VOLUME_TANGENT": 6, "VOLUME_FILTERED": 7}
# Texture units (set as sampler uniforms from Python; listed so no two users collide).
TEXTURE = {
    "VOLUME_DENSITY": 0, "VOLUME_TANGENT": 1,
    "LAYER_COLOR": 0, "LAYER_AUX": 1, "VOLUME_COLOR": 2, "VOLUME_DEPTH": 3,
    "SHADOW_ATLAS": 4, "AO_DENSITY": 5, "STRAND_DATA": 8,   # strand data: 8..11 (tier 3.3)
    "SCENE_COLOR": 5, "SCENE_DEPTH": 6, "MESH_SHADOW_ATLAS": 7,   # the meshes (the composite has no AO)
    "SHADOW_FAR_ATLAS": 5,                                      # the mesh surfaces (they have no AO)
    "SHORTCUT_NEAR": 12, "SHORTCUT_TAIL": 13, "SHORTCUT_NEAREST": 14, "SHORTCUT_TRANSMITTANCE": 15,
}


def shader_defines() -> dict:
    """The defines every render program gets (before its own)."""
    out = {"HP_MAX_LIGHTS": MAX_LIGHTS, "HP_DATA_TEXTURE_WIDTH": DATA_TEXTURE_WIDTH,
           "HP_FAR_DEPTH": FAR_DEPTH, "HP_MAX_MIP_LEVELS": MAX_MIP_LEVELS,
           "HP_TENSOR_SCALE": TENSOR_SCALE, "HP_ACCUMULATOR_COMPONENTS": ACCUMULATOR_COMPONENTS,
           "HP_LIST_END": LIST_END, "HP_NODE_WORDS": NODE_WORDS, "HP_DEFERRED_NODE_WORDS": DEFERRED_NODE_WORDS,
           "HP_POINT_END_BITS": POINT_END_BITS, "HP_POINTS_PER_END_WORD": POINTS_PER_END_WORD,
           "HP_VOXEL_CODE_BITS": VOXEL_CODE_BITS,
           "HP_VOXEL_LIST_HEADER": VOXEL_LIST_HEADER.glsl_members(),
           "HP_SHADING_BLOCK": SHADING_BLOCK.glsl_members(),
           "HP_CAMERA_BLOCK": CAMERA_BLOCK.glsl_members()}
    out.update(prefixed("HP_SSBO_", SSBO))
    out.update(prefixed("HP_IMAGE_", IMAGE))
    out.update(prefixed("HP_GROUP_", GROUP))
    out.update(prefixed("HP_SHORTCUT_SLOT_", SHORTCUT_SLOTS))
    out.update(prefixed("HP_LIGHT_", {kind.upper(): code for kind, code in LIGHT_KINDS.items()}))
    out.update(prefixed("HP_FILTER_", {mode.upper(): code for mode, code in FILTER_MODES.items()}))
    return out


def render_defines(defines=None) -> dict:
    """What a render program is built with: shader_defines() and the pass's own ``defines``."""
    return {**shader_defines(), **(defines or {})}
