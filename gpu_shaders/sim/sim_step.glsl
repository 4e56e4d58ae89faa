// What the two kernels of a substep share (head_motion.comp, step_strands.comp): the step's
// inputs and the per-strand motion record between them.
#ifndef HP_SIM_STEP_GLSL
#define HP_SIM_STEP_GLSL

// The step's poses: start points | end points, (P, 3) each.
layout(std430, binding = HP_SIM_SSBO_TARGETS) readonly buffer SimTargets { float sim_targets[]; };
// Per substep, SIM_SUBSTEP_VEC4S + 4 C + 6 F vec4s: the head's rotation before (3 columns) and
// after (3), then (f before, f after, how before, how after) -- how: 0 the start pose, 1 the
// end, 2 start + f (end - start), as Targets.lerp -- then the C capsules and F collider mesh
// fields as collide.glsl reads them.
layout(std430, binding = HP_SIM_SSBO_SUBSTEPS) readonly buffer SimSubsteps { vec4 sim_substeps[]; };
// Per strand, SIM_MOTION_VEC4S vec4s (head_motion.comp): the turn (3 columns), (root before,
// shock share), (root after, 0), the root frame after (3 columns).
layout(std430, binding = HP_SIM_SSBO_MOTION) buffer SimMotion { vec4 sim_motion[]; };

const uint SIM_SUBSTEP_VEC4S = uint(HP_SIM_SUBSTEP_VEC4S);
const uint SIM_MOTION_VEC4S = uint(HP_SIM_MOTION_VEC4S);

uniform uint sim_strand_count;
uniform uint sim_substep;             // this substep, 0 .. substeps - 1
uniform uint sim_collider_count;      // capsules (0: none)
uniform uint sim_field_count;         // collider mesh fields (0: none)
uniform float sim_h;                  // substep seconds
uniform float sim_vsp_threshold;      // root acceleration past which the whole strand follows
uniform float sim_vsp_speed;          // root speed past which it does too (a teleport lerped over substeps)
uniform float sim_vsp_share;

uint sim_substep_base() {
    return sim_substep * (SIM_SUBSTEP_VEC4S + 4u * sim_collider_count + 6u * sim_field_count);
}

// A point of the substep's pose ``f`` of the way from start to end (Targets.lerp, with its
// rounding: no fused multiply-add); ``how`` 0 / 1: the start / end pose itself.
vec3 sim_target_point(uint point, float f, float how) {
    vec3 a = vec3(sim_targets[3u * point], sim_targets[3u * point + 1u], sim_targets[3u * point + 2u]);
    uint k = 3u * (sim_point_count + point);
    vec3 b = vec3(sim_targets[k], sim_targets[k + 1u], sim_targets[k + 2u]);
    precise vec3 lerped = a + f * (b - a);
    return how == 0.0 ? a : how == 1.0 ? b : lerped;
}

mat3 sim_substep_rotation(uint base) {
    return mat3(sim_substeps[base].xyz, sim_substeps[base + 1u].xyz, sim_substeps[base + 2u].xyz);
}

#endif
