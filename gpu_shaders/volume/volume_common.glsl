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

layout(r32ui, binding = 0) uniform coherent uimage3D hp_density_image;
#ifdef HP_VOLUME_TANGENTS
layout(r32i, binding = 1) uniform coherent iimage3D hp_tensor_xx;
layout(r32i, binding = 2) uniform coherent iimage3D hp_tensor_yy;
layout(r32i, binding = 3) uniform coherent iimage3D hp_tensor_xy;
layout(r32i, binding = 4) uniform coherent iimage3D hp_tensor_xz;
layout(r32i, binding = 5) uniform coherent iimage3D hp_tensor_yz;
#endif

// One strand (point or segment) in voxel v with unit tangent axis t. The tangent goes in as
// its outer product t t^T, which is the same for t and -t: strands running opposite ways
// through a voxel add up instead of cancelling, and the sum is order independent.
// zz is not stored: trace(t t^T) = 1, so zz = count * SCALE - xx - yy.
// The voxel's first sample puts it on the occupied-voxel list.
void accumulate_voxel(ivec3 v, vec3 t) {
    if (imageAtomicAdd(hp_density_image, v, 1u) == 0u) list_append(v);
#ifdef HP_VOLUME_TANGENTS
    imageAtomicAdd(hp_tensor_xx, v, int(round(t.x * t.x * HP_TENSOR_SCALE)));
    imageAtomicAdd(hp_tensor_yy, v, int(round(t.y * t.y * HP_TENSOR_SCALE)));
    imageAtomicAdd(hp_tensor_xy, v, int(round(t.x * t.y * HP_TENSOR_SCALE)));
    imageAtomicAdd(hp_tensor_xz, v, int(round(t.x * t.z * HP_TENSOR_SCALE)));
    imageAtomicAdd(hp_tensor_yz, v, int(round(t.y * t.z * HP_TENSOR_SCALE)));
#endif
}
#endif

#endif
