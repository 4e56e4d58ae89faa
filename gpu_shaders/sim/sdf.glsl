// Mesh collisions for the strand kernels: signed distance fields and two-radius capsules, one
// point at a time. The numpy in addon/sim/sdf.py (sample, sample_transformed, contact,
// collide_sdf) and addon/sim/capsules.py (capsule_distance, collide_capsules) is the reference:
// the same float32 operations in the same order (tests/test_sim_sdf.py compares them).
//
// The fields are one float storage buffer of records back to back (sdf.gpu_record): a header of
// HP_SIM_SDF_HEADER floats -- the world-to-local matrix's rows 0..2 (12 floats, row-major),
// the grid origin (3), voxel, 1 / voxel, nx, ny, nz (uint bits) -- then nx * ny * nz distances,
// x fastest. A record starts at ``base``; sim_sdf_next gives the next one's. The points handed in
// are finite (the kernels keep them so); numpy's reading of a non-finite point is not mirrored.
// No NaN: every normalize and division is guarded as the reference guards it.
#ifndef HP_SIM_SDF_GLSL
#define HP_SIM_SDF_GLSL

#include "sim/sim_common.glsl"

layout(std430, binding = HP_SIM_SSBO_SDF) readonly buffer SimSdf { float sim_sdf[]; };

uvec3 sim_sdf_size(uint base) {
    return uvec3(floatBitsToUint(sim_sdf[base + 17u]), floatBitsToUint(sim_sdf[base + 18u]),
                 floatBitsToUint(sim_sdf[base + 19u]));
}

uint sim_sdf_next(uint base) {
    uvec3 n = sim_sdf_size(base);
    return base + uint(HP_SIM_SDF_HEADER) + n.x * n.y * n.z;
}

// sdf._trilinear and sdf.sample at ``p`` in the field's own space: the trilinear interpolant of
// the nodes about p clamped into the grid, plus p's distance beyond the grid; ``gradient`` the
// interpolant's, and along each axis p is beyond the grid, that axis' share of the way out.
float sim_sdf_sample_local(uint base, vec3 p, out vec3 gradient) {
    uvec3 n = sim_sdf_size(base);
    vec3 origin = vec3(sim_sdf[base + 12u], sim_sdf[base + 13u], sim_sdf[base + 14u]);
    float voxel = sim_sdf[base + 15u];
    float inverse_voxel = sim_sdf[base + 16u];
    vec3 g = (p - origin) * inverse_voxel;
    vec3 clamped = clamp(g, vec3(0.0), vec3(n - 1u));
    uvec3 cell = min(uvec3(floor(clamped)), n - 2u);
    vec3 f = clamped - vec3(cell);
    uint nx = n.x;
    uint nxy = n.x * n.y;
    uint i = base + uint(HP_SIM_SDF_HEADER) + (cell.z * n.y + cell.y) * nx + cell.x;
    float c000 = sim_sdf[i], c100 = sim_sdf[i + 1u], c010 = sim_sdf[i + nx], c110 = sim_sdf[i + nx + 1u];
    float c001 = sim_sdf[i + nxy], c101 = sim_sdf[i + nxy + 1u];
    float c011 = sim_sdf[i + nxy + nx], c111 = sim_sdf[i + nxy + nx + 1u];
    float c00 = c000 + f.x * (c100 - c000), c10 = c010 + f.x * (c110 - c010);
    float c01 = c001 + f.x * (c101 - c001), c11 = c011 + f.x * (c111 - c011);
    float c0 = c00 + f.y * (c10 - c00), c1 = c01 + f.y * (c11 - c01);
    float distance = c0 + f.z * (c1 - c0);
    float dx0 = (c100 - c000) + f.y * ((c110 - c010) - (c100 - c000));
    float dx1 = (c101 - c001) + f.y * ((c111 - c011) - (c101 - c001));
    gradient = vec3(dx0 + f.z * (dx1 - dx0), (c10 - c00) + f.z * ((c11 - c01) - (c10 - c00)), c1 - c0) * inverse_voxel;
    vec3 beyond = (g - clamped) * voxel;
    float out_distance = sqrt(beyond.x * beyond.x + beyond.y * beyond.y + beyond.z * beyond.z);
    vec3 share = beyond / (out_distance > 0.0 ? out_distance : 1.0);
    gradient = mix(gradient, share, notEqual(beyond, vec3(0.0)));
    return distance + out_distance;
}

// sdf.sample_transformed at world ``p``: the local distance and gradient through the
// world-to-local matrix M with rows r0..r2 (gradient M^T g), both divided by |M^T n|, n the unit
// local gradient.
float sim_sdf_sample_rows(uint base, vec4 r0, vec4 r1, vec4 r2, vec3 p, out vec3 gradient) {
    vec3 local = vec3(dot(r0.xyz, p) + r0.w, dot(r1.xyz, p) + r1.w, dot(r2.xyz, p) + r2.w);
    vec3 g;
    float distance = sim_sdf_sample_local(base, local, g);
    vec3 u = sim_normalize(g, vec3(0.0, 0.0, 1.0));
    vec3 stretched = u.x * r0.xyz + u.y * r1.xyz + u.z * r2.xyz;
    float stretch = sqrt(dot(stretched, stretched));
    float scale = stretch > 1e-12 ? 1.0 / stretch : 1.0;
    gradient = (g.x * r0.xyz + g.y * r1.xyz + g.z * r2.xyz) * scale;
    return distance * scale;
}

// sim_sdf_sample_rows through the record's own world-to-local matrix.
float sim_sdf_sample(uint base, vec3 p, out vec3 gradient) {
    vec4 r0 = vec4(sim_sdf[base], sim_sdf[base + 1u], sim_sdf[base + 2u], sim_sdf[base + 3u]);
    vec4 r1 = vec4(sim_sdf[base + 4u], sim_sdf[base + 5u], sim_sdf[base + 6u], sim_sdf[base + 7u]);
    vec4 r2 = vec4(sim_sdf[base + 8u], sim_sdf[base + 9u], sim_sdf[base + 10u], sim_sdf[base + 11u]);
    return sim_sdf_sample_rows(base, r0, r1, r2, p, gradient);
}

// sdf.contact: a point closer than ``radius`` to a surface (``distance``, ``gradient``) pushed
// out along the gradient to ``radius``; then position-based Coulomb friction removes the
// tangential part of its step from ``x_prev`` (all of it when shorter than friction * depth,
// else friction * depth of it). x_prev is left as it is.
vec3 sim_contact(vec3 x, vec3 x_prev, float distance, vec3 gradient, float radius, float friction) {
    float depth = radius - distance;
    if (!(depth > 0.0)) {
        return x;
    }
    vec3 normal = sim_normalize(gradient, vec3(0.0, 0.0, 1.0));
    vec3 pushed = x + normal * depth;
    vec3 step = pushed - x_prev;
    vec3 tangent = step - dot(step, normal) * normal;
    float slide = sqrt(dot(tangent, tangent));
    float limit = friction * depth;
    float share = slide > limit ? limit / slide : 1.0;
    return pushed - tangent * share;
}

// sdf.collide_sdf for one point and the field at ``base``: contact while the field reads the
// point within ``radius``, at most HP_SIM_SDF_PUSHES times.
vec3 sim_sdf_collide(uint base, vec3 x, vec3 x_prev, float radius, float friction) {
    for (int k = 0; k < HP_SIM_SDF_PUSHES; ++k) {
        vec3 gradient;
        float distance = sim_sdf_sample(base, x, gradient);
        if (!(distance < radius)) {
            break;
        }
        x = sim_contact(x, x_prev, distance, gradient, radius, friction);
    }
    return x;
}

// capsules.capsule_distance: the signed distance from ``p`` to the cone-sphere of the spheres
// (a_r0.xyz, a_r0.w) and (b_r1.xyz, b_r1.w); ``normal`` the outward unit normal.
float sim_capsule_distance(vec3 p, vec4 a_r0, vec4 b_r1, out vec3 normal) {
    vec3 a = a_r0.xyz;
    vec3 b = b_r1.xyz;
    float r0 = max(a_r0.w, 0.0);
    float r1 = max(b_r1.w, 0.0);
    vec3 ab = b - a;
    float len = sqrt(dot(ab, ab));
    if (!(len > abs(r0 - r1))) {               // one sphere holds the other: the bigger one
        vec3 d = p - (r0 >= r1 ? a : b);
        normal = sim_normalize(d, vec3(0.0, 0.0, 1.0));
        return sqrt(dot(d, d)) - (r0 >= r1 ? r0 : r1);
    }
    vec3 axis = ab / len;
    float s = (r0 - r1) / len;
    float c = sqrt(max(1.0 - s * s, 0.0));
    vec3 ap = p - a;
    vec3 bp = p - b;
    float x = dot(ap, axis);
    vec3 radial = ap - x * axis;
    float y = sqrt(dot(radial, radial));
    float along = x * c - y * s;
    vec3 out_dir = sim_normalize(radial, sim_any_perpendicular(axis));
    if (along < 0.0) {
        normal = sim_normalize(ap, -axis);
        return sqrt(dot(ap, ap)) - r0;
    }
    if (along > len * c) {
        normal = sim_normalize(bp, axis);
        return sqrt(dot(bp, bp)) - r1;
    }
    normal = s * axis + c * out_dir;
    return x * s + y * c - r0;
}

// capsules.collide_capsules for one point and one capsule: closer than ``margin`` to it, out.
vec3 sim_capsule_collide(vec3 x, vec3 x_prev, vec4 a_r0, vec4 b_r1, float margin, float friction) {
    vec3 normal;
    float distance = sim_capsule_distance(x, a_r0, b_r1, normal);
    return sim_contact(x, x_prev, distance, normal, margin, friction);
}

#endif
