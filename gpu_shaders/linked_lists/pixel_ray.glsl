// The world point on this pixel's ray at a camera depth: how a resolve gets back the point a
// fragment was drawn at from its depth alone.
#ifndef HP_TRANSPARENCY_PIXEL_RAY_GLSL
#define HP_TRANSPARENCY_PIXEL_RAY_GLSL

#include "common/camera.glsl"

uniform mat4 hp_inv_view_projection;

vec3 unproject(vec2 ndc, float z) {
    vec4 p = hp_inv_view_projection * vec4(ndc, z, 1.0);
    return p.xyz / (abs(p.w) > 1e-20 ? p.w : 1e-20);
}

// This pixel's ray from the near to the far plane, with the camera depths of its ends.
struct PixelRay {
    vec3 near_point;
    vec3 far_point;
    float near_depth;
    float far_depth;
};

PixelRay pixel_ray() {
    vec2 ndc = gl_FragCoord.xy / max(hp_viewport, vec2(1.0)) * 2.0 - 1.0;
    PixelRay r;
    r.near_point = unproject(ndc, -1.0);
    r.far_point = unproject(ndc, 1.0);
    r.near_depth = camera_depth(r.near_point);
    r.far_depth = camera_depth(r.far_point);
    return r;
}

vec3 point_at_depth(PixelRay r, float depth) {
    float span = r.far_depth - r.near_depth;
    float t = abs(span) > 1e-20 ? (depth - r.near_depth) / span : 0.0;
    return mix(r.near_point, r.far_point, t);
}

vec3 pixel_point_at_depth(float depth) { return point_at_depth(pixel_ray(), depth); }

#endif
