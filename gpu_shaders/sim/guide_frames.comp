// The follow hairs' first pass: each guide's vertex frames now (hair.vertex_frames), carried
// from its head-carried root frame (reference.head_root_frames) along its current positions,
// each written with the vertex's position (follow_hairs.comp reads the two together). One
// guide per thread (the carry is sequential along the strand); all guides of one vertex count.
#include "sim/sim_common.glsl"

layout(local_size_x = HP_SIM_ITEM_GROUP) in;

// Per guide: the rotation targets' first two points (root, second), 6 floats.
layout(std430, binding = HP_SIM_SSBO_FOLLOW_ROOTS) readonly buffer SimFollowRoots { float sim_follow_roots[]; };
// Per guide vertex (g * n + j): its frame's three columns, w the position's x, y, z.
layout(std430, binding = HP_SIM_SSBO_FOLLOW_FRAMES) writeonly buffer SimFollowFrames { vec4 sim_follow_frames[]; };

uniform uint sim_guide_count;
uniform uint sim_guide_points;     // n, every guide's
uniform mat3 sim_rotation;         // the head's

void write_vertex(uint k, mat3 frame, vec3 at) {
    sim_follow_frames[k] = vec4(frame[0], at.x);
    sim_follow_frames[k + 1u] = vec4(frame[1], at.y);
    sim_follow_frames[k + 2u] = vec4(frame[2], at.z);
}

void main() {
    uint g = sim_group_index() * uint(HP_SIM_ITEM_GROUP) + gl_LocalInvocationID.x;
    if (g >= sim_guide_count) return;
    uint k = 6u * g;
    vec3 r0 = vec3(sim_follow_roots[k], sim_follow_roots[k + 1u], sim_follow_roots[k + 2u]);
    vec3 r1 = vec3(sim_follow_roots[k + 3u], sim_follow_roots[k + 4u], sim_follow_roots[k + 5u]);
    mat3 frame = sim_transported(sim_rotation * sim_rest_frame(g), r1 - r0);
    uint first = sim_offsets[g];
    uint n = sim_guide_points;
    vec3 a = sim_load(SIM_POSITIONS, first);
    uint out_base = 3u * g * n;
    for (uint j = 0u; j + 1u < n; ++j) {
        vec3 b = sim_load(SIM_POSITIONS, first + j + 1u);
        frame = sim_transported(frame, b - a);
        write_vertex(out_base + 3u * j, frame, a);
        a = b;
    }
    write_vertex(out_base + 3u * (n - 1u), frame, a);     // the tip takes its last segment's frame
}
