// Min/max mip chain of the filtered density for empty-space skipping (vkhr's "hierarchical
// spatial enumeration"). Level 1 cell b covers voxels [2b, 2b+2) and reduces over [2b-1, 2b+2]:
// the one-voxel apron holds every voxel a trilinear sample inside the block reads, so
// max < threshold means no sample in the block can reach it. Level k > 1 reduces 2^3 cells of
// level k - 1. Storage: one vec2(min, max) per cell, levels packed one after another.
#include "volume/volume_common.glsl"

layout(local_size_x = HP_GROUP_MIP, local_size_y = HP_GROUP_MIP, local_size_z = HP_GROUP_MIP) in;
layout(std430, binding = HP_SSBO_VOLUME_MIP) buffer VolumeMip { vec2 hp_mip[]; };
layout(r16f, binding = HP_IMAGE_VOLUME_FILTERED) uniform readonly image3D hp_filtered_image;
uniform int hp_mip_level;       // level being written (>= 1)
uniform int hp_mip_dst_offset;
uniform int hp_mip_dst_size;
uniform int hp_mip_src_offset;  // level - 1 (unused for level 1)
uniform int hp_mip_src_size;

void main() {
    ivec3 c = ivec3(gl_GlobalInvocationID);
    if (any(greaterThanEqual(c, ivec3(hp_mip_dst_size)))) return;
    float lo = 3.0e38, hi = 0.0;
    // Fixed trip counts (clamped at the grid's edge: a repeated voxel changes neither min nor
    // max), so the loops unroll instead of running data-dependent bounds.
    if (hp_mip_level == 1) {
        ivec3 base = 2 * c - 1;
        for (int z = 0; z < 4; ++z)
        for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) {
            ivec3 w = clamp(base + ivec3(x, y, z), ivec3(0), ivec3(hp_grid_n - 1));
            float d = imageLoad(hp_filtered_image, w).x;
            lo = min(lo, d);
            hi = max(hi, d);
        }
    } else {
        ivec3 base = 2 * c;
        for (int z = 0; z < 2; ++z)
        for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 2; ++x) {
            ivec3 w = min(base + ivec3(x, y, z), ivec3(hp_mip_src_size - 1));
            vec2 m = hp_mip[hp_mip_src_offset + (w.z * hp_mip_src_size + w.y) * hp_mip_src_size + w.x];
            lo = min(lo, m.x);
            hi = max(hi, m.y);
        }
    }
    hp_mip[hp_mip_dst_offset + (c.z * hp_mip_dst_size + c.y) * hp_mip_dst_size + c.x] = vec2(lo, hi);
}
