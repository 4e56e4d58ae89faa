// Zeroes what the last rebuild wrote -- the accumulators, the tangent field and the unfiltered
// copy -- at the voxels on its occupied-voxel list (every voxel on the first frame or after an
// overflow), so the next voxelize starts from an empty grid without touching all N^3 voxels.
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = 64) in;
#ifdef HP_VOLUME_TANGENTS
layout(rgba16f, binding = 6) uniform writeonly image3D hp_tangent_image;
#endif
layout(r16f, binding = 7) uniform writeonly image3D hp_filtered_image;

void main() {
    ivec3 v;
    if (!walk_voxel(linear_invocation(64u), v)) return;
    accumulator_clear(v);
    imageStore(hp_filtered_image, v, vec4(0.0));
#ifdef HP_VOLUME_TANGENTS
    imageStore(hp_tangent_image, v, vec4(0.0));
#endif
}
