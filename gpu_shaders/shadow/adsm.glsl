// Approximated deep shadow maps (Lacroix, "Survivor Reborn: Tomb Raider on DX11", GDC 2013):
// the visibility of one map texel (the strided Gaussian PCF kernel over it: shadow/adsm_pcf.glsl).
#ifndef HP_SHADOW_ADSM_GLSL
#define HP_SHADOW_ADSM_GLSL

#include "common/math.glsl"

// Occluding strands ~ (fragment light depth - first-strand depth) / strand spacing, +1 past epsilon;
// visibility = (1 - strand opacity)^strands.
float approximate_deep_shadow(float fragment_depth, float map_depth, float inv_strand_spacing,
                              float strand_opacity, float epsilon) {
    float depth_range = max(0.0, fragment_depth - map_depth);
    float strands = depth_range * max(inv_strand_spacing, 0.0);
    if (depth_range > epsilon) strands += 1.0;
    return safe_pow(1.0 - saturate(strand_opacity), strands);
}

// ADSM from the one texel under the point: no filtering.
float adsm_one_tap(sampler2D atlas, vec4 tile, float tile_texels, vec2 uv, float fragment_depth,
                   float inv_strand_spacing, float strand_opacity, float epsilon) {
    float texel = 1.0 / max(tile_texels, 1.0);
    vec2 tap = clamp(uv, vec2(0.5 * texel), vec2(1.0 - 0.5 * texel));
    float map_depth = texture(atlas, tile.xy + tap * tile.zw).r;
    return approximate_deep_shadow(fragment_depth, map_depth, inv_strand_spacing, strand_opacity, epsilon);
}

#endif
