// Segment-based strand voxelization: a 3-D DDA (Amanatides & Woo, "A Fast Voxel Traversal
// Algorithm for Ray Tracing", Eurographics 1987) walks each segment, clipped to the grid, and
// counts every voxel its interior passes through once (vkhr, Jansson 2019; Kanzler et al. 2018).
// Conventions (mirrored exactly by addon/render/volume/cpu_reference.py):
//  - start voxel: the one the segment enters just after its first point (a point on a voxel face
//    moving toward -axis starts in the lower voxel); a segment lying in a face counts the voxel
//    above it; the max face belongs to voxel N - 1;
//  - ties (crossing an edge or corner exactly) step every tied axis at once, so voxels only
//    grazed at an edge or corner are not counted; a segment ending exactly on a face does not
//    enter the next voxel;
//  - a zero-length segment (or one touching the box in one point) counts the voxel of that point.
#define HP_VOLUME_ACCUMULATE 1
#include "common/strand_layout.glsl"
#include "common/math.glsl"
#include "volume/volume_common.glsl"
#include "volume/strand_tangent.glsl"

layout(local_size_x = HP_GROUP_VOLUME) in;

const float HP_NO_CROSSING = 3.0e38;

void voxelize_segment(uint s) {
    int first = segment_first_point(int(s));
    vec3 p0 = point_position(first).xyz;
    vec3 p1 = point_position(first + 1).xyz;
    precise vec3 g0 = world_to_grid(p0);
    precise vec3 g1 = world_to_grid(p1);
    precise vec3 d = g1 - g0;
    float n = float(hp_grid_n);
    vec3 t = safe_normalize(p1 - p0, vec3(0.0));
    if (t == vec3(0.0)) t = strand_point_tangent(first);   // only a zero-length segment reads it

    if (all(equal(d, vec3(0.0)))) {
        if (grid_contains(g0)) accumulate_voxel(grid_voxel(g0), t);
        return;
    }
    // Clip to the closed box [0, N]^3 (slabs).
    precise vec3 inv_d;
    float t0 = 0.0, t1 = 1.0;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            inv_d[a] = 0.0;
            if (g0[a] < 0.0 || g0[a] > n) return;
        } else {
            inv_d[a] = 1.0 / d[a];
            precise float ta = (0.0 - g0[a]) * inv_d[a];
            precise float tb = (n - g0[a]) * inv_d[a];
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
        }
    }
    if (t0 > t1) return;

    precise vec3 ps = g0 + d * t0;
    ivec3 v;
    ivec3 stp;
    vec3 t_max;
    for (int a = 0; a < 3; ++a) {
        if (d[a] > 0.0) { v[a] = int(floor(ps[a])); stp[a] = 1; }
        else if (d[a] < 0.0) { v[a] = int(ceil(ps[a])) - 1; stp[a] = -1; }
        else { v[a] = int(floor(ps[a])); stp[a] = 0; }
        v[a] = clamp(v[a], 0, hp_grid_n - 1);
    }
    for (int a = 0; a < 3; ++a) {
        precise float boundary = float(v[a] + (stp[a] > 0 ? 1 : 0));
        t_max[a] = stp[a] == 0 ? HP_NO_CROSSING : (boundary - g0[a]) * inv_d[a];
    }
    int limit = 3 * hp_grid_n + 3;
    for (int it = 0; it < limit; ++it) {
        accumulate_voxel(v, t);
        float tm = min(t_max.x, min(t_max.y, t_max.z));
        if (!(tm < t1)) break;
        bool outside = false;
        for (int a = 0; a < 3; ++a) {
            if (t_max[a] == tm) {
                v[a] += stp[a];
                if (v[a] < 0 || v[a] >= hp_grid_n) outside = true;
                precise float boundary = float(v[a] + (stp[a] > 0 ? 1 : 0));
                t_max[a] = (boundary - g0[a]) * inv_d[a];
            }
        }
        if (outside) break;
    }
}

void main() {
    uvec2 range = invocation_segments(uint(HP_GROUP_VOLUME));
    for (uint s = range.x; s < range.y; ++s) voxelize_segment(s);
    flush_run();
}
