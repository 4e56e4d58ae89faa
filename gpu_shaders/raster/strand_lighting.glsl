// Shading of one strand fragment: TressFX Kajiya-Kay per light, ADSM shadows, ambient, and
// (programs built with HP_AO) local ambient occlusion on the ambient and diffuse terms.
#ifndef HP_RASTER_STRAND_LIGHTING_GLSL
#define HP_RASTER_STRAND_LIGHTING_GLSL

#include "common/math.glsl"
#include "common/camera.glsl"
#include "raster/kajiya_kay.glsl"
#include "raster/coverage.glsl"
#include "shadow/light_visibility.glsl"
#include "common/light_geometry.glsl"
#include "raster/strand_ao.glsl"

#include "raster/frame_shading.glsl"

// The lights, the ambient and hp_kk_diffuse: the frame's shading block; the look, per object:
uniform vec3 hp_kk_primary;    // shift, exponent, strength
uniform vec3 hp_kk_secondary;  // shift, exponent, strength
uniform vec3 hp_kk_primary_tint;
uniform vec3 hp_kk_secondary_tint;

struct StrandShading {
    vec3 color;      // linear, not premultiplied
    float shadow;    // radiance-weighted shadow visibility over the lights (1 without lights)
    float ao;        // local ambient occlusion at the strand centre (1 without HP_AO)
};

KajiyaKayParams look_params(vec3 primary, vec3 secondary, vec3 primary_tint, vec3 secondary_tint) {
    return KajiyaKayParams(hp_kk_diffuse, primary.x, max(primary.y, 0.0), primary.z,
                           secondary.x, max(secondary.y, 0.0), secondary.z, primary_tint, secondary_tint);
}

// world: the fragment on the camera-facing quad; center: the strand's centre line there (the
// quad is widened to >= 1 pixel, so its edge can sit past the ADSM epsilon in light depth).
// k: the object's look; shadowed: it reads the light maps; filtered: PCF (else one tap).
StrandShading shade_strand_with(vec3 world, vec3 center, vec3 tangent, vec3 base_color, float cross_coord,
                                KajiyaKayParams k, bool shadowed, bool filtered) {
    vec3 T = safe_normalize(tangent, vec3(0.0, 0.0, 1.0));
    vec3 E = view_vector(world);
    // Cylinder normal at this point of the cross-section: toward the eye at the centre line.
    vec3 n_eye = safe_normalize(E - dot(E, T) * T, any_perpendicular(T));
    vec3 b = safe_normalize(cross(T, n_eye), any_perpendicular(T));
    float u = clamp(cross_coord, -1.0, 1.0);
    vec3 N = safe_normalize(n_eye * safe_sqrt(1.0 - u * u) + b * u, n_eye);

    float ao = strand_ambient_occlusion(center);
    vec3 color = hp_ambient * base_color * ao;
    float shadow_sum = 0.0;
    float weight_sum = 0.0;
    for (int i = 0; i < HP_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        LightRay ray = light_ray(i, world);
        vec3 L = ray.L;
        float cone = ray.cone;
        float vis = shadowed ? light_visibility_taps(i, center, filtered) : 1.0;
        vec3 radiance = max(hp_light_radiance[i].rgb, vec3(0.0)) * cone;
        vec3 lit = tressfx_kajiya_kay(T, N, L, E, base_color, k);
#ifdef HP_AO
        // AO on the diffuse term only (the highlights are left alone)
        lit -= (1.0 - ao) * k.diffuse * kajiya_kay_diffuse(T, L) * base_color;
#endif
        color += radiance * vis * lit;
        float w = light_weight(radiance);
        shadow_sum += w * vis;
        weight_sum += w;
    }
    StrandShading s;
    s.color = finite_color(color);
    s.shadow = weight_sum > 0.0 ? saturate(finite_or(shadow_sum / weight_sum, 1.0)) : 1.0;
    s.ao = saturate(finite_or(ao, 1.0));
    return s;
}

// The lights' visibility at a point, one shadow tap each, weighted by radiance as
// StrandShading.shadow is.
float lights_visibility(vec3 point) {
    float sum = 0.0;
    float weights = 0.0;
    for (int i = 0; i < HP_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        float w = light_weight(hp_light_radiance[i].rgb);
        sum += w * light_visibility_taps(i, point, false);
        weights += w;
    }
    return weights > 0.0 ? saturate(finite_or(sum / weights, 1.0)) : 1.0;
}

// With the look the program's uniforms hold (one object per draw).
StrandShading shade_strand(vec3 world, vec3 center, vec3 tangent, vec3 base_color, float cross_coord) {
    KajiyaKayParams k = look_params(hp_kk_primary, hp_kk_secondary, hp_kk_primary_tint, hp_kk_secondary_tint);
    return shade_strand_with(world, center, tangent, base_color, cross_coord, k, true, true);
}

#endif
