// The camera (the frame's camera block: common/frame_camera.glsl) and what is derived from it.
#ifndef HP_COMMON_CAMERA_GLSL
#define HP_COMMON_CAMERA_GLSL

#include "common/math.glsl"
#include "common/frame_camera.glsl"

// Unit vector from a world point toward the eye.
vec3 view_vector(vec3 world) {
    vec3 toward = hp_orthographic == 1 ? -hp_eye_forward : hp_eye - world;
    return safe_normalize(toward, -hp_eye_forward);
}

// Camera-space depth: distance along the viewing axis (-z in camera space).
float camera_depth(vec3 world) { return -(hp_view * vec4(world, 1.0)).z; }

#endif
