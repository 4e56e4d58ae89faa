// Depth of the nearest strand per pixel, no shading: the opaque pass's depth pre-pass, so that
// its shaded draw runs the Kajiya-Kay and shadow lookups once per pixel, not once per layer.
#include "common/bayer.glsl"
#include "common/scene_depth.glsl"
#ifdef HP_LOD_DITHER
#include "lod/bayer_dither.glsl"
#endif

in float v_depth;
flat in float v_fade;

void main() {
    if (behind_scene(v_depth)) discard;                                 // a mesh hides it
    if (v_fade < 1.0 && !bayer_keeps(gl_FragCoord.xy, v_fade)) discard;   // as the opaque strands do
#ifdef HP_LOD_DITHER
    if (!lod_pixel_is_raster(gl_FragCoord.xy)) discard;
#endif
}
