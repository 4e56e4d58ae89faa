// Coverage anti-aliasing after phone-wire AA (Persson, GPU Pro 5) and TressFX's GPAA-style edge
// distance: alpha from the pixel's distance to the strand's screen-space edges.
#ifndef HP_RASTER_COVERAGE_GLSL
#define HP_RASTER_COVERAGE_GLSL

#include "common/math.glsl"

// side: -1..1 across the quad; quad_half_px: half quad width; true_half_px: half true strand width;
// min_half_px: the strand is drawn at least this wide (half width).
float strand_coverage(float side, float quad_half_px, float true_half_px, float min_half_px) {
    float drawn_half = max(true_half_px, min_half_px);
    float dist = abs(side) * quad_half_px;             // pixels from the strand centre line
    float inside = drawn_half - dist;                  // signed distance to the nearest edge
    float alpha = saturate(inside + 0.5);
    // thinner than the drawn width: fade by the true width instead of aliasing
    float thin = drawn_half > 0.0 ? saturate(true_half_px / drawn_half) : 0.0;
    return alpha * thin;
}

// Where across the true strand cross-section this pixel is (-1..1), for the cylinder normal.
float strand_cross_coordinate(float side, float quad_half_px, float true_half_px, float min_half_px) {
    float drawn_half = max(max(true_half_px, min_half_px), 1e-6);
    return clamp(side * quad_half_px / drawn_half, -1.0, 1.0);
}

#endif
