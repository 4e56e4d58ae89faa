// Local ambient occlusion of a strand point from the frame's strand density grid
// (passes/ambient_occlusion.py). Only in programs built with HP_AO; without it the AO is 1.
#ifndef HP_RASTER_STRAND_AO_GLSL
#define HP_RASTER_STRAND_AO_GLSL

#ifdef HP_AO
#include "volume/ambient_occlusion.glsl"

uniform sampler3D hp_ao_density;     // filtered strand counts per voxel (r16f, linear)
uniform vec3 hp_ao_grid_origin;
uniform vec3 hp_ao_grid_inv_voxel;   // 1 / voxel size, per axis
uniform float hp_ao_grid_n;          // voxels per axis
uniform float hp_ao_radius;          // tap distance in voxels
uniform float hp_ao_strength;        // Settings.ao_strength x strand layers per count

float strand_ambient_occlusion(vec3 world) {
    return local_ambient_occlusion_world(hp_ao_density, world, hp_ao_grid_origin, hp_ao_grid_inv_voxel,
                                         hp_ao_grid_n, hp_ao_radius, hp_ao_strength);
}
#else
float strand_ambient_occlusion(vec3 world) { return 1.0; }
#endif

#endif
