// Clears the density and tangent-tensor accumulators before a rebuild (no CPU upload).
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = 4, local_size_y = 4, local_size_z = 4) in;

void main() {
    ivec3 v = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(v, ivec3(hp_grid_n)))) return;
    imageStore(hp_density_image, v, uvec4(0u));
#ifdef HP_VOLUME_TANGENTS
    imageStore(hp_tensor_xx, v, ivec4(0));
    imageStore(hp_tensor_yy, v, ivec4(0));
    imageStore(hp_tensor_xy, v, ivec4(0));
    imageStore(hp_tensor_xz, v, ivec4(0));
    imageStore(hp_tensor_yz, v, ivec4(0));
#endif
}
