// One substep of every strand: the stages of reference.substep in its order (see its
// docstring), after head_motion.comp has worked out the head's motion at each root. The
// TressFX layout: a work group of HP_SIM_GROUP_SIZE threads holds SIM_SLOTS = GROUP_SIZE / N
// strands of one padded size N (HP_SIM_STRAND_LANES, a power of two), slot s on threads
// s N .. s N + N - 1, lane i on vertex i (a strand of n <= N points idles N - n lanes; a slot
// past the dispatch's strand list, in its last group, writes nothing). gpu.py dispatches each
// padded size on its own program over its own part of the strand list. Per vertex: shock
// propagation, integration, global shape, collisions, speed limit; sequential from the root,
// thread s on slot s's strand (the group's strands in parallel), on the strands in shared
// memory: local shape (it carries a frame along the strand) and the follow-the-leader pass; in
// parallel, even segments then odd, a barrier after each: lengths. Every thread reaches every
// barrier.
//
// The stages a step's parameters turn off are compiled out (HP_SIM_WIND, HP_SIM_GLOBAL,
// HP_SIM_LOCAL, HP_SIM_INEXTENSIBLE, HP_SIM_COLLIDE: 0 / 1) and the iteration counts and the
// lane count are constants (HP_SIM_LOCAL_ITERATIONS, HP_SIM_LENGTH_ITERATIONS: the loops
// unroll; HP_SIM_STRAND_LANES: the slot and lane are a shift and a mask). On software GL that
// is most of the saving there is: llvmpipe runs a group as 8 SIMD batches of 8 lanes and every
// batch runs every instruction, whatever its lanes' masks (measured on Mesa 22.3), so a group
// costs the same however few of its lanes have a vertex -- the reason for packing short
// strands -- code that no lane needs still costs its time, and a loop costs more than its body
// unrolled (~20% of a substep here).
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
uniform float sim_keep;               // 1 - damping
uniform vec3 sim_gravity;             // scene units / s^2
uniform float sim_global_stiffness;
uniform int sim_global_reach[HP_SIM_STRAND_LANES + 1];   // per vertex count n: vertices i < it are pulled
uniform float sim_local_stiffness;
uniform float sim_length_stiffness;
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
#if HP_SIM_INEXTENSIBLE
shared vec3 s_q[HP_SIM_GROUP_SIZE];            // previous positions: the FTL pass moves parents'
#endif
#if HP_SIM_WIND
shared vec3 s_shocked[HP_SIM_GROUP_SIZE];      // the wind's tangents read the shocked positions
#endif

// reference.kept_length: the point of the circle where the sphere (centre, radius) meets the
// sphere of `len` about `anchor`, nearest x; `pushed` where they do not meet.
vec3 kept_length(vec3 pushed, vec3 x, vec3 centre, float radius, vec3 anchor, float len) {
    vec3 u = centre - anchor;
    float d = sqrt(dot(u, u));
    bool ok = d > 1e-12;
    float along = ok ? (d * d + len * len - radius * radius) / (2.0 * d) : 0.0;
    float h2 = len * len - along * along;
    if (!(ok && h2 >= 0.0 && abs(along) <= len)) return pushed;
    vec3 axis = sim_normalize(u, vec3(0.0, 0.0, 1.0));
    vec3 off = x - anchor;
    vec3 side = sim_normalize(off - dot(off, axis) * axis, sim_any_perpendicular(axis));
    return anchor + along * axis + sqrt(max(h2, 0.0)) * side;
}

// reference.collide_points for one point: pushed out of each collider of the substep to its
// radius less the point's rest-pose slack for it; with keep (the FTL pass) onto the surface
// still `len` from `anchor` where it can be.
vec3 collide_point_from(vec3 x, uint base, uint point, bool keep, vec3 anchor, float len) {
    for (uint c = 0u; c < sim_collider_count; ++c) {
        vec4 ar = sim_substeps[base + SIM_SUBSTEP_VEC4S + 2u * c];
        vec3 ca = ar.xyz;
        vec3 ab = sim_substeps[base + SIM_SUBSTEP_VEC4S + 2u * c + 1u].xyz - ca;
        float radius = c < sim_slack_count ? ar.w - sim_slack[point * sim_slack_count + c] : ar.w;
        float denom = dot(ab, ab);
        float t = denom > 1e-20 ? clamp(dot(x - ca, ab) / denom, 0.0, 1.0) : 0.0;
        vec3 closest = ca + t * ab;
        vec3 d = x - closest;
        vec3 pushed = closest + sim_normalize(d, vec3(0.0, 0.0, 1.0)) * radius;
        if (keep) pushed = kept_length(pushed, x, closest, radius, anchor, len);
        x = sqrt(dot(d, d)) < radius ? pushed : x;
    }
    return x;
}

vec3 collide_point(vec3 x, uint base, uint point) {
    return collide_point_from(x, base, point, false, vec3(0.0), 0.0);
}

void sync() {
    memoryBarrierShared();
    barrier();
}

// The strand of this dispatch's list entry k (its last strand past the end: a slot without a
// strand computes a copy of that one and writes nothing).
uint list_strand(uint k) {
    return sim_strand_list[sim_list_first + min(k, sim_list_count - 1u)];
}

// 2. and 3. for one vertex after shock propagation (p, q): Verlet integration with gravity and
// the wind's part across the segment into the vertex, the root pinned to the scalp, then the
// global shape's pull near the root; returns the moved position, q becomes the previous one.
vec3 integrated(vec3 p, inout vec3 q, uint i, uint n, uint first, uint point, vec3 root_before, vec3 root_after,
                uint at) {
    vec3 acc = sim_gravity;
#if HP_SIM_WIND
    if (i > 0u) {
        vec3 gust = sim_wind_direction + sim_wind_turbulence
            * sim_wind_noise(first, sim_wind_seed, sim_noise_step + sim_substep);
        vec3 wind = gust * sim_wind_scale;
        vec3 tangent = sim_normalize(p - s_shocked[at + i - 1u], vec3(0.0, 0.0, 1.0));
        acc = acc + (wind - dot(tangent, wind) * tangent);
    }
#endif
    vec3 moved = (p + sim_keep * (p - q)) + acc * sim_h2;
    q = p;
    if (i == 0u) {                                      // the root, pinned to the scalp
        moved = root_after;
        q = root_before;
    }
#if HP_SIM_GLOBAL
    // 3. global shape: toward the rest pose carried by the head, near the root
    if (i > 0u && int(i) < sim_global_reach[n]) {
        vec4 lerp = sim_substeps[sim_substep_base() + 6u];
        moved = moved + sim_global_stiffness * (sim_target_point(point, lerp.y, lerp.w) - moved);
    }
#endif
    return moved;
}

// One length pass over the segments of one parity (lane i owns segment i, i to i + 1; the
// strand's vertices from s_p[at]).
void length_pass(uint i, uint n, uint first, uint parity, uint at) {
    if (i + 1u < n && (i & 1u) == parity) {
        vec3 a = s_p[at + i];
        vec3 b = s_p[at + i + 1u];
        vec3 d = b - a;
        float len = sqrt(dot(d, d));
        float rest = sim_rest_segments[first + i].w;
        float stretch = (len > SIM_EPS && len < 3.0e38) ? (len - rest) / len : 0.0;
        vec3 correction = (sim_length_stiffness * stretch) * d;
        if (i == 0u) {
            s_p[at + 1u] = b - correction;             // the root does not move
        } else {
            s_p[at + i] = a + 0.5 * correction;
            s_p[at + i + 1u] = b - 0.5 * correction;
        }
    }
}

#if HP_SIM_LOCAL
// 4. local shape on one strand, sequential from the root, the frame carried along.
void local_shape(uint n, uint first, uint m, uint at) {
    mat3 root_frame = mat3(sim_motion[m + 5u].xyz, sim_motion[m + 6u].xyz, sim_motion[m + 7u].xyz);
    for (int it = 0; it < HP_SIM_LOCAL_ITERATIONS; ++it) {
        mat3 frame = root_frame;
        vec3 a = s_p[at];
        for (uint j = 0u; j + 1u < n; ++j) {
            vec3 goal = a + frame * sim_rest_segments[first + j].xyz;
            vec3 b = s_p[at + j + 1u];
            vec3 correction = sim_local_stiffness * (goal - b);
            if (j == 0u) {
                b = b + correction;                    // the root segment moves its tip only
            } else {
                b = b + 0.5 * correction;
                a = a - 0.5 * correction;
                s_p[at + j] = a;
            }
            s_p[at + j + 1u] = b;
            frame = sim_transported(frame, b - a);
            a = b;
        }
    }
}
#endif

#if HP_SIM_INEXTENSIBLE
// 5b. one follow-the-leader pass on one strand from the root: each vertex onto its rest length
// from its parent, then (6.) out of the colliders, on their surface at that length where it
// can be; the parent's previous position takes ftl_damping of the child's move (DFTL)
void follow_the_leader(uint n, uint first, uint base, uint at) {
    vec3 a = s_p[at];
    vec3 direction = sim_normalize(s_p[at + 1u] - a, vec3(0.0, 0.0, 1.0));
    for (uint j = 0u; j + 1u < n; ++j) {
        vec3 b = s_p[at + j + 1u];
        direction = sim_normalize(b - a, direction);
        float len = sim_rest_segments[first + j].w;
        vec3 placed = a + direction * len;
#if HP_SIM_COLLIDE
        placed = collide_point_from(placed, base, first + j + 1u, true, a, len);
#endif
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
    float speed = sqrt(dot(v, v));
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

    // 1. shock propagation: a share of the head's rigid motion, to p and q alike
    mat3 turn = mat3(sim_motion[m].xyz, sim_motion[m + 1u].xyz, sim_motion[m + 2u].xyz);
    vec4 root_before = sim_motion[m + 3u];             // w: the shock's share
    vec3 root_after = sim_motion[m + 4u].xyz;
    float share = root_before.w;
    vec3 p = sim_load(SIM_POSITIONS, point);
    vec3 q = sim_load(SIM_PREVIOUS, point);
    p = p + share * ((turn * (p - root_before.xyz) + root_after) - p);
    q = q + share * ((turn * (q - root_before.xyz) + root_after) - q);
#if HP_SIM_WIND
    s_shocked[t] = p;                                  // the wind's tangents read the parent's
    sync();
#endif
    // 2. Verlet integration, 3. global shape
    s_p[t] = integrated(p, q, i, n, first, point, root_before.xyz, root_after, at);
#if HP_SIM_INEXTENSIBLE
    s_q[t] = q;
#endif
    sync();

#if HP_SIM_LOCAL
    if (leads) local_shape(lead_n, lead_first, SIM_MOTION_VEC4S * lead, t * SIM_LANES);
    sync();
#endif

    // 5. lengths: even segments then odd (no two share a vertex)
    for (int it = 0; it < HP_SIM_LENGTH_ITERATIONS; ++it) {
        length_pass(i, n, first, 0u, at);
        sync();
        length_pass(i, n, first, 1u, at);
        sync();
    }

#if HP_SIM_INEXTENSIBLE
    if (leads) follow_the_leader(lead_n, lead_first, base, t * SIM_LANES);
    sync();
    q = s_q[t];
    p = s_p[t];
#else
    p = s_p[t];
#if HP_SIM_COLLIDE
    // 6. collisions: every vertex but the root out of each sphere / capsule
    if (i > 0u) p = collide_point(p, base, point);
#endif
#endif
    store_limited(p, q, live, point);
}
