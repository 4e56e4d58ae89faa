// One strand fragment as every ShortCut pass sees it: the expansion stage's varyings
// (raster/strand_quad.vert) and its alpha, coverage times opacity in unorm8 steps (what the
// key holds), so that the depth and the shading passes agree on every fragment bit for bit.
#ifndef HP_SHORTCUT_STRAND_FRAGMENT_GLSL
#define HP_SHORTCUT_STRAND_FRAGMENT_GLSL

#include "raster/coverage.glsl"
#include "shortcut/shortcut.glsl"
#include "common/scene_depth.glsl"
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

// The fragment's alpha in unorm8 (0: no fragment: a mesh hides it, the LoD dither left the pixel
// to the volume, or it is below half a step, as the linked lists drop it).
uint strand_fragment_alpha8() {
    if (behind_scene(v_depth)) return 0u;
#ifdef HP_LOD_DITHER
    if (!lod_pixel_is_raster(gl_FragCoord.xy)) return 0u;
#endif
    float coverage = hp_coverage_aa == 1
        ? strand_coverage(v_side, v_quad_half_px, v_true_half_px, hp_min_half_width_px) : 1.0;
    float alpha = coverage * saturate(1.0 - v_color.a);
    return alpha >= 0.5 / 255.0 ? alpha_unorm8(alpha) : 0u;
}

float strand_fragment_cross() {
    return strand_cross_coordinate(v_side, v_quad_half_px, v_true_half_px, hp_min_half_width_px);
}

#endif
