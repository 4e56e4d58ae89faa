// Strand voxelization grid shared by the volume passes (vkhr, Jansson 2019: strand density
// volume by imageAtomicAdd). Grid coordinates g = (p - origin) * inv_voxel_size; voxel floor(g);
// the box [0, N]^3 is closed (g == N belongs to voxel N - 1).
#ifndef HP_VOLUME_COMMON_GLSL
#define HP_VOLUME_COMMON_GLSL

uniform vec3 hp_grid_origin;
uniform vec3 hp_grid_inv_voxel;   // 1 / voxel size, per axis
uniform int hp_grid_n;            // voxels per axis

// Fixed point of the tangent structure tensor: each unit tangent adds round(t t^T * SCALE).
#define HP_TENSOR_SCALE 1024.0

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

// The accumulators: one r32i image per component -- 0 the strand count, then (with tangents)
// the tensor's xx, yy, xy, xz, yz.
layout(r32i, binding = 0) uniform coherent iimage3D hp_accumulator0;
#ifdef HP_VOLUME_TANGENTS
layout(r32i, binding = 1) uniform coherent iimage3D hp_accumulator1;
layout(r32i, binding = 2) uniform coherent iimage3D hp_accumulator2;
layout(r32i, binding = 3) uniform coherent iimage3D hp_accumulator3;
layout(r32i, binding = 4) uniform coherent iimage3D hp_accumulator4;
layout(r32i, binding = 5) uniform coherent iimage3D hp_accumulator5;
#endif

// Called with literal components, so the image choice folds away at compile time.
int accumulator_add(ivec3 v, int component, int value) {
#ifdef HP_VOLUME_TANGENTS
    if (component == 1) return imageAtomicAdd(hp_accumulator1, v, value);
    if (component == 2) return imageAtomicAdd(hp_accumulator2, v, value);
    if (component == 3) return imageAtomicAdd(hp_accumulator3, v, value);
    if (component == 4) return imageAtomicAdd(hp_accumulator4, v, value);
    if (component == 5) return imageAtomicAdd(hp_accumulator5, v, value);
#endif
    return imageAtomicAdd(hp_accumulator0, v, value);
}

int accumulator_load(ivec3 v, int component) {
#ifdef HP_VOLUME_TANGENTS
    if (component == 1) return imageLoad(hp_accumulator1, v).x;
    if (component == 2) return imageLoad(hp_accumulator2, v).x;
    if (component == 3) return imageLoad(hp_accumulator3, v).x;
    if (component == 4) return imageLoad(hp_accumulator4, v).x;
    if (component == 5) return imageLoad(hp_accumulator5, v).x;
#endif
    return imageLoad(hp_accumulator0, v).x;
}

// The tensor components of voxel v (1..5) back to zero: the tangent resolve does this once it
// has read them, so the next frame's clear only has the count left to zero.
void tensor_clear(ivec3 v) {
#ifdef HP_VOLUME_TANGENTS
    imageStore(hp_accumulator1, v, ivec4(0));
    imageStore(hp_accumulator2, v, ivec4(0));
    imageStore(hp_accumulator3, v, ivec4(0));
    imageStore(hp_accumulator4, v, ivec4(0));
    imageStore(hp_accumulator5, v, ivec4(0));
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
uniform int hp_sample_weight;

void accumulate_voxel(ivec3 v, vec3 t) {
    int w = max(hp_sample_weight, 1);
    if (accumulator_add(v, 0, w) == 0) list_append(v);
#ifdef HP_VOLUME_TANGENTS
    vec3 q = t * HP_TENSOR_SCALE;
    accumulator_add(v, 1, w * int(round(t.x * q.x)));
    accumulator_add(v, 2, w * int(round(t.y * q.y)));
    accumulator_add(v, 3, w * int(round(t.x * q.y)));
    accumulator_add(v, 4, w * int(round(t.x * q.z)));
    accumulator_add(v, 5, w * int(round(t.y * q.z)));
#endif
}
#endif

#endif
