// Writes the indirect dispatch size that walks this frame's voxel list (HP_GROUP_VOLUME voxels a
// group, the group count split over x and y to stay under HP_MAX_GROUPS_X per axis: the host's
// addon/gpu/dispatch.py dispatch_groups, on the GPU).
#define HP_VOLUME_ACCUMULATE 1
#include "volume/volume_common.glsl"

layout(local_size_x = 1) in;

void main() {
    uint local_size = uint(HP_GROUP_VOLUME);
    uint groups = max((walk_length() + local_size - 1u) / local_size, 1u);
    uint x = min(groups, uint(HP_MAX_GROUPS_X));
    hp_list_groups[0] = x;
    hp_list_groups[1] = (groups + x - 1u) / x;
    hp_list_groups[2] = 1u;
}
