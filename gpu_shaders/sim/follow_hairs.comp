// The follow hairs' second pass (hair.FollowMap.follow): each follow vertex at its guide's
// vertex plus its rest offset turned into that vertex's frame (guide_frames.comp). One follow
// vertex per thread.
#include "sim/sim_common.glsl"

layout(local_size_x = HP_SIM_ITEM_GROUP) in;

// Per guide vertex: its frame's three columns, w its position's x, y, z (guide_frames.comp).
layout(std430, binding = HP_SIM_SSBO_FOLLOW_FRAMES) readonly buffer SimFollowFrames { vec4 sim_follow_frames[]; };
// Per follow hair: its guide.
layout(std430, binding = HP_SIM_SSBO_FOLLOW_GUIDES) readonly buffer SimFollowGuides { uint sim_follow_guide[]; };
// Per follow vertex (f * n + j): its offset in the guide vertex's frame (w unused).
layout(std430, binding = HP_SIM_SSBO_FOLLOW_OFFSETS) readonly buffer SimFollowOffsets { vec4 sim_follow_offsets[]; };
// Per follow vertex: where it is now, 3 floats (the (F, n, 3) float32 array).
layout(std430, binding = HP_SIM_SSBO_FOLLOW_POINTS) writeonly buffer SimFollowPoints { float sim_follow_points[]; };

uniform uint sim_follow_vertex_count;   // F * n
uniform uint sim_guide_points;          // n

void main() {
    uint v = sim_group_index() * uint(HP_SIM_ITEM_GROUP) + gl_LocalInvocationID.x;
    if (v >= sim_follow_vertex_count) return;
    uint f = v / sim_guide_points;
    uint j = v - f * sim_guide_points;
    uint k = 3u * (sim_follow_guide[f] * sim_guide_points + j);
    vec4 x = sim_follow_frames[k], y = sim_follow_frames[k + 1u], z = sim_follow_frames[k + 2u];
    vec3 at = vec3(x.w, y.w, z.w) + mat3(x.xyz, y.xyz, z.xyz) * sim_follow_offsets[v].xyz;
    sim_follow_points[3u * v] = at.x;
    sim_follow_points[3u * v + 1u] = at.y;
    sim_follow_points[3u * v + 2u] = at.z;
}
