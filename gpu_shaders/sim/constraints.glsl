// 3.-5. step_strands.comp's shape and length constraints, iterated together
// (constraints.shape_and_lengths, whose docstring says why): SIM_PASSES passes, each the global
// shape pass (per vertex, HP_SIM_GLOBAL), a local shape pass (the first HP_SIM_LOCAL_ITERATIONS
// passes) and a length pass (the first HP_SIM_LENGTH_ITERATIONS): compliant lengths
// (HP_SIM_COMPLIANT_LENGTHS defined) by XPBD, lane i on segment i, even segments then odd;
// rigid ones by one SHAKE Newton step (shake.glsl), then, after the passes,
// HP_SIM_LENGTH_ITERATIONS projections onto the nearest point. The local shape pass and the
// SHAKE step are sequential along the strand: thread s runs slot s's (the lead), one after the
// other without a barrier between; the local pass moves the previous positions (s_q) by
// local_damping of its moves. The XPBD multipliers start at zero each substep: the global one
// and the lengths' in each lane's registers, the local one in s_lam. A barrier after each
// pass that the next reads from other threads; every thread reaches each. Included by
// step_strands.comp after its shared arrays (s_p, s_q, s_lam) and sync().
#ifndef HP_SIM_CONSTRAINTS_GLSL
#define HP_SIM_CONSTRAINTS_GLSL

uniform float sim_global_alpha;       // alpha / h^2 of the global stiffness (constraints.scaled_compliance)
uniform int sim_global_reach[HP_SIM_STRAND_LANES + 1];   // per vertex count n: vertices i < it are pulled
uniform float sim_local_alpha;        // and of the local stiffness
uniform float sim_length_alpha;       // and of the length stiffness (0: rigid)
uniform float sim_local_damping;      // the share of the local shape's moves taken from the velocity

// The lead thread's own rows (SHAKE's: row j of its strand at SIM_ROW(at, j)): in its registers
// for strands of up to 16 lanes, where the loops over them unroll (measured on llvmpipe: the
// bear's 4-vertex guides' step ~25% shorter than with the rows in shared memory), in shared
// memory past that, slot s's rows from s N (64-vertex strands' step ~40% longer from registers,
// and the program 3x slower to build).
const uint SIM_ROWS = SIM_LANES - 1u;              // the most segments of a strand
#if HP_SIM_STRAND_LANES <= 16
#define SIM_LEAD_ROWS(type, name) type name[HP_SIM_STRAND_LANES]
#define SIM_ROW(at, j) (j)
#else
#define SIM_LEAD_ROWS(type, name) shared type name[HP_SIM_GROUP_SIZE]
#define SIM_ROW(at, j) ((at) + (j))
#endif

#if HP_SIM_LOCAL_ITERATIONS > HP_SIM_LENGTH_ITERATIONS
const int SIM_PASSES = HP_SIM_LOCAL_ITERATIONS;
#elif HP_SIM_LENGTH_ITERATIONS > 0
const int SIM_PASSES = HP_SIM_LENGTH_ITERATIONS;
#else
const int SIM_PASSES = HP_SIM_GLOBAL;
#endif

// constraints.global_pass for lane i's vertex (toward `target`, the multiplier `lam`).
void global_pass(uint i, uint n, uint t, vec3 target, inout vec3 lam) {
    if (i > 0u && int(i) < sim_global_reach[n]) {
        vec3 x = s_p[t];
        vec3 dl = (-(x - target) - sim_global_alpha * lam) / (1.0 + sim_global_alpha);
        s_p[t] = x + dl;
        lam = lam + dl;
    }
}

#if HP_SIM_LOCAL
// constraints.local_pass on one strand from the root (its vertices from s_p[at], the strand
// record m's head-carried root frame): segment j's goal is its rest vector in the frame of
// segment j - 1 (the root frame for j = 0), the frame carried along; C = tip - goal, dl = (-C -
// a lam) / (w + a), w = 1 for the root segment (its tip alone moves) and 2 for the others (both
// ends move); segment j's multiplier at row j + 1 of s_lam. Then (constraints.shape_and_lengths)
// each vertex's previous position takes local_damping of its move over the pass, once the pass
// is done with it.
void local_pass(uint n, uint first, uint m, uint at) {
    mat3 frame = mat3(sim_motion[m + 5u].xyz, sim_motion[m + 6u].xyz, sim_motion[m + 7u].xyz);
    vec3 a = s_p[at];
    vec3 a_before = a;
    for (uint j = 0u; j + 1u < n; ++j) {
        vec3 goal = a + frame * sim_rest_segments[first + j].xyz;
        vec3 b = s_p[at + j + 1u];
        vec3 b_before = b;
        vec3 lam = s_lam[at + j + 1u];
        vec3 dl = (-(b - goal) - sim_local_alpha * lam) / ((j == 0u ? 1.0 : 2.0) + sim_local_alpha);
        b = b + dl;
        if (j > 0u) {
            a = a - dl;
            s_p[at + j] = a;
            s_q[at + j] = s_q[at + j] + sim_local_damping * (a - a_before);
        }
        s_p[at + j + 1u] = b;
        s_lam[at + j + 1u] = lam + dl;
        frame = sim_transported(frame, b - a);
        a = b;
        a_before = b_before;
    }
    if (n > 1u) s_q[at + n - 1u] = s_q[at + n - 1u] + sim_local_damping * (a - a_before);
}
#endif

// constraints.length_pass over the segments of one parity (lane i on segment i, i to i + 1, at
// thread t; `a` its compliance, `lam` its multiplier): dl = (-(|r| - rest) - a lam) / (w + a)
// along r's direction, w = 1 for the root segment (the root does not move) and 2 for the others.
void length_pass(uint i, uint n, uint first, uint parity, uint t, float a, inout float lam) {
    if (i + 1u < n && (i & 1u) == parity) {
        vec3 x = s_p[t];
        vec3 y = s_p[t + 1u];
        vec3 r = y - x;
        float len = sqrt(sim_dot(r, r));
        float rest = sim_rest_segments[first + i].w;
        float dl = (-(len - rest) - a * lam) / ((i == 0u ? 1.0 : 2.0) + a);
        lam = lam + dl;
        vec3 unit = sim_normalize(r, vec3(0.0, 0.0, 1.0));
        if (i > 0u) s_p[t] = x - dl * unit;
        s_p[t + 1u] = y + dl * unit;
    }
}

// Both parities, a barrier after each.
void length_passes(uint i, uint n, uint first, uint t, float a, inout float lam) {
    length_pass(i, n, first, 0u, t, a, lam);
    sync();
    length_pass(i, n, first, 1u, t, a, lam);
    sync();
}

#include "sim/shake.glsl"

// The lead thread's part of pass k on its strand (lead_n vertices from lead_first, its rows
// from lead_at, its motion record lead_m): the local shape pass, then a SHAKE step, no barrier
// between (only the lead touches its strand in either).
void lead_pass(int k, uint lead_n, uint lead_first, uint lead_at, uint lead_m) {
#if HP_SIM_SHAKE
    if (k == 0) shake_start(lead_n - 1u, lead_first, lead_at);   // from q before the local damping
#endif
#if HP_SIM_LOCAL
    if (k < HP_SIM_LOCAL_ITERATIONS) local_pass(lead_n, lead_first, lead_m, lead_at);
#endif
#if HP_SIM_SHAKE
    if (k < HP_SIM_LENGTH_ITERATIONS) shake_step(lead_n, lead_at);
#endif
}

// The constraints on the group's strands in s_p (every thread calls it: it holds barriers):
// lane i of an n-vertex strand at its thread t, pulled toward `target` (its vertex of the
// head-carried rest pose); the lead thread's strand as in lead_pass.
void shape_and_lengths(uint i, uint n, uint first, uint t, vec3 target, bool leads, uint lead_n, uint lead_first,
                       uint lead_m) {
    vec3 lam_global = vec3(0.0);
    float lam_length = 0.0;
    for (int k = 0; k < SIM_PASSES; ++k) {
#if HP_SIM_GLOBAL
        global_pass(i, n, t, target, lam_global);
        sync();
#endif
#if HP_SIM_LOCAL || HP_SIM_SHAKE
        if (k < HP_SIM_LOCAL_ITERATIONS || (HP_SIM_SHAKE == 1 && k < HP_SIM_LENGTH_ITERATIONS)) {
            if (leads) lead_pass(k, lead_n, lead_first, t * SIM_LANES, lead_m);
            sync();
        }
#endif
#if HP_SIM_LENGTH_ITERATIONS > 0 && !HP_SIM_SHAKE
        if (k < HP_SIM_LENGTH_ITERATIONS) length_passes(i, n, first, t, sim_length_alpha, lam_length);
#endif
    }
#if HP_SIM_SHAKE
    for (int k = 0; k < HP_SIM_LENGTH_ITERATIONS; ++k) length_passes(i, n, first, t, 0.0, lam_length);
#endif
}

#endif
