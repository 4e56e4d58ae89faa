// Strand voxelization grid shared by the volume passes (vkhr, Jansson 2019: strand density
// volume by imageAtomicAdd). Grid coordinates g = (p - origin) * inv_voxel_size; voxel floor(g);
// the box [0, N]^3 is closed (g == N belongs to voxel N - 1).
#ifndef HP_VOLUME_COMMON_GLSL
#define HP_VOLUME_COMMON_GLSL

uniform vec3 hp_grid_origin;
uniform vec3 hp_grid_inv_voxel;   // 1 / voxel size, per axis
uniform int hp_grid_n;            // voxels per axis

// Fixed point of the tangent structure tensor: each unit tangent adds round(t t^T *
// HP_TENSOR_SCALE), a float define from render/shader_interface.py.

#if HP_TIER >= 43
#define HP_PRECISE precise
#else
#define HP_PRECISE
#endif

vec3 world_to_grid(vec3 p) {
    HP_PRECISE vec3 g = (p - hp_grid_origin) * hp_grid_inv_voxel;
    return g;
}

bool grid_contains(vec3 g) {
    float n = float(hp_grid_n);
    return all(greaterThanEqual(g, vec3(0.0))) && all(lessThanEqual(g, vec3(n)));
}

ivec3 grid_voxel(vec3 g) {
    return clamp(ivec3(floor(g)), ivec3(0), ivec3(hp_grid_n - 1));
}

#ifdef HP_VOLUME_ACCUMULATE
#include "volume/voxel_list.glsl"

// Linear invocation index of a 1-D dispatch split over x and y (x is capped at 65535 groups).
uint linear_invocation(uint local_size) {
    return (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * local_size
           + gl_LocalInvocationIndex;
}

// The accumulators: one SSBO of ints, voxel after voxel (x fastest), each voxel's components
// side by side -- 0 the strand count, then (with tangents) the tensor's xx, yy, xy, xz, yz.
// Side by side, a sample's six atomics hit one cache line; on llvmpipe an SSBO atomic also
// costs a sixth of an r32i image atomic on six separate images (8 vs 52 ns, measured).
#ifdef HP_VOLUME_TANGENTS
#define HP_ACCUMULATOR_STRIDE uint(HP_ACCUMULATOR_COMPONENTS)
#else
#define HP_ACCUMULATOR_STRIDE 1u
#endif
layout(std430, binding = HP_SSBO_ACCUMULATORS) coherent buffer Accumulators { int hp_accumulators[]; };

uint accumulator_index(ivec3 v, int component) {
    uint n = uint(hp_grid_n);
    return ((uint(v.z) * n + uint(v.y)) * n + uint(v.x)) * HP_ACCUMULATOR_STRIDE + uint(component);
}

int accumulator_add(ivec3 v, int component, int value) {
    return atomicAdd(hp_accumulators[accumulator_index(v, component)], value);
}

int accumulator_load(ivec3 v, int component) {
    return hp_accumulators[accumulator_index(v, component)];
}

// The tensor components of voxel v (1..5) back to zero: the tangent resolve does this once it
// has read them, so the next frame's clear only has the count left to zero.
void tensor_clear(ivec3 v) {
#ifdef HP_VOLUME_TANGENTS
    uint first = accumulator_index(v, 1);
    for (uint c = 0u; c < 5u; ++c) hp_accumulators[first + c] = 0;
#endif
}

uint voxel_count(ivec3 v) {
    return uint(accumulator_load(v, 0));
}

// One strand (point or segment) in voxel v with unit tangent axis t. The tangent goes in as
// its outer product t t^T, which is the same for t and -t: strands running opposite ways
// through a voxel add up instead of cancelling, and the sum is order independent.
// zz is not stored: trace(t t^T) = 1, so zz = count * SCALE - xx - yy.
// The voxel's first sample puts it on the occupied-voxel list. A sample stands for
// hp_sample_weight strands (a far object voxelizes every k-th strand with weight k).
//
// Samples are merged into runs: consecutive samples of one invocation in the same voxel (the
// end of one segment and the start of the next always are) sum in registers and reach the
// voxel as one atomic add per component when the run ends (flush_run). The sums are integers,
// so the grid is bit-identical to adding every sample on its own, with fewer atomics -- and the
// atomics are what a rebuild costs.
uniform int hp_sample_weight;

ivec3 hp_run_voxel = ivec3(-1);
int hp_run_count = 0;
ivec4 hp_run_tensor = ivec4(0);   // xx, yy, xy, xz
int hp_run_tensor_yz = 0;

void add_tensor_component(ivec3 v, int component, int value) {
    if (value != 0) accumulator_add(v, component, value);
}

void flush_run() {
    if (hp_run_count == 0) return;
    ivec3 v = hp_run_voxel;
    if (accumulator_add(v, 0, hp_run_count) == 0) list_append(v);
#ifdef HP_VOLUME_TANGENTS
    add_tensor_component(v, 1, hp_run_tensor.x);
    add_tensor_component(v, 2, hp_run_tensor.y);
    add_tensor_component(v, 3, hp_run_tensor.z);
    add_tensor_component(v, 4, hp_run_tensor.w);
    add_tensor_component(v, 5, hp_run_tensor_yz);
#endif
    hp_run_count = 0;
    hp_run_tensor = ivec4(0);
    hp_run_tensor_yz = 0;
}

void accumulate_voxel(ivec3 v, vec3 t) {
    if (v != hp_run_voxel) {
        flush_run();
        hp_run_voxel = v;
    }
    int w = max(hp_sample_weight, 1);
    hp_run_count += w;
#ifdef HP_VOLUME_TANGENTS
    vec3 q = t * HP_TENSOR_SCALE;
    hp_run_tensor += w * ivec4(round(vec4(t.x * q.x, t.y * q.y, t.x * q.y, t.x * q.z)));
    hp_run_tensor_yz += w * int(round(t.y * q.z));
#endif
}

// The segments one voxelize invocation walks: a chunk of consecutive ones, so a strand's
// runs continue from segment to segment (the host dispatches ceil(count / per_invocation)).
uniform uint hp_segment_count;
uniform uint hp_segments_per_invocation;

uvec2 invocation_segments(uint local_size) {
    uint per = max(hp_segments_per_invocation, 1u);
    uint first = linear_invocation(local_size) * per;
    return uvec2(min(first, hp_segment_count), min(first + per, hp_segment_count));
}
#endif

#endif
