// Guarded math shared by every pass: no NaN/Inf from sqrt, pow or normalize.
#ifndef HP_COMMON_MATH_GLSL
#define HP_COMMON_MATH_GLSL

float saturate(float x) { return clamp(x, 0.0, 1.0); }

float safe_sqrt(float x) { return sqrt(max(x, 0.0)); }

// pow(base, e) for every input: base clamped to >= 0, e <= 0 gives 1 (also 0^0),
// huge exponents underflow to 0 instead of producing NaN.
float safe_pow(float base, float e) {
    if (!(e > 0.0)) return 1.0;
    base = max(base, 0.0);
    if (base <= 0.0) return 0.0;
    if (base >= 1.0) return 1.0;
    return exp2(max(e * log2(base), -126.0));
}

vec3 any_perpendicular(vec3 t) {
    vec3 a = abs(t.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0);
    return normalize(cross(t, a));
}

vec3 safe_normalize(vec3 v, vec3 fallback) {
    float l2 = dot(v, v);
    return (l2 > 1e-30 && l2 < 1e30) ? v * inversesqrt(l2) : fallback;
}

// Replace NaN/Inf and negatives (belt and braces: the terms above are already finite).
vec3 finite_color(vec3 c) {
    bvec3 nan = isnan(c);
    bvec3 inf = isinf(c);
    c = vec3(nan.x || inf.x ? 0.0 : c.x, nan.y || inf.y ? 0.0 : c.y, nan.z || inf.z ? 0.0 : c.z);
    return clamp(c, vec3(0.0), vec3(65000.0));
}

float finite_or(float x, float fallback) { return (isnan(x) || isinf(x)) ? fallback : x; }

#endif
