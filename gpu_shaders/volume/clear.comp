// Zeroes what the last rebuild left -- the strand counts, the tangent field and the unfiltered
// copy -- at the voxels on its occupied-voxel list, so the next voxelize starts from an empty
// grid without touching all N^3 voxels. The tensor components were zeroed by the tangent
// resolve that read them; a walk of every voxel (new textures, or an overflowed list) clears
// them too, since new buffers and textures hold whatever the driver left there.
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = HP_GROUP_VOLUME) in;
#ifdef HP_VOLUME_TANGENTS
layout(rgba16f, binding = HP_IMAGE_VOLUME_TANGENT) uniform writeonly image3D hp_tangent_image;
#endif
layout(r16f, binding = HP_IMAGE_VOLUME_FILTERED) uniform writeonly image3D hp_filtered_image;

void main() {
    ivec3 v;
    if (!walk_voxel(linear_invocation(uint(HP_GROUP_VOLUME)), v)) return;
    hp_accumulators[accumulator_index(v, 0)] = 0;
    if (walk_every_voxel()) tensor_clear(v);
    imageStore(hp_filtered_image, v, vec4(0.0));
#ifdef HP_VOLUME_TANGENTS
    imageStore(hp_tangent_image, v, vec4(0.0));
#endif
}
