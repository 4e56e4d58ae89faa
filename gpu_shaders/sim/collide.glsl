// The collision stage of step_strands.comp for one vertex (addon/sim/collisions.collide, the
// same float32 operations in the same order): out of each two-radius capsule, then each
// collider mesh's field, with friction against the step as the collider sees it. Included by
// step_strands.comp after its storage blocks (sim_slack, sim_sdf) and uniforms.
//
// The substep record (sim_step.glsl) after its SIM_SUBSTEP_VEC4S head: per capsule four vec4s,
// (a, r0) (b, r1) before the substep then after it; per field six, the world-to-local matrix
// after the substep (rows 0..2) and the carry (rows 0..2: after^-1 before, which moves x_prev
// with the mesh; the identity where the field was rebuilt this frame). The fields' records lie
// in sim_sdf from sim_field_first[f]; sim_field_count (sim_step.glsl) says how many.
#ifndef HP_SIM_COLLIDE_GLSL
#define HP_SIM_COLLIDE_GLSL

#include "sim/sdf.glsl"

uniform uint sim_field_first[HP_SIM_MAX_FIELDS];       // each field's record in sim_sdf
uniform float sim_margin;                              // collision margin, scene units
uniform float sim_friction;

// collisions.carried_by_capsule: x_prev moved as the axis point nearest x moved.
vec3 sim_carried_by_capsule(vec3 x, vec3 x_prev, vec3 a0, vec3 b0, vec3 a1, vec3 b1) {
    vec3 ab = b1 - a1;
    float denom = dot(ab, ab);
    float t = denom > 1e-20 ? clamp(dot(x - a1, ab) / denom, 0.0, 1.0) : 0.0;
    return x_prev + ((a1 - a0) + t * ((b1 - b0) - (a1 - a0)));
}

vec3 sim_rows_apply(vec4 r0, vec4 r1, vec4 r2, vec3 p) {
    return vec3(dot(r0.xyz, p) + r0.w, dot(r1.xyz, p) + r1.w, dot(r2.xyz, p) + r2.w);
}

// Every collider for the vertex ``point`` at x (its previous position x_prev), the substep's
// record at ``base``, ``slack_count`` slack columns (capsules first, then fields).
vec3 sim_collide(vec3 x, vec3 x_prev, uint point, uint base, uint slack_count) {
    uint at = base + SIM_SUBSTEP_VEC4S;
    for (uint c = 0u; c < sim_collider_count; ++c) {
        vec4 a0 = sim_substeps[at + 4u * c];
        vec4 b0 = sim_substeps[at + 4u * c + 1u];
        vec4 a1 = sim_substeps[at + 4u * c + 2u];
        vec4 b1 = sim_substeps[at + 4u * c + 3u];
        vec3 normal;
        float distance = sim_capsule_distance(x, a1, b1, normal);
        if (c < slack_count) distance = distance + sim_slack[point * slack_count + c];
        vec3 seen = sim_carried_by_capsule(x, x_prev, a0.xyz, b0.xyz, a1.xyz, b1.xyz);
        x = sim_contact(x, seen, distance, normal, sim_margin, sim_friction);
    }
    at = at + 4u * sim_collider_count;
    for (uint f = 0u; f < sim_field_count; ++f) {
        uint row = at + 6u * f;
        vec3 seen = sim_rows_apply(sim_substeps[row + 3u], sim_substeps[row + 4u], sim_substeps[row + 5u], x_prev);
        uint column = sim_collider_count + f;
        for (int k = 0; k < HP_SIM_SDF_PUSHES; ++k) {
            vec3 gradient;
            float distance = sim_sdf_sample_rows(sim_field_first[f], sim_substeps[row], sim_substeps[row + 1u],
                                                 sim_substeps[row + 2u], x, gradient);
            if (column < slack_count) distance = distance + sim_slack[point * slack_count + column];
            x = sim_contact(x, seen, distance, gradient, sim_margin, sim_friction);
        }
    }
    return x;
}

#endif
