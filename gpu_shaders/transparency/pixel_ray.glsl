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

vec3 pixel_point_at_depth(float depth) {
    vec2 ndc = gl_FragCoord.xy / max(hp_viewport, vec2(1.0)) * 2.0 - 1.0;
    vec3 p0 = unproject(ndc, -1.0);
    vec3 p1 = unproject(ndc, 1.0);
    float d0 = camera_depth(p0);
    float d1 = camera_depth(p1);
    float t = abs(d1 - d0) > 1e-20 ? (depth - d0) / (d1 - d0) : 0.0;
    return mix(p0, p1, t);
}

#endif
