// The camera: world->camera (OpenGL, looks down -Z) and projection, viewport in pixels.
#ifndef HP_COMMON_CAMERA_GLSL
#define HP_COMMON_CAMERA_GLSL

#include "common/math.glsl"

uniform mat4 hp_view;
uniform mat4 hp_projection;
uniform vec3 hp_eye;          // camera position (world)
uniform vec3 hp_eye_forward;  // camera viewing direction (world)
uniform int hp_orthographic;  // 1: view vector is -forward everywhere
uniform vec2 hp_viewport;     // width, height in pixels

// Unit vector from a world point toward the eye.
vec3 view_vector(vec3 world) {
    vec3 toward = hp_orthographic == 1 ? -hp_eye_forward : hp_eye - world;
    return safe_normalize(toward, -hp_eye_forward);
}

// Camera-space depth: distance along the viewing axis (-z in camera space).
float camera_depth(vec3 world) { return -(hp_view * vec4(world, 1.0)).z; }

#endif
