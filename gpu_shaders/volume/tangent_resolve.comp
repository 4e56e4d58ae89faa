// Principal tangent axis per voxel from the accumulated structure tensor sum(t t^T): power
// iteration on the 3x3 symmetric matrix (vkhr voxelizes tangents for Kajiya-Kay in the volume).
// Output: xyz unit axis (largest |component| made positive), w = lambda_max / trace; 0 if empty.
#define HP_VOLUME_ACCUMULATE 1
#define HP_VOLUME_TANGENTS 1
#include "volume/volume_common.glsl"

layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;
layout(rgba16f, binding = 6) uniform writeonly image3D hp_tangent_image;

void main() {
    ivec3 v = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, ivec3(hp_grid_n)))) return;
    uint count = imageLoad(hp_density_image, v).x;
    if (count == 0u) { imageStore(hp_tangent_image, v, vec4(0.0)); return; }
    float xx = float(imageLoad(hp_tensor_xx, v).x);
    float yy = float(imageLoad(hp_tensor_yy, v).x);
    float xy = float(imageLoad(hp_tensor_xy, v).x);
    float xz = float(imageLoad(hp_tensor_xz, v).x);
    float yz = float(imageLoad(hp_tensor_yz, v).x);
    float trace = float(count) * HP_TENSOR_SCALE;
    float zz = trace - xx - yy;
    mat3 m = mat3(xx, xy, xz, xy, yy, yz, xz, yz, zz) * (1.0 / trace);
    // Start from the column with the largest diagonal: never orthogonal to the principal axis.
    vec3 x = xx >= yy && xx >= zz ? m[0] : (yy >= zz ? m[1] : m[2]);
    x = dot(x, x) > 1e-20 ? normalize(x) : vec3(0.0, 0.0, 1.0);
    for (int i = 0; i < 24; ++i) {
        vec3 y = m * x;
        float l2 = dot(y, y);
        if (!(l2 > 1e-30)) break;
        x = y * inversesqrt(l2);
    }
    vec3 a = abs(x);
    float big = a.x >= a.y && a.x >= a.z ? x.x : (a.y >= a.z ? x.y : x.z);
    if (big < 0.0) x = -x;
    float lambda = clamp(dot(x, m * x), 0.0, 1.0);
    imageStore(hp_tangent_image, v, vec4(x, lambda));
}
