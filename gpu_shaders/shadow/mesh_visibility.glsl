// How much of a light reaches a world point past the meshes (programs built with HP_MESH_SHADOWS):
// the opaque light depth map of the meshes (passes/mesh_light_depth.py), in the same atlas tiles
// and light cameras as the hair's deep shadow map, 3x3 percentage-closer filtered. A point past a
// mesh by more than hp_mesh_shadow_bias (light depth) is in its shadow.
#ifndef HP_SHADOW_MESH_VISIBILITY_GLSL
#define HP_SHADOW_MESH_VISIBILITY_GLSL

#include "common/math.glsl"
#include "raster/frame_shading.glsl"

uniform sampler2D hp_mesh_shadow_atlas;
uniform int hp_mesh_shadowed[HP_MAX_LIGHTS];
uniform float hp_mesh_shadow_bias;

float mesh_light_visibility(int i, vec3 world) {
    if (hp_mesh_shadowed[i] == 0) return 1.0;
    vec4 c = hp_light_shadow_matrix[i] * vec4(world, 1.0);
    if (!(c.w > 1e-8)) return 1.0;
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    float depth = -(hp_light_shadow_view[i] * vec4(world, 1.0)).z - max(hp_mesh_shadow_bias, 0.0);
    vec4 tile = hp_light_shadow_tile[i];
    float texel = 1.0 / max(hp_shadow_tile_texels, 1.0);
    float lit = 0.0;
    for (int y = -1; y <= 1; ++y) {
        for (int x = -1; x <= 1; ++x) {
            vec2 tap = clamp(uv + vec2(x, y) * texel, vec2(0.5 * texel), vec2(1.0 - 0.5 * texel));
            lit += depth <= texture(hp_mesh_shadow_atlas, tile.xy + tap * tile.zw).r ? 1.0 : 0.0;
        }
    }
    return lit / 9.0;
}

#endif
