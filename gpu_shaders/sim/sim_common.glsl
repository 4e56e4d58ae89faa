// What every strand simulation kernel shares (addon/sim/gpu.py builds them):
//  - the state buffers' layout: the points are the numpy (P, 3) float32 arrays as they are;
//  - the guarded vector math and the frames of addon/sim/frames.py, with its thresholds and
//    operation order (a frame is a mat3 whose columns are its x, y, z axes);
//  - the PCG wind hash of reference.wind_noise (integer arithmetic: bit-equal values).
// No NaN: every normalize and division is guarded as the reference guards it.
#ifndef HP_SIM_COMMON_GLSL
#define HP_SIM_COMMON_GLSL

// Per strand s: its points are sim_offsets[s] .. sim_offsets[s + 1] - 1 (S + 1 entries).
layout(std430, binding = HP_SIM_SSBO_OFFSETS) readonly buffer SimOffsets { uint sim_offsets[]; };
// Per strand: its rest root frame (reference.rest_frames_and_vectors), 9 floats, column-major.
layout(std430, binding = HP_SIM_SSBO_REST_FRAMES) readonly buffer SimRestFrames { float sim_rest_frames[]; };
// The state, three (P, 3) regions: positions | previous positions | root velocity (only the
// roots' rows are used). ``sim_point_count`` is P.
layout(std430, binding = HP_SIM_SSBO_STATE) buffer SimState { float sim_state[]; };

uniform uint sim_point_count;

const uint SIM_POSITIONS = 0u;
const uint SIM_PREVIOUS = 1u;
const uint SIM_ROOT_VELOCITY = 2u;

vec3 sim_load(uint region, uint point) {
    uint k = 3u * (region * sim_point_count + point);
    return vec3(sim_state[k], sim_state[k + 1u], sim_state[k + 2u]);
}

void sim_store(uint region, uint point, vec3 v) {
    uint k = 3u * (region * sim_point_count + point);
    sim_state[k] = v.x;
    sim_state[k + 1u] = v.y;
    sim_state[k + 2u] = v.z;
}

mat3 sim_rest_frame(uint strand) {
    uint k = 9u * strand;
    return mat3(sim_rest_frames[k], sim_rest_frames[k + 1u], sim_rest_frames[k + 2u],
                sim_rest_frames[k + 3u], sim_rest_frames[k + 4u], sim_rest_frames[k + 5u],
                sim_rest_frames[k + 6u], sim_rest_frames[k + 7u], sim_rest_frames[k + 8u]);
}

// numpy's dot product of 3-vectors (einsum, the reference's every dot): (x0 y0 + x1 y1) + x2 y2,
// unfused; llvmpipe's dot() sums in another order (the last bit differs for ~30% of inputs).
float sim_dot(vec3 a, vec3 b) {
    precise float s = a.x * b.x + a.y * b.y;
    precise float r = s + a.z * b.z;
    return r;
}

// frames.EPS: a length at or below it (or not finite) has no direction.
const float SIM_EPS = 1e-12;

// frames.safe_normalize: v / |v|, ``fallback`` where |v| <= 1e-12 or is not finite.
vec3 sim_normalize(vec3 v, vec3 fallback) {
    float len = sqrt(sim_dot(v, v));
    return (len > SIM_EPS && len < 3.0e38) ? v / len : fallback;   // NaN fails both tests
}

// frames.any_perpendicular: a unit vector perpendicular to unit ``a``.
vec3 sim_any_perpendicular(vec3 a) {
    vec3 helper = abs(a.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
    return sim_normalize(cross(a, helper), vec3(0.0, 0.0, 1.0));
}

// frames.minimal_rotation: the rotation taking unit ``a`` to unit ``b`` about their common
// normal (Rodrigues, I + K + K^2 / (1 + c)); half a turn about a perpendicular where they are
// opposite (c < -0.9999; 1 + c >= 1e-4 wherever the first is taken). Without a branch: both
// are computed and one kept (llvmpipe runs both sides of a branch anyway).
mat3 sim_minimal_rotation(vec3 a, vec3 b) {
    float c = sim_dot(a, b);
    bool opposite = c < -0.9999;
    vec3 v = cross(a, b);
    mat3 k = mat3(0.0, v.z, -v.y,     // columns of the cross-product matrix of v
                  -v.z, 0.0, v.x,
                  v.y, -v.x, 0.0);
    mat3 r = (mat3(1.0) + k) + (k * k) * (1.0 / (1.0 + (opposite ? 0.0 : c)));
    vec3 u = sim_any_perpendicular(a);
    mat3 flip = 2.0 * outerProduct(u, u) - mat3(1.0);
    return mat3(opposite ? flip[0] : r[0], opposite ? flip[1] : r[1], opposite ? flip[2] : r[2]);
}

// frames.transported: ``frame`` turned so that its x axis lies along ``direction`` (kept where
// the direction is zero), then orthonormal again: x the direction, y the turned y less its part
// along x, z = x cross y.
mat3 sim_transported(mat3 frame, vec3 direction) {
    vec3 d = sim_normalize(direction, frame[0]);
    vec3 turned_y = sim_minimal_rotation(frame[0], d) * frame[1];
    vec3 y = sim_normalize(turned_y - sim_dot(turned_y, d) * d, sim_any_perpendicular(d));
    return mat3(d, y, cross(d, y));
}

// reference.wind_noise: three values in [-1, 1) for one strand (the hash's strand number) and
// noise step; ``seed3`` is (seed * 3 + axis) mod 2^32 per axis.
vec3 sim_wind_noise(uint strand, uvec3 seed3, uint noise_step) {
    uvec3 h = uvec3(strand * 747796405u) + seed3 + uvec3(noise_step * 2891336453u);
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    h = (h >> 22u) ^ h;
    return vec3(h >> 8u) * (1.0 / 8388608.0) - 1.0;   // exact: 24-bit integers, a power of two
}

// The 2-D dispatch of gpu.py (at most 65535 groups along x): this group's number.
uint sim_group_index() {
    return gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
}

#endif
