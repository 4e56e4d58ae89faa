// A mesh surface under the frame's lights: Lambert on its base colour plus the ambient, each
// light darkened by the hair's approximated deep shadow where the hair lies between (the scalp
// under dense hair). Two-sided: the side facing the camera is shaded. Output: the colour (opaque)
// and the camera depth (the strands drop their fragments behind it: common/scene_depth.glsl).
// HP_SHADOW_ONLY (a host that draws the mesh itself): the factor the hair's shadow leaves of the
// lit colour instead, for a multiplying blend over the host's image -- sRGB-encoded when
// hp_factor_srgb is 1 (a display-space image); HP_HOST: drawn straight onto the host's
// framebuffer, colour only.
#include "common/math.glsl"
#include "common/camera.glsl"
#include "common/light_geometry.glsl"
#include "shadow/light_visibility.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
layout(location = 0) out vec4 o_color;
#ifndef HP_HOST
layout(location = 1) out vec4 o_depth;
#endif
#ifdef HP_SHADOW_ONLY
#include "common/host_over.glsl"
uniform int hp_factor_srgb;
#endif

void main() {
    vec3 E = view_vector(v_world);
    vec3 N = safe_normalize(v_normal, E);
    if (dot(N, E) < 0.0) N = -N;
    vec3 base = max(v_color, vec3(0.0));
    vec3 lit = hp_ambient * base;
    float ambient_weight = light_weight(hp_ambient);
    float shadowed_sum = ambient_weight;
    float unshadowed_sum = ambient_weight;
    for (int i = 0; i < HP_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        LightRay ray = light_ray(i, v_world);
        float facing = max(dot(N, ray.L), 0.0) * ray.cone;
        if (!(facing > 0.0)) continue;
        float visibility = light_visibility(i, v_world);
        vec3 radiance = max(hp_light_radiance[i].rgb, vec3(0.0)) * facing;
        lit += radiance * visibility * base;
        unshadowed_sum += light_weight(radiance);
        shadowed_sum += light_weight(radiance) * visibility;
    }
#ifdef HP_SHADOW_ONLY
    vec3 factor = vec3(saturate(finite_or(shadowed_sum / max(unshadowed_sum, 1e-6), 1.0)));
    o_color = vec4(hp_factor_srgb == 1 ? srgb_oetf(factor) : factor, 1.0);
#else
    o_color = vec4(finite_color(lit), 1.0);
#endif
#ifndef HP_HOST
    o_depth = vec4(finite_or(camera_depth(v_world), HP_FAR_DEPTH), 0.0, 0.0, 1.0);
#endif
}
