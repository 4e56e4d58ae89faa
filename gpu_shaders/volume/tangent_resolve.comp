// Principal tangent axis per occupied voxel from its accumulated structure tensor sum(t t^T)
// (vkhr voxelizes tangents for Kajiya-Kay in the volume). Walks the occupied-voxel list; empty
// voxels keep the zero the clear pass left. It is the tensor's last reader, so it zeroes it. Output: xyz unit axis (largest |component| made
// positive), w = lambda_max / trace (its Rayleigh quotient).
#define HP_VOLUME_ACCUMULATE 1
#define HP_VOLUME_TANGENTS 1
#include "volume/volume_common.glsl"

layout(local_size_x = HP_GROUP_VOLUME) in;
layout(rgba16f, binding = HP_IMAGE_VOLUME_TANGENT) uniform writeonly image3D hp_tangent_image;

// Eigenvector of the largest eigenvalue of a symmetric 3x3 m with trace 1, in closed form: the
// eigenvalue from the trigonometric solution of the characteristic cubic (Smith, CACM 1961),
// the vector as the longest cross product of two rows of m - lambda I. No iteration, so its
// cost does not depend on how isotropic the voxel is. Returns `fallback` when no single axis
// exists (an isotropic voxel, or a repeated largest eigenvalue).
vec3 principal_axis(mat3 m, vec3 fallback) {
    float q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    float off = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
    vec3 dq = vec3(m[0][0], m[1][1], m[2][2]) - q;
    float p2 = dot(dq, dq) + 2.0 * off;
    if (!(p2 > 1e-12)) return fallback;
    float p = sqrt(p2 / 6.0);
    float r = clamp(0.5 * determinant((m - mat3(q)) / p), -1.0, 1.0);
    float lambda = q + 2.0 * p * cos(acos(r) / 3.0);
    mat3 a = m - mat3(lambda);
    vec3 c01 = cross(a[0], a[1]);
    vec3 c02 = cross(a[0], a[2]);
    vec3 c12 = cross(a[1], a[2]);
    float d01 = dot(c01, c01), d02 = dot(c02, c02), d12 = dot(c12, c12);
    float best = max(d01, max(d02, d12));
    if (!(best > 1e-20)) return fallback;
    vec3 axis = d01 == best ? c01 : (d02 == best ? c02 : c12);
    return axis * inversesqrt(best);
}

void main() {
    ivec3 v;
    if (!walk_voxel(linear_invocation(uint(HP_GROUP_VOLUME)), v)) return;
    uint count = voxel_count(v);
    if (count == 0u) { imageStore(hp_tangent_image, v, vec4(0.0)); return; }
    float xx = float(accumulator_load(v, 1));
    float yy = float(accumulator_load(v, 2));
    float xy = float(accumulator_load(v, 3));
    float xz = float(accumulator_load(v, 4));
    float yz = float(accumulator_load(v, 5));
    tensor_clear(v);
    float trace = float(count) * HP_TENSOR_SCALE;
    float zz = trace - xx - yy;
    mat3 m = mat3(xx, xy, xz, xy, yy, yz, xz, yz, zz) * (1.0 / trace);
    // The fallback is the column with the largest diagonal: it lies in the dominant plane.
    vec3 column = xx >= yy && xx >= zz ? m[0] : (yy >= zz ? m[1] : m[2]);
    vec3 fallback = dot(column, column) > 1e-20 ? normalize(column) : vec3(0.0, 0.0, 1.0);
    vec3 x = principal_axis(m, fallback);
    vec3 a = abs(x);
    float big = a.x >= a.y && a.x >= a.z ? x.x : (a.y >= a.z ? x.y : x.z);
    if (big < 0.0) x = -x;
    imageStore(hp_tangent_image, v, vec4(x, clamp(dot(x, m * x), 0.0, 1.0)));
}
