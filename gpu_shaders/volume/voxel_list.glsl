// The occupied-voxel list: every voxel that received its first strand sample this frame, appended
// by the voxelize pass. The passes that only care about occupied voxels (clearing the next
// frame's accumulators, the tangent resolve, the unfiltered copy) walk it instead of all N^3
// voxels, so a rebuild costs what the hair occupies (a few percent of the grid), not the grid.
// When the list is full (count > capacity) or the host asks for it (hp_list_dense), a walk
// visits every voxel instead: the result is the same, only slower.
#ifndef HP_VOLUME_VOXEL_LIST_GLSL
#define HP_VOLUME_VOXEL_LIST_GLSL

// The header, HP_VOXEL_LIST_HEADER (addon/render/shader_interface.py VOXEL_LIST_HEADER, which
// the host writes and reads by): uint hp_list_groups[3], the indirect dispatch size of a walk
// (written by voxel_list_dispatch); uint hp_list_count, the voxels appended this frame (may
// exceed the capacity).
layout(std430, binding = HP_SSBO_VOXEL_LIST) coherent buffer VoxelList {
    HP_VOXEL_LIST_HEADER
    uint hp_list_voxels[];      // x | y << HP_VOXEL_CODE_BITS | z << 2 HP_VOXEL_CODE_BITS
};
uniform uint hp_list_capacity;
uniform int hp_list_dense;

bool walk_every_voxel() {
    return hp_list_dense != 0 || hp_list_count > hp_list_capacity;
}

uint walk_length() {
    uint n = uint(hp_grid_n);
    return walk_every_voxel() ? n * n * n : hp_list_count;
}

// The i-th voxel of a walk (false past its end).
bool walk_voxel(uint i, out ivec3 v) {
    v = ivec3(0);
    if (i >= walk_length()) return false;
    uint n = uint(hp_grid_n);
    if (walk_every_voxel()) {
        v = ivec3(int(i % n), int((i / n) % n), int(i / (n * n)));
    } else {
        uint code = hp_list_voxels[i];
        uint mask = (1u << HP_VOXEL_CODE_BITS) - 1u;
        v = ivec3(int(code & mask), int((code >> HP_VOXEL_CODE_BITS) & mask), int(code >> (2 * HP_VOXEL_CODE_BITS)));
    }
    return true;
}

void list_append(ivec3 v) {
    uint slot = atomicAdd(hp_list_count, 1u);
    if (slot < hp_list_capacity) {
        hp_list_voxels[slot] = uint(v.x) | (uint(v.y) << HP_VOXEL_CODE_BITS) | (uint(v.z) << (2 * HP_VOXEL_CODE_BITS));
    }
}

#endif
