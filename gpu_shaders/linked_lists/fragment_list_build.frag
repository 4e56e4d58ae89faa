// Fragment-list build: shade every strand fragment with its coverage alpha and append it to
// its pixel's list; no write at or past the node capacity (the pass then counts and tiles).
// HP_COUNT_ONLY: count the fragments each pixel would get (the head image holds counts).
// HP_DEFERRED: store what shading needs, unshaded (the resolve shades the nearest).
#include "raster/strand_lighting.glsl"
#include "raster/coverage.glsl"
#include "linked_lists/fragment_list.glsl"
#include "common/scene_depth.glsl"
#ifdef HP_DEFERRED
#include "linked_lists/deferred_node.glsl"
uniform uint hp_object_index;
#endif
#ifdef HP_LOD_DITHER
#include "lod/bayer_dither.glsl"
#endif

uniform float hp_min_half_width_px;
uniform int hp_coverage_aa;

in vec3 v_world;
in vec3 v_center;
in vec3 v_tangent;
in vec4 v_color;
in float v_depth;
noperspective in float v_side;
noperspective in float v_quad_half_px;
noperspective in float v_true_half_px;

void main() {
    if (behind_scene(v_depth)) discard;     // a mesh hides it: never stored, never counted
#ifdef HP_LOD_DITHER
    if (!lod_pixel_is_raster(gl_FragCoord.xy)) discard;
#endif
    float coverage = hp_coverage_aa == 1
        ? strand_coverage(v_side, v_quad_half_px, v_true_half_px, hp_min_half_width_px) : 1.0;
    float alpha = coverage * saturate(1.0 - v_color.a);
    if (!(alpha >= 0.5 / 255.0)) discard;
#ifdef HP_COUNT_ONLY
    imageAtomicAdd(hp_fragment_heads, ivec2(gl_FragCoord.xy), 1u);
#else
    float u = strand_cross_coordinate(v_side, v_quad_half_px, v_true_half_px, hp_min_half_width_px);
#ifdef HP_DEFERRED
    uint index = atomicAdd(hp_fragment_counter, 1u);
    if (index < hp_node_capacity) {
        uint next = imageAtomicExchange(hp_fragment_heads, ivec2(gl_FragCoord.xy), index);
        float offset = (v_side < 0.0 ? -1.0 : 1.0) * length(v_world - v_center);
        store_deferred(index, DeferredFragment(v_depth, next, v_tangent, hp_object_index, v_color.rgb, alpha,
                                               u, offset));
    }
#else
    StrandShading s = shade_strand(v_world, v_center, v_tangent, v_color.rgb, u);
    uint index = atomicAdd(hp_fragment_counter, 1u);
    if (index < hp_node_capacity) {
        uint next = imageAtomicExchange(hp_fragment_heads, ivec2(gl_FragCoord.xy), index);
        hp_fragment_nodes[index] = pack_fragment(s.color, alpha, s.shadow, v_depth, next);
    }
#endif
#endif
}
