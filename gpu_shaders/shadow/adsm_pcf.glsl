// ADSM filtered with a strided Gaussian PCF kernel as in vkhr (Jansson 2019), of radius
// HP_PCF_RADIUS (Settings.pcf_radius: the program is built per radius, so the taps unroll).
// HP_ADSM_FAR (a mesh receiving the hair's shadow): each tap's depth is bounded by the farthest
// strand of its texel (hp_shadow_far_atlas), so a surface behind the whole hair counts the strands
// between the first and the last, not the air past them (ADSM alone assumes hair all the way).
#ifndef HP_SHADOW_ADSM_PCF_GLSL
#define HP_SHADOW_ADSM_PCF_GLSL

#include "shadow/adsm.glsl"
#ifdef HP_ADSM_FAR
uniform sampler2D hp_shadow_far_atlas;
#endif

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
            float depth = fragment_depth;
#ifdef HP_ADSM_FAR
            depth = min(depth, max(texture(hp_shadow_far_atlas, tile.xy + tap * tile.zw).r, map_depth) + epsilon);
#endif
            float w = exp(-float(x * x + y * y) / (2.0 * sigma * sigma));
            sum += w * approximate_deep_shadow(depth, map_depth, inv_strand_spacing,
                                               strand_opacity, epsilon);
            weights += w;
        }
    }
    return weights > 0.0 ? sum / weights : 1.0;
}

#endif
