// A strand point's unit tangent for the voxelize passes. Hair files rarely carry tangents, and
// animated hair would need them recomputed on the CPU every frame, so by default they come from
// the positions already on the GPU: central differences within the strand (one-sided at the
// root and tip), +Z where the neighbours coincide. HP_VOLUME_POINT_TANGENTS reads the tangents
// the strand buffers carry instead.
#ifndef HP_VOLUME_STRAND_TANGENT_GLSL
#define HP_VOLUME_STRAND_TANGENT_GLSL

// 2 bits per point, 16 points per uint: bit 0 root, bit 1 tip (a topology, uploaded once).
layout(std430, binding = HP_SSBO_POINT_ENDS) readonly buffer StrandPointEnds { uint hp_point_ends[]; };

uint point_ends(int i) {
    uint word = hp_point_ends[i / HP_POINTS_PER_END_WORD];
    return (word >> (HP_POINT_END_BITS * (i % HP_POINTS_PER_END_WORD))) & ((1u << HP_POINT_END_BITS) - 1u);
}
bool point_is_tip(int i) { return (point_ends(i) & 2u) != 0u; }

vec3 strand_point_tangent(int i) {
#ifdef HP_VOLUME_POINT_TANGENTS
    return safe_normalize(point_tangent(i), vec3(0.0, 0.0, 1.0));
#else
    uint ends = point_ends(i);
    int prev = (ends & 1u) != 0u ? i : i - 1;
    int next = (ends & 2u) != 0u ? i : i + 1;
    return safe_normalize(point_position(next).xyz - point_position(prev).xyz, vec3(0.0, 0.0, 1.0));
#endif
}

#endif
