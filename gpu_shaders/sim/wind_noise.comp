// The wind hash alone (sim_wind_noise) for given strand numbers and one noise step: the check
// that it is reference.wind_noise bit for bit (tests/test_sim_gpu.py). One value per thread.
#include "sim/sim_common.glsl"

layout(local_size_x = HP_SIM_ITEM_GROUP) in;

layout(std430, binding = HP_SIM_SSBO_FOLLOW_GUIDES) readonly buffer SimNoiseStrands { uint sim_noise_strands[]; };
layout(std430, binding = HP_SIM_SSBO_FOLLOW_POINTS) writeonly buffer SimNoiseValues { float sim_noise_values[]; };

uniform uint sim_noise_count;
uniform uvec3 sim_wind_seed;
uniform uint sim_noise_step;

void main() {
    uint s = sim_group_index() * uint(HP_SIM_ITEM_GROUP) + gl_LocalInvocationID.x;
    if (s >= sim_noise_count) return;
    vec3 noise = sim_wind_noise(sim_noise_strands[s], sim_wind_seed, sim_noise_step);
    sim_noise_values[3u * s] = noise.x;
    sim_noise_values[3u * s + 1u] = noise.y;
    sim_noise_values[3u * s + 2u] = noise.z;
}
