// Vertex-based strand voxelization (vkhr, Jansson 2019): bin every point into its voxel.
// Fast; misses voxels a segment crosses between its points (the 3^3 filter closes gaps).
#define HP_VOLUME_ACCUMULATE 1
#include "common/strand_layout.glsl"
#include "common/math.glsl"
#include "volume/volume_common.glsl"

layout(local_size_x = 64) in;
uniform uint hp_point_count;

void main() {
    uint i = linear_invocation(64u);
    if (i >= hp_point_count) return;
    vec3 g = world_to_grid(point_position(int(i)).xyz);
    if (!grid_contains(g)) return;
    vec3 t = safe_normalize(point_tangent(int(i)), vec3(0.0, 0.0, 1.0));
    accumulate_voxel(grid_voxel(g), t);
}
