// Strand expansion pass vertex stage: 6 vertices per segment, gl_VertexID pulls the segment.
#include "raster/strand_expansion.glsl"

out vec3 v_world;
out vec3 v_center;
out vec3 v_tangent;
out vec4 v_color;
out float v_depth;
noperspective out float v_side;
noperspective out float v_quad_half_px;
noperspective out float v_true_half_px;
flat out float v_fade;    // the thinned LoD's weight (the opaque strands dither by it)
invariant gl_Position;   // the depth pre-pass and the shaded draw rasterize the same depths

void main() {
    StrandVertex v;
    if (!expand_strand_segment(gl_VertexID / 6, gl_VertexID % 6, v)) {
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);  // all six corners coincide: no area, no fragments
        v_world = vec3(0.0); v_center = vec3(0.0); v_tangent = vec3(0.0, 0.0, 1.0); v_color = vec4(0.0);
        v_depth = 0.0; v_side = 0.0; v_quad_half_px = 1.0; v_true_half_px = 0.0; v_fade = 0.0;
        return;
    }
    gl_Position = v.clip;
    v_world = v.world;
    v_center = v.center;
    v_tangent = v.tangent;
    v_color = v.color;
    v_depth = v.depth;
    v_side = v.side;
    v_quad_half_px = v.quad_half_px;
    v_true_half_px = v.true_half_px;
    v_fade = v.fade;
}
