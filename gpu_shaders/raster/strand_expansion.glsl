// TressFX geometry expansion (Hodes & Engel, "Hair Rendering in Tomb Raider", 2013):
// each segment becomes a camera-facing quad from cross(tangent, view vector),
// widened in screen space to at least the minimum width in pixels.
#ifndef HP_RASTER_STRAND_EXPANSION_GLSL
#define HP_RASTER_STRAND_EXPANSION_GLSL

#include "common/math.glsl"
#include "common/camera.glsl"
#include "common/strand_layout.glsl"
#include "raster/curve_pieces.glsl"

uniform float hp_min_half_width_px;  // 0.5: every strand at least one pixel wide
uniform float hp_aa_pad_px;          // quad grows this far past the strand edge (coverage AA)
// The thinned level of detail (render/thinning.py): strands ranked below x are drawn whole,
// those between x and y fade out linearly by rank, z scales every diameter, w every opacity.
uniform vec4 hp_thinning;

struct StrandVertex {
    vec4 clip;
    vec3 world;           // the widened vertex
    vec3 center;          // the strand's centre line at this end (shadow lookups)
    vec3 tangent;         // shading tangent (interpolated per-point tangent)
    vec4 color;           // rgb, transparency
    float fade;           // the thinned LoD's weight of this strand (1: drawn whole)
    float side;           // -1 / +1 across the quad
    float quad_half_px;   // half the quad width in pixels at this end
    float true_half_px;   // half the strand's true width in pixels at this end
    float depth;          // camera-space depth of the vertex
};

// Corner 0..5 of the two triangles of segment quad: (end, side).
const int HP_CORNER_END[6] = int[6](0, 1, 0, 0, 1, 1);
const float HP_CORNER_SIDE[6] = float[6](-1.0, -1.0, 1.0, 1.0, -1.0, 1.0);

// Expands piece `piece` of the object's curves (curve_pieces.glsl: with one piece per segment,
// segment `piece`). Returns false when the whole piece lies behind the near plane.
bool expand_strand_segment(int piece, int corner, out StrandVertex v) {
    CurvePiece piece_of_curve = curve_piece(piece);
    int i0 = piece_of_curve.i0;
    int i1 = i0 + 1;
    vec4 a = piece_of_curve.a;
    vec4 b = piece_of_curve.b;
    mat4 view_projection = hp_projection * hp_view;
    vec4 ca = view_projection * vec4(a.xyz, 1.0);
    vec4 cb = view_projection * vec4(b.xyz, 1.0);
    // Clip the segment against the near plane (z = -w) so a camera inside the hair works.
    float da = ca.z + ca.w;
    float db = cb.z + cb.w;
    if (da < 0.0 && db < 0.0) return false;
    float ta = da < 0.0 ? da / (da - db) + 1e-4 : 0.0;
    float tb = db < 0.0 ? 1.0 - db / (db - da) - 1e-4 : 1.0;
    int end = HP_CORNER_END[corner];
    float t = end == 0 ? ta : tb;

    vec3 p = mix(a.xyz, b.xyz, t);
    float diameter = max(mix(a.w, b.w, t), 0.0) * hp_thinning.z;
    float fade = saturate((hp_thinning.y - point_rank(i0)) / max(hp_thinning.y - hp_thinning.x, 1e-6));
    float along = mix(piece_of_curve.t0, piece_of_curve.t1, t);    // where the vertex lies along the control segment
    vec3 shading_tangent = safe_normalize(mix(point_tangent(i0), point_tangent(i1), along), vec3(0.0, 0.0, 1.0));
    vec3 segment_tangent = safe_normalize(b.xyz - a.xyz, shading_tangent);
    vec3 eye_vec = view_vector(p);
    vec3 side_dir = safe_normalize(cross(segment_tangent, eye_vec), any_perpendicular(segment_tangent));

    vec4 c = view_projection * vec4(p, 1.0);
    float px_per_world = abs(hp_projection[1][1]) * 0.5 * hp_viewport.y / max(c.w, 1e-8);
    float true_half_px = 0.5 * diameter * px_per_world;
    float quad_half_px = max(true_half_px, hp_min_half_width_px) + hp_aa_pad_px;
    float side = HP_CORNER_SIDE[corner];
    vec3 world = p + side_dir * (side * quad_half_px / max(px_per_world, 1e-12));

    v.clip = view_projection * vec4(world, 1.0);
    v.world = world;
    v.center = p;
    v.tangent = shading_tangent;
    v.color = mix(point_color(i0), point_color(i1), along);
    if (fade < 1.0 || hp_thinning.w != 1.0)      // (untouched otherwise: the full groom's exact bits)
        v.color.a = 1.0 - saturate((1.0 - v.color.a) * fade * hp_thinning.w);   // transparency
    v.fade = fade;
    v.side = side;
    v.quad_half_px = quad_half_px;
    v.true_half_px = true_half_px;
    v.depth = camera_depth(world);
    return true;
}

#endif
