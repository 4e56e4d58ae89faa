// Strand buffers read by vertex pulling (TressFX geometry expansion: no vertex/index buffers).
// Per point: position.xyz + diameter, colour.rgb (linear) + transparency, tangent.xyz + the
// strand's rank in the thinned LoD's order (HP_PACKED_POINTS: position and tangent as bare
// xyz triples, no colour, no rank).
// Per segment: index of its first point (its second point follows it).
// GL 4.3 tier: SSBOs. GL 3.3 tier: the same arrays in 2-D float/int textures.
#ifndef HP_COMMON_STRAND_LAYOUT_GLSL
#define HP_COMMON_STRAND_LAYOUT_GLSL

#if HP_TIER >= 43
layout(std430, binding = HP_SSBO_STRAND_SEGMENTS) readonly buffer StrandSegments { uint strand_segment_starts[]; };
int segment_first_point(int s) { return int(strand_segment_starts[s]); }
#ifdef HP_PACKED_POINTS
// Positions and tangents as the numpy (N, 3) float32 arrays are laid out (the voxelizer's own
// upload: a moving groom's points go to the GPU every frame, with no padding to build first).
// No diameter: w is 0.
layout(std430, binding = HP_SSBO_STRAND_POSITIONS) readonly buffer StrandPositions { float strand_positions[]; };
layout(std430, binding = HP_SSBO_STRAND_TANGENTS) readonly buffer StrandTangents { float strand_tangents[]; };

vec4 point_position(int i) {
    return vec4(strand_positions[3 * i], strand_positions[3 * i + 1], strand_positions[3 * i + 2], 0.0);
}
vec3 point_tangent(int i) {
    return vec3(strand_tangents[3 * i], strand_tangents[3 * i + 1], strand_tangents[3 * i + 2]);
}
#else
layout(std430, binding = HP_SSBO_STRAND_POSITIONS) readonly buffer StrandPositions { vec4 strand_positions[]; };
layout(std430, binding = HP_SSBO_STRAND_COLORS) readonly buffer StrandColors { vec4 strand_colors[]; };
layout(std430, binding = HP_SSBO_STRAND_TANGENTS) readonly buffer StrandTangents { vec4 strand_tangents[]; };

vec4 point_position(int i) { return strand_positions[i]; }
vec4 point_color(int i) { return strand_colors[i]; }
vec3 point_tangent(int i) { return strand_tangents[i].xyz; }
float point_rank(int i) { return strand_tangents[i].w; }
#endif
#else
uniform sampler2D strand_position_tex;
uniform sampler2D strand_color_tex;
uniform sampler2D strand_tangent_tex;
uniform isampler2D strand_segment_tex;

ivec2 strand_texel(int i) { return ivec2(i % HP_DATA_TEXTURE_WIDTH, i / HP_DATA_TEXTURE_WIDTH); }
vec4 point_position(int i) { return texelFetch(strand_position_tex, strand_texel(i), 0); }
vec4 point_color(int i) { return texelFetch(strand_color_tex, strand_texel(i), 0); }
vec3 point_tangent(int i) { return texelFetch(strand_tangent_tex, strand_texel(i), 0).xyz; }
float point_rank(int i) { return texelFetch(strand_tangent_tex, strand_texel(i), 0).w; }
int segment_first_point(int s) { return texelFetch(strand_segment_tex, strand_texel(s), 0).r; }
#endif

#endif
