// Raymarching the strand density with constant steps (vkhr's minified path) and hierarchical
// empty-space skipping over the min/max mip chain (vkhr's "hierarchical spatial enumeration").
// Samples lie on the lattice t_i = t_enter + i * step. A skip jumps to the first lattice point
// past the coarsest empty block, so the skipping march evaluates a subset of the brute-force
// samples and every skipped one is known to be below the threshold: same first hit.
#ifndef HP_VOLUME_EMPTY_SPACE_SKIPPING_GLSL
#define HP_VOLUME_EMPTY_SPACE_SKIPPING_GLSL

#include "volume/volume_common.glsl"

uniform sampler3D hp_density;  // filtered density, trilinear, normalized coordinates
uniform int hp_use_mip;        // 0: brute force
uniform int hp_mip_levels;
uniform int hp_mip_offset[HP_MAX_MIP_LEVELS];
uniform int hp_mip_size[HP_MAX_MIP_LEVELS];
uniform int hp_max_steps;

#if HP_TIER >= 43
layout(std430, binding = HP_SSBO_VOLUME_MIP) readonly buffer VolumeMip { vec2 hp_mip[]; };
#endif

float density_at(vec3 g) { return texture(hp_density, g / float(hp_grid_n)).r; }

// Max of the level-k (k >= 1) cell holding grid point g.
float mip_max(int k, vec3 g) {
#if HP_TIER >= 43
    int s = hp_mip_size[k - 1];
    ivec3 v = clamp(ivec3(floor(g)), ivec3(0), ivec3(hp_grid_n - 1));
    ivec3 c = min(v >> k, ivec3(s - 1));
    return hp_mip[hp_mip_offset[k - 1] + (c.z * s + c.y) * s + c.x].y;
#else
    return 3.0e38;
#endif
}

// Ray parameter where the ray leaves the level-k cell holding g (ro, rd, inv_rd in grid space).
float block_exit(int k, vec3 g, vec3 ro, vec3 inv_rd) {
    ivec3 v = clamp(ivec3(floor(g)), ivec3(0), ivec3(hp_grid_n - 1));
    vec3 lo = vec3((v >> k) << k);
    vec3 hi = lo + float(1 << k);
    vec3 ta = (lo - ro) * inv_rd;
    vec3 tb = (hi - ro) * inv_rd;
    vec3 t_far = max(ta, tb);
    return min(t_far.x, min(t_far.y, t_far.z));
}

// Next lattice index after skipping (never less than i + 1).
float skip_to(float i, float t_exit, float t_enter, float step) {
    return max(i + 1.0, ceil((t_exit - t_enter) / step));
}

vec3 safe_inverse(vec3 d) {
    return vec3(abs(d.x) > 1e-20 ? 1.0 / d.x : 1e30, abs(d.y) > 1e-20 ? 1.0 / d.y : 1e30,
                abs(d.z) > 1e-20 ? 1.0 / d.z : 1e30);
}

// Ray/box [0, N]^3 in grid space: (t_enter, t_exit); empty when t_enter > t_exit.
vec2 grid_box_interval(vec3 ro, vec3 inv_rd) {
    vec3 ta = (vec3(0.0) - ro) * inv_rd;
    vec3 tb = (vec3(float(hp_grid_n)) - ro) * inv_rd;
    vec3 tn = min(ta, tb), tf = max(ta, tb);
    return vec2(max(tn.x, max(tn.y, tn.z)), min(tf.x, min(tf.y, tf.z)));
}

// A lattice walk along ro + rd * t, t = t_enter + i * step, that skips the samples the mip chain
// proves below `threshold`: skip_ahead() moves i to the next sample that may reach it (coarse
// levels first, finer near occupied blocks) and returns false once the walk passes t_exit.
// The caller evaluates that sample and adds 1 to i.
struct LatticeWalk {
    vec3 ro, rd, inv_rd;
    float t_enter, t_exit, step, threshold, i;
    int level;
};

LatticeWalk lattice_walk(vec3 ro, vec3 rd, float t_enter, float t_exit, float step, float threshold) {
    return LatticeWalk(ro, rd, safe_inverse(rd), t_enter, t_exit, step, threshold, 0.0,
                       hp_use_mip != 0 ? hp_mip_levels : 0);
}

float walk_t(LatticeWalk w) { return w.t_enter + w.i * w.step; }

bool skip_ahead(inout LatticeWalk w) {
    for (int it = 0; it < hp_max_steps; ++it) {
        float t = walk_t(w);
        if (t > w.t_exit) return false;
        if (w.level < 1) return true;
        vec3 g = w.ro + w.rd * t;
        if (mip_max(w.level, g) < w.threshold) {
            w.i = skip_to(w.i, block_exit(w.level, g, w.ro, w.inv_rd), w.t_enter, w.step);
            w.level = min(w.level + 1, hp_mip_levels);
        } else if (w.level > 1) {
            w.level -= 1;
        } else {
            return true;
        }
    }
    return false;
}

// First t in [t_enter, t_exit] where the density reaches threshold (bisection-refined), or -1.
float march_to_threshold(vec3 ro, vec3 rd, float t_enter, float t_exit, float step,
                         float threshold, out int samples) {
    LatticeWalk w = lattice_walk(ro, rd, t_enter, t_exit, step, threshold);
    samples = 0;
    for (int it = 0; it < hp_max_steps && skip_ahead(w); ++it) {
        float t = walk_t(w);
        samples += 1;
        if (density_at(ro + rd * t) >= threshold) {
            if (w.i < 0.5) return t;
            float a = t - step, b = t;
            for (int r = 0; r < 6; ++r) {
                float m = 0.5 * (a + b);
                if (density_at(ro + rd * m) >= threshold) b = m; else a = m;
            }
            return b;
        }
        w.i += 1.0;
    }
    return -1.0;
}

// First t in [t_enter, t_exit] where the strands crossed (density x strands_per_count x step in
// voxels, summed) reach `strands`, or -1 if they never do. From a light, a small `strands` is
// where its first strand is expected. The step that crosses is walked again in eighths: a
// coarse grid's density rises within a step, and a crossing put at the step's centre would move
// in jumps from pixel to pixel. Skips only blocks whose max is 0 (threshold 1e-30), which add
// nothing.
#define HP_VOLUME_STRAND_SUBSTEPS 8

float march_to_strands(vec3 ro, vec3 rd, float t_enter, float t_exit, float step, float step_voxels,
                       float strands_per_count, float strands) {
    LatticeWalk w = lattice_walk(ro, rd, t_enter, t_exit, step, 1e-30);
    float sum = 0.0;
    for (int it = 0; it < hp_max_steps && skip_ahead(w); ++it) {
        float t = walk_t(w);
        float add = max(density_at(ro + rd * t), 0.0) * strands_per_count * step_voxels;
        if (sum + add >= strands) {
            float sub = step / float(HP_VOLUME_STRAND_SUBSTEPS);
            for (int j = 0; j < HP_VOLUME_STRAND_SUBSTEPS; ++j) {
                float tj = t - 0.5 * step + (float(j) + 0.5) * sub;
                sum += max(density_at(ro + rd * tj), 0.0) * strands_per_count * step_voxels
                       / float(HP_VOLUME_STRAND_SUBSTEPS);
                if (sum >= strands) return max(tj, t_enter);
            }
            return t + 0.5 * step;
        }
        sum += add;
        w.i += 1.0;
    }
    return -1.0;
}

#endif
