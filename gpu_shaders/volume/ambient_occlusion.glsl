// Local ambient occlusion from the strand density volume (Hernell et al., "Local Ambient
// Occlusion in Direct Volume Rendering", IEEE TVCG 2010, as used by vkhr): the mean density in a
// 3^3 shell of taps around the point, turned into visibility exp(-strength * mean). Pure: any
// density sampler (normalized coordinates, voxel centres at (i + 0.5) / N), usable by the
// raster path through local_ambient_occlusion_world().
#ifndef HP_VOLUME_AMBIENT_OCCLUSION_GLSL
#define HP_VOLUME_AMBIENT_OCCLUSION_GLSL

// g: grid coordinates (voxels); n: voxels per axis; radius: tap distance in voxels.
float local_ambient_occlusion(sampler3D density, vec3 g, float n, float radius, float strength) {
    float sum = 0.0;
    for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
    for (int x = -1; x <= 1; ++x) {
        if (x == 0 && y == 0 && z == 0) continue;
        vec3 o = vec3(float(x), float(y), float(z));
        o *= radius * inversesqrt(dot(o, o));   // taps on a sphere of the given radius
        sum += texture(density, (g + o) / n).r;
    }
    float mean = max(sum, 0.0) / 26.0;
    float ao = exp(-max(strength, 0.0) * mean);
    return (isnan(ao) || isinf(ao)) ? 1.0 : clamp(ao, 0.0, 1.0);
}

// The same from a world point and the grid placement (origin, 1 / voxel size, N).
float local_ambient_occlusion_world(sampler3D density, vec3 world, vec3 grid_origin,
                                   vec3 grid_inv_voxel, float n, float radius, float strength) {
    return local_ambient_occlusion(density, (world - grid_origin) * grid_inv_voxel, n, radius, strength);
}

#endif
