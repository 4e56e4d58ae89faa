// One substep of every strand: the stages of reference.substep in its order (see its
// docstring), after head_motion.comp has worked out the head's motion at each root. The
// TressFX layout: a work group of HP_SIM_GROUP_SIZE threads holds SIM_SLOTS = GROUP_SIZE / N
// strands of one padded size N (HP_SIM_STRAND_LANES, a power of two), slot s on threads
// s N .. s N + N - 1, lane i on vertex i (a strand of n <= N points idles N - n lanes; a slot
// past the dispatch's strand list, in its last group, writes nothing). gpu.py dispatches each
// padded size on its own program over its own part of the strand list. Per vertex: shock
// propagation, integration, collisions, speed limit; the shape and length constraints,
// iterated together (constraints.glsl: the global shape per vertex, the compliant length
// passes in parallel, even segments then odd); sequential from the root, thread s on slot s's
// strand (the group's strands in parallel), on the strands in shared memory: the local shape
// passes (they carry a frame along the strand), SHAKE's Newton steps on rigid lengths
// (shake.glsl) and the follow-the-leader pass. A barrier after each stage that reads
// neighbours; every thread reaches every barrier.
//
// The stages a step's parameters turn off are compiled out (HP_SIM_WIND, HP_SIM_GLOBAL,
// HP_SIM_LOCAL, HP_SIM_INEXTENSIBLE, HP_SIM_COLLIDE: 0 / 1; HP_SIM_LENGTH_ITERATIONS 0; SHAKE
// where HP_SIM_COMPLIANT_LENGTHS is defined: the length stiffness is below 1) and the
// iteration counts and the lane count are constants (HP_SIM_LOCAL_ITERATIONS,
// HP_SIM_LENGTH_ITERATIONS, HP_SIM_BACKTRACKS: the loops unroll; HP_SIM_STRAND_LANES: the slot
// and lane are a shift and a mask). On software GL that is most of the saving there is:
// llvmpipe runs a group as 8 SIMD batches of 8 lanes and every batch runs every instruction,
// whatever its lanes' masks (measured on Mesa 22.3), so a group costs the same however few of
// its lanes have a vertex -- the reason for packing short strands -- code that no lane needs
// still costs its time, and a loop costs more than its body unrolled (~20% of a substep here).
#include "sim/sim_common.glsl"
#include "sim/sim_step.glsl"

layout(local_size_x = HP_SIM_GROUP_SIZE) in;

const uint SIM_LANES = uint(HP_SIM_STRAND_LANES);                 // N: threads per strand
const uint SIM_SLOTS = uint(HP_SIM_GROUP_SIZE) / SIM_LANES;       // strands per group

// The strands of each padded size in turn (gpu.py); this dispatch's are sim_list_count
// entries from sim_list_first, group g's slot s the entry g SIM_SLOTS + s.
layout(std430, binding = HP_SIM_SSBO_STRAND_LIST) readonly buffer SimStrandList { uint sim_strand_list[]; };

// Per point: the rest vector of the segment it starts (in its parent segment's frame, the
// root frame for the first) and the segment's rest length.
layout(std430, binding = HP_SIM_SSBO_REST_SEGMENTS) readonly buffer SimRestSegments { vec4 sim_rest_segments[]; };
// The vertices the speed limit slowed (all substeps), reset by the host before each step.
layout(std430, binding = HP_SIM_SSBO_COUNTER) buffer SimCounter { uint sim_slowed; };
// Per point and collider: how deep the point is inside it in the rest pose
// (SimHair.collision_slack, (P, sim_slack_count)), which the collisions leave alone.
layout(std430, binding = HP_SIM_SSBO_SLACK) readonly buffer SimSlack { float sim_slack[]; };

uniform float sim_h2;                 // h * h
uniform float sim_keep;               // the share of the velocity a substep keeps (params.velocity_kept)
uniform vec3 sim_gravity;             // scene units / s^2
uniform vec3 sim_wind_direction;
uniform float sim_wind_turbulence;
uniform float sim_wind_scale;         // wind strength in scene units / s^2
uniform uvec3 sim_wind_seed;          // (seed * 3 + axis) mod 2^32
uniform uint sim_noise_step;          // step_index * substeps: this substep's noise is this + sim_substep
uniform float sim_ftl_damping;
uniform uint sim_slack_count;         // slack columns (0: none)
uniform float sim_max_move;           // max speed * h
uniform uint sim_list_first;          // this dispatch's first strand list entry
uniform uint sim_list_count;          // and its count (> 0)

// Slot s's vertex i at s N + i.
shared vec3 s_p[HP_SIM_GROUP_SIZE];            // positions, for the stages that read neighbours
#if HP_SIM_LENGTH_ITERATIONS > 0 && !defined(HP_SIM_COMPLIANT_LENGTHS)
#define HP_SIM_SHAKE 1
#else
#define HP_SIM_SHAKE 0
#endif
#if HP_SIM_INEXTENSIBLE || HP_SIM_SHAKE || HP_SIM_LOCAL
#define HP_SIM_SHARED_Q 1
#else
#define HP_SIM_SHARED_Q 0
#endif
#if HP_SIM_SHARED_Q
// previous positions: SHAKE's directions; the local shape's damping and the FTL pass move them
shared vec3 s_q[HP_SIM_GROUP_SIZE];
#endif
#if HP_SIM_LOCAL
shared vec3 s_lam[HP_SIM_GROUP_SIZE];          // local shape's multiplier of the segment ending at the vertex
#endif
#if HP_SIM_WIND
shared vec3 s_shocked[HP_SIM_GROUP_SIZE];      // the wind's tangents read the shocked positions
#endif

void sync() {
    memoryBarrierShared();
    barrier();
}

#include "sim/constraints.glsl"
#include "sim/collide.glsl"

// The strand of this dispatch's list entry k (its last strand past the end: a slot without a
// strand computes a copy of that one and writes nothing).
uint list_strand(uint k) {
    return sim_strand_list[sim_list_first + min(k, sim_list_count - 1u)];
}

// 1. shock propagation: a share of the head's rigid motion (strand record m), to p and q alike.
void shock_propagation(inout vec3 p, inout vec3 q, uint m) {
    mat3 turn = mat3(sim_motion[m].xyz, sim_motion[m + 1u].xyz, sim_motion[m + 2u].xyz);
    vec4 root_before = sim_motion[m + 3u];             // w: the shock's share
    vec3 root_after = sim_motion[m + 4u].xyz;
    float share = root_before.w;
    p = p + share * ((turn * (p - root_before.xyz) + root_after) - p);
    q = q + share * ((turn * (q - root_before.xyz) + root_after) - q);
}

// 2. for one vertex after shock propagation (p, q): Verlet integration with gravity and the
// wind's part across the segment into the vertex, the root pinned to the scalp; returns the
// moved position, q becomes the previous one.
vec3 integrated(vec3 p, inout vec3 q, uint i, uint first, vec3 root_before, vec3 root_after, uint at) {
    vec3 acc = sim_gravity;
#if HP_SIM_WIND
    if (i > 0u) {
        vec3 gust = sim_wind_direction + sim_wind_turbulence
            * sim_wind_noise(first, sim_wind_seed, sim_noise_step + sim_substep);
        vec3 wind = gust * sim_wind_scale;
        vec3 tangent = sim_normalize(p - s_shocked[at + i - 1u], vec3(0.0, 0.0, 1.0));
        acc = acc + (wind - sim_dot(tangent, wind) * tangent);
    }
#endif
    vec3 moved = (p + sim_keep * (p - q)) + acc * sim_h2;
    q = p;
    if (i == 0u) {                                      // the root, pinned to the scalp
        moved = root_after;
        q = root_before;
    }
    return moved;
}

#if HP_SIM_INEXTENSIBLE
// 5b. one follow-the-leader pass on one strand from the root: each vertex onto its rest length
// from its parent; the parent's previous position takes ftl_damping of the child's move (DFTL)
void follow_the_leader(uint n, uint first, uint at) {
    vec3 a = s_p[at];
    vec3 direction = sim_normalize(s_p[at + 1u] - a, vec3(0.0, 0.0, 1.0));
    for (uint j = 0u; j + 1u < n; ++j) {
        vec3 b = s_p[at + j + 1u];
        direction = sim_normalize(b - a, direction);
        float len = sim_rest_segments[first + j].w;
        vec3 placed = a + direction * len;
        if (j > 0u) s_q[at + j] = s_q[at + j] + sim_ftl_damping * (placed - b);
        s_p[at + j + 1u] = placed;
        a = placed;
    }
}
#endif

// 7. speed limit: a faster vertex loses the excess (its previous position moves up); then the
// vertex to the state.
void store_limited(vec3 p, vec3 q, bool live, uint point) {
    vec3 v = p - q;
    float speed = sqrt(sim_dot(v, v));
    if (live && speed > sim_max_move) {
        q = p - v * (sim_max_move / max(speed, 1e-30));
        atomicAdd(sim_slowed, 1u);
    }
    if (live) {
        sim_store(SIM_POSITIONS, point, p);
        sim_store(SIM_PREVIOUS, point, q);
    }
}

void main() {
    uint entry = sim_group_index() * SIM_SLOTS;        // the group's first strand list entry
    if (entry >= sim_list_count) return;               // the whole group: before any barrier
    uint t = gl_LocalInvocationID.x;
    uint i = t % SIM_LANES;                            // the lane: vertex i of the slot's strand
    uint at = t - i;                                   // the slot's vertex 0 in shared memory
    uint strand = list_strand(entry + t / SIM_LANES);
    uint first = sim_offsets[strand];
    uint n = sim_offsets[strand + 1u] - first;
    bool live = entry + t / SIM_LANES < sim_list_count && i < n;
    uint point = first + min(i, n - 1u);               // lanes past the end read the tip, write nothing
    uint base = sim_substep_base();
    uint m = SIM_MOTION_VEC4S * strand;
    // The sequential stages: thread s < SIM_SLOTS runs slot s's strand, which packs them into the
    // group's first SIMD batches (in lane 0 of each slot they would cost every batch of the
    // group their whole loop; a batch with no lane left in a loop leaves it after one pass:
    // the bear's 4-vertex guides step ~10% faster, the ponytail's 16 ~30%). Past SIM_SLOTS
    // ``lead`` is never used.
    uint lead = list_strand(entry + t);
    uint lead_first = sim_offsets[lead];
    uint lead_n = sim_offsets[lead + 1u] - lead_first;
    bool leads = t < SIM_SLOTS;

    vec3 p = sim_load(SIM_POSITIONS, point);
    vec3 q = sim_load(SIM_PREVIOUS, point);
    shock_propagation(p, q, m);
#if HP_SIM_WIND
    s_shocked[t] = p;                                  // the wind's tangents read the parent's
    sync();
#endif
    s_p[t] = integrated(p, q, i, first, sim_motion[m + 3u].xyz, sim_motion[m + 4u].xyz, at);
#if HP_SIM_SHARED_Q
    s_q[t] = q;
#endif
#if HP_SIM_LOCAL
    s_lam[t] = vec3(0.0);
#endif
    sync();
    vec4 lerp = sim_substeps[base + 6u];               // 3.-5. (constraints.glsl)
    shape_and_lengths(i, n, first, t, sim_target_point(point, lerp.y, lerp.w), leads, lead_n, lead_first,
                      SIM_MOTION_VEC4S * lead);
#if HP_SIM_SHARED_Q
    q = s_q[t];
#endif
    p = s_p[t];
#if HP_SIM_COLLIDE
    if (i > 0u) p = sim_collide(p, q, point, base, sim_slack_count);   // 6. (collide.glsl)
#endif
#if HP_SIM_INEXTENSIBLE
    s_p[t] = p;                                        // each thread its own vertex: read above
    sync();
    if (leads) follow_the_leader(lead_n, lead_first, t * SIM_LANES);
    sync();
    q = s_q[t];
    p = s_p[t];
#if HP_SIM_COLLIDE
    if (i > 0u) p = sim_collide(p, q, point, base, sim_slack_count);   // 6. again after the FTL pass
#endif
#endif
    store_limited(p, q, live, point);
}
