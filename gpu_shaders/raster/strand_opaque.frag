// Opaque strands: depth-tested, shaded, no blending (hair fully opaque, coverage AA off).
#include "raster/strand_lighting.glsl"
#include "raster/coverage.glsl"
#include "common/bayer.glsl"
#include "common/scene_depth.glsl"
#ifdef HP_LOD_DITHER
#include "lod/bayer_dither.glsl"
#endif

uniform float hp_min_half_width_px;

in vec3 v_world;
in vec3 v_center;
in vec3 v_tangent;
in vec4 v_color;
in float v_depth;
noperspective in float v_side;
noperspective in float v_quad_half_px;
noperspective in float v_true_half_px;
flat in float v_fade;

layout(location = 0) out vec4 o_color;  // rgb, alpha (premultiplied; opaque: 1)
layout(location = 1) out vec4 o_aux;    // camera depth, 1 - shadow, fragment count, hit
#ifdef HP_AO
layout(location = 2) out vec4 o_ao;     // 1 - ambient occlusion (FrameTargets.ao, clears to 0)
#endif

void main() {
    if (behind_scene(v_depth)) discard;                                 // a mesh hides it
    if (v_fade < 1.0 && !bayer_keeps(gl_FragCoord.xy, v_fade)) discard;   // a fading thinned strand
#ifdef HP_LOD_DITHER
    if (!lod_pixel_is_raster(gl_FragCoord.xy)) discard;
#endif
    float u = strand_cross_coordinate(v_side, v_quad_half_px, v_true_half_px, hp_min_half_width_px);
    StrandShading s = shade_strand(v_world, v_center, v_tangent, v_color.rgb, u);
    o_color = vec4(s.color, 1.0);
    o_aux = vec4(max(v_depth, 1e-20), 1.0 - s.shadow, 1.0, 1.0);   // depth > 0 marks a hit (R32F aux)
#ifdef HP_AO
    o_ao = vec4(1.0 - s.ao, 0.0, 0.0, 1.0);
#endif
}
