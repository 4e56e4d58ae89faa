// A substep's head motion at each strand's root (the per-strand half of reference.substep's
// first stage): the roots' targets before and after, the head-carried root frames
// (reference.head_root_frames), the turn between them, and the share of it that shock
// propagation gives the strand (all of it past the acceleration or the speed threshold); the root velocity
// moves on. One strand per thread: step_strands.comp then applies it per vertex.
#include "sim/sim_common.glsl"
#include "sim/sim_step.glsl"

layout(local_size_x = HP_SIM_ITEM_GROUP) in;

void main() {
    uint strand = sim_group_index() * uint(HP_SIM_ITEM_GROUP) + gl_LocalInvocationID.x;
    if (strand >= sim_strand_count) return;
    uint first = sim_offsets[strand];
    uint base = sim_substep_base();
    vec4 lerp = sim_substeps[base + 6u];
    vec3 root_before = sim_target_point(first, lerp.x, lerp.z);
    vec3 root_after = sim_target_point(first, lerp.y, lerp.w);
    mat3 rest_frame = sim_rest_frame(strand);
    mat3 frame_before = sim_transported(sim_substep_rotation(base) * rest_frame,
                                        sim_target_point(first + 1u, lerp.x, lerp.z) - root_before);
    mat3 frame_after = sim_transported(sim_substep_rotation(base + 3u) * rest_frame,
                                       sim_target_point(first + 1u, lerp.y, lerp.w) - root_after);
    mat3 turn = frame_after * transpose(frame_before);
    vec3 velocity = (root_after - root_before) / sim_h;
    vec3 dv = velocity - sim_load(SIM_ROOT_VELOCITY, first);
    float acceleration = sqrt(dot(dv, dv)) / sim_h;
    float speed = sqrt(dot(velocity, velocity));
    float share = (acceleration > sim_vsp_threshold || speed > sim_vsp_speed) ? 1.0 : sim_vsp_share;
    sim_store(SIM_ROOT_VELOCITY, first, velocity);
    uint m = SIM_MOTION_VEC4S * strand;
    sim_motion[m] = vec4(turn[0], 0.0);
    sim_motion[m + 1u] = vec4(turn[1], 0.0);
    sim_motion[m + 2u] = vec4(turn[2], 0.0);
    sim_motion[m + 3u] = vec4(root_before, share);
    sim_motion[m + 4u] = vec4(root_after, 0.0);
    sim_motion[m + 5u] = vec4(frame_after[0], 0.0);
    sim_motion[m + 6u] = vec4(frame_after[1], 0.0);
    sim_motion[m + 7u] = vec4(frame_after[2], 0.0);
}
