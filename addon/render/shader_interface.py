"""The numbers Python and GLSL must agree on, written once: every program is compiled with
``shader_defines()`` (as ``#define HP_<NAME> value``), so the shaders use the names and never
a literal. Change a binding here and both sides follow."""
from __future__ import annotations

MAX_LIGHTS = 4                 # lights shaded per frame (the rest are ignored and reported)
DATA_TEXTURE_WIDTH = 2048      # texels per row of the GL 3.3 strand data textures
FAR_DEPTH = 1e10               # camera depth where no hair is (finite, like Blender's Z pass)
MAX_MIP_LEVELS = 12            # min/max mip levels of a volume grid (4096^3 would need 12)
TENSOR_SCALE = 1024.0          # fixed point of the voxel tangent tensor (t t^T * scale)
ACCUMULATOR_COMPONENTS = 6     # per voxel: count, then the tensor's xx, yy, xy, xz, yz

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
    "SHORTCUT_NEAR": 12, "SHORTCUT_DEEPEST": 13, "SHORTCUT_NEAREST": 14, "SHORTCUT_TRANSMITTANCE": 15,
}


def shader_defines() -> dict:
    """The defines every program gets (before its own)."""
    out = {"HP_MAX_LIGHTS": MAX_LIGHTS, "HP_DATA_TEXTURE_WIDTH": DATA_TEXTURE_WIDTH,
           "HP_FAR_DEPTH": f"{FAR_DEPTH:.1e}", "HP_MAX_MIP_LEVELS": MAX_MIP_LEVELS,
           "HP_TENSOR_SCALE": f"{TENSOR_SCALE:.1f}", "HP_ACCUMULATOR_COMPONENTS": ACCUMULATOR_COMPONENTS}
    out.update({f"HP_SSBO_{name}": value for name, value in SSBO.items()})
    out.update({f"HP_IMAGE_{name}": value for name, value in IMAGE.items()})
    return out
