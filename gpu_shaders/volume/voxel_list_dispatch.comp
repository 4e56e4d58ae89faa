// Writes the indirect dispatch size that walks this frame's voxel list (64 voxels a group, the
// group count split over x and y to stay under the 65535 limit per axis).
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = 1) in;

void main() {
    uint groups = max((walk_length() + 63u) / 64u, 1u);
    uint x = min(groups, 65535u);
    hp_list_groups[0] = x;
    hp_list_groups[1] = (groups + x - 1u) / x;
    hp_list_groups[2] = 1u;
}
