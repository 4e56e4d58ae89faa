// Shadow visibility of a world point for each light, from its tile of the ADSM atlas.
#ifndef HP_SHADOW_LIGHT_VISIBILITY_GLSL
#define HP_SHADOW_LIGHT_VISIBILITY_GLSL

#include "common/math.glsl"
#include "raster/frame_shading.glsl"
#include "shadow/adsm_pcf.glsl"
#ifdef HP_MESH_SHADOWS
#include "shadow/mesh_visibility.glsl"
#endif

// The shadow cameras, atlas tiles and ADSM parameters: the frame's shading block. Which lights an
// object's fragments read the maps of is its own (an object's look may turn shadows off).
uniform sampler2D hp_shadow_atlas;
uniform int hp_light_shadowed[HP_MAX_LIGHTS];

// filtered: the (2r+1)^2 PCF kernel (HP_PCF_RADIUS); else one tap (the deferred tail's term).
// HP_MESH_SHADOWS: times what the scene's meshes let through (shadow/mesh_visibility.glsl).
float light_visibility_taps(int i, vec3 world, bool filtered) {
    float meshes = 1.0;
#ifdef HP_MESH_SHADOWS
    meshes = mesh_light_visibility(i, world);
#endif
    if (hp_light_shadowed[i] == 0) return meshes;
    vec4 c = hp_light_shadow_matrix[i] * vec4(world, 1.0);
    if (!(c.w > 1e-8)) return meshes;
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return meshes;
    float depth = -(hp_light_shadow_view[i] * vec4(world, 1.0)).z;
    float v = filtered
        ? adsm_pcf(hp_shadow_atlas, hp_light_shadow_tile[i], hp_shadow_tile_texels, uv, depth,
                   hp_pcf_stride, hp_inv_strand_spacing, hp_shadow_opacity, hp_shadow_epsilon)
        : adsm_one_tap(hp_shadow_atlas, hp_light_shadow_tile[i], hp_shadow_tile_texels, uv, depth,
                       hp_inv_strand_spacing, hp_shadow_opacity, hp_shadow_epsilon);
    return meshes * saturate(finite_or(v, 1.0));
}

float light_visibility(int i, vec3 world) { return light_visibility_taps(i, world, true); }

#endif
