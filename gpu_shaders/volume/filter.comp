// 3^3 mean or max filter of the raw strand density (vkhr: closes the gaps vertex-based
// voxelization leaves). HP_FILTER_NONE copies (walking the occupied-voxel list: everything else
// is already zero), HP_FILTER_MEAN means (outside voxels count as 0), HP_FILTER_MAX takes the
// max (those two walk every voxel).
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = HP_GROUP_VOLUME) in;
layout(r16f, binding = HP_IMAGE_VOLUME_FILTERED) uniform writeonly image3D hp_filtered_image;
uniform int hp_filter_mode;

void main() {
    ivec3 v;
    if (!walk_voxel(linear_invocation(uint(HP_GROUP_VOLUME)), v)) return;
    float result;
    if (hp_filter_mode == HP_FILTER_NONE) {
        result = float(voxel_count(v));
    } else {
        float sum = 0.0;
        uint best = 0u;
        for (int z = -1; z <= 1; ++z)
        for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x) {
            ivec3 w = v + ivec3(x, y, z);
            if (any(lessThan(w, ivec3(0))) || any(greaterThanEqual(w, ivec3(hp_grid_n)))) continue;
            uint c = voxel_count(w);
            sum += float(c);
            best = max(best, c);
        }
        result = hp_filter_mode == HP_FILTER_MEAN ? sum / 27.0 : float(best);
    }
    imageStore(hp_filtered_image, v, vec4(min(result, 65000.0)));
}
