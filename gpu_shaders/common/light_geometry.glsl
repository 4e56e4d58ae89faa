// Where each of the frame's lights is seen from a world point: the unit vector toward it, its
// distance (a sun's is infinite) and the spot cone's factor (1 for suns and points). Strands,
// the volume and the meshes light alike from it. Reads the frame's shading block.
#ifndef HP_COMMON_LIGHT_GEOMETRY_GLSL
#define HP_COMMON_LIGHT_GEOMETRY_GLSL

#include "common/math.glsl"
#include "raster/frame_shading.glsl"

struct LightRay {
    vec3 L;            // unit, toward the light
    float distance;    // to the light (1e30 for a sun)
    float cone;        // the spot's soft cone, 1 outside spots
};

LightRay light_ray(int i, vec3 world) {
    int kind = int(hp_light_position[i].w + 0.5);
    vec3 to_light = kind == HP_LIGHT_SUN ? -hp_light_direction[i].xyz : hp_light_position[i].xyz - world;
    LightRay ray;
    ray.distance = kind == HP_LIGHT_SUN ? 1e30 : length(to_light);
    ray.L = safe_normalize(to_light, -hp_light_direction[i].xyz);
    ray.cone = 1.0;
    if (kind == HP_LIGHT_SPOT) {
        float c = dot(-ray.L, safe_normalize(hp_light_direction[i].xyz, vec3(0.0, 0.0, -1.0)));
        float outer = hp_light_direction[i].w;
        float inner = max(hp_light_radiance[i].w, outer + 1e-4);
        ray.cone = smoothstep(outer, inner, c);
    }
    return ray;
}

// The light's radiance as one weight (Rec. 709 luminance): how much its shadow counts.
float light_weight(vec3 radiance) { return max(dot(max(radiance, vec3(0.0)), vec3(0.2126, 0.7152, 0.0722)), 1e-6); }

#endif
