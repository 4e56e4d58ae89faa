// Vertex-based strand voxelization (vkhr, Jansson 2019): bin every point into its voxel.
// Fast; misses voxels a segment crosses between its points (the 3^3 filter closes gaps).
// Walks the segment list like the segment method, so both voxelize the same strand subset:
// a segment bins its first point, and the strand's last segment its tip as well.
#define HP_VOLUME_ACCUMULATE 1
#include "common/strand_layout.glsl"
#include "common/math.glsl"
#include "volume/volume_common.glsl"
#include "volume/strand_tangent.glsl"

layout(local_size_x = HP_GROUP_VOLUME) in;

void bin_point(int i) {
    vec3 g = world_to_grid(point_position(i).xyz);
    if (grid_contains(g)) accumulate_voxel(grid_voxel(g), strand_point_tangent(i));
}

void main() {
    uvec2 range = invocation_segments(uint(HP_GROUP_VOLUME));
    for (uint s = range.x; s < range.y; ++s) {
        int first = segment_first_point(int(s));
        bin_point(first);
        if (point_is_tip(first + 1)) bin_point(first + 1);
    }
    flush_run();
}
