// Kajiya & Kay, "Rendering Fur with Three Dimensional Textures" (SIGGRAPH 1989), with the
// dual shifted highlights of Scheuermann (GDC 2004) as used by TressFX in Tomb Raider (2013).
#ifndef HP_RASTER_KAJIYA_KAY_GLSL
#define HP_RASTER_KAJIYA_KAY_GLSL

#include "common/math.glsl"

// Diffuse: sin(T, L). T, L unit; cos clamped to [-1, 1], sqrt of a clamped value.
float kajiya_kay_diffuse(vec3 T, vec3 L) {
    float cos_tl = clamp(dot(T, L), -1.0, 1.0);
    return safe_sqrt(1.0 - cos_tl * cos_tl);
}

// Specular: pow(max(cos(T,L')cos(T,E) + sin(T,L)sin(T,E), 0), p) with L' = -L the incident
// direction (L and E both point away from the surface), i.e. the mirror cone around T.
float kajiya_kay_specular(vec3 T, vec3 L, vec3 E, float exponent) {
    float cos_tl = clamp(dot(T, -L), -1.0, 1.0);
    float cos_te = clamp(dot(T, E), -1.0, 1.0);
    float sin_tl = safe_sqrt(1.0 - cos_tl * cos_tl);
    float sin_te = safe_sqrt(1.0 - cos_te * cos_te);
    return safe_pow(max(cos_tl * cos_te + sin_tl * sin_te, 0.0), exponent);
}

// Tilt the tangent along the strand normal: positive shift moves the highlight toward the tip.
vec3 shift_tangent(vec3 T, vec3 N, float shift) {
    return safe_normalize(T + shift * N, T);
}

struct KajiyaKayParams {
    float diffuse;
    float primary_shift;      // toward the tip (light colour)
    float primary_exponent;
    float primary_strength;
    float secondary_shift;    // toward the root (hair colour)
    float secondary_exponent;
    float secondary_strength;
    vec3 primary_tint;        // times the light colour (1: the light's own)
    vec3 secondary_tint;      // times the hair colour (1: the hair's own)
};

// One light: (diffuse + hair-coloured secondary) * hair colour + light-coloured primary, each
// highlight times its tint. The caller multiplies by the light's radiance and shadow.
vec3 tressfx_kajiya_kay(vec3 T, vec3 N, vec3 L, vec3 E, vec3 hair_color, KajiyaKayParams k) {
    vec3 t_primary = shift_tangent(T, N, k.primary_shift);
    vec3 t_secondary = shift_tangent(T, N, -k.secondary_shift);
    float diffuse = k.diffuse * kajiya_kay_diffuse(T, L);
    float primary = k.primary_strength * kajiya_kay_specular(t_primary, L, E, k.primary_exponent);
    float secondary = k.secondary_strength * kajiya_kay_specular(t_secondary, L, E, k.secondary_exponent);
    return (vec3(diffuse) + secondary * k.secondary_tint) * hair_color + primary * k.primary_tint;
}

#endif
