// Depth of the nearest strand per pixel, no shading: the opaque pass's depth pre-pass, so that
// its shaded draw runs the Kajiya-Kay and shadow lookups once per pixel, not once per layer.
#ifdef HP_LOD_DITHER
#include "lod/bayer_dither.glsl"
#endif

void main() {
#ifdef HP_LOD_DITHER
    if (!lod_pixel_is_raster(gl_FragCoord.xy)) discard;
#endif
}
