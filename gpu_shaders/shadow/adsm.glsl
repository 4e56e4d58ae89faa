// Approximated deep shadow maps (Lacroix, "Survivor Reborn: Tomb Raider on DX11", GDC 2013),
// filtered with a strided Gaussian PCF kernel as in vkhr (Jansson 2019).
#ifndef HP_SHADOW_ADSM_GLSL
#define HP_SHADOW_ADSM_GLSL

#include "common/math.glsl"

#ifndef HP_PCF_RADIUS
#define HP_PCF_RADIUS 2
#endif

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

// Gaussian-weighted ADSM over (2r+1)^2 taps, taps `stride` texels apart, inside one atlas tile.
// tile: xy offset, zw size, in atlas uv; tile_texels: the tile's size in texels.
float adsm_pcf(sampler2D atlas, vec4 tile, float tile_texels, vec2 uv, float fragment_depth,
               float stride, float inv_strand_spacing, float strand_opacity, float epsilon) {
    const int r = clamp(HP_PCF_RADIUS, 0, 4);   // compile-time: the taps unroll, their weights fold
    const float sigma = max(0.5 * float(r), 0.5);
    float texel = 1.0 / max(tile_texels, 1.0);
    float sum = 0.0;
    float weights = 0.0;
    for (int y = -r; y <= r; ++y) {
        for (int x = -r; x <= r; ++x) {
            vec2 tap = clamp(uv + vec2(x, y) * stride * texel, vec2(0.5 * texel), vec2(1.0 - 0.5 * texel));
            float map_depth = texture(atlas, tile.xy + tap * tile.zw).r;
            float w = exp(-float(x * x + y * y) / (2.0 * sigma * sigma));
            sum += w * approximate_deep_shadow(fragment_depth, map_depth, inv_strand_spacing,
                                               strand_opacity, epsilon);
            weights += w;
        }
    }
    return weights > 0.0 ? sum / weights : 1.0;
}

#endif
