// ShortCut's gate (after TressFX 3's "depths resolve", which writes the K-th depth): the depth
// past which no fragment of the pixel is shaded, written as the window depth of a depth buffer,
// so that the shading pass's depth test (LEQUAL, no depth writes) rejects those fragments
// before their shader runs. That depth is the K-th key's where the near layers hide the rest,
// else where the tail estimate falls under its cut (tail_estimate.glsl); a pixel with fewer than
// K keys lets everything through. The key's depth is truncated (2^-15 relative) and the strands'
// window depth rasterized: the gate sits HP_GATE_SLACK of the depth farther, and the shader
// sorts out the few fragments past the cut that pass.
#include "shortcut/tail_estimate.glsl"
#include "common/host_over.glsl"

#define HP_GATE_SLACK 2e-4

uniform vec4 hp_depth_projection;    // projection rows 2 and 3, z and w columns

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    float near_transmittance = 1.0;
    uint kth = HP_SHORTCUT_EMPTY;
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        kth = shortcut_layer(pixel, k);
        if (kth != HP_SHORTCUT_EMPTY) near_transmittance *= 1.0 - key_alpha(kth);
    }
    float cut = kth == HP_SHORTCUT_EMPTY ? 3.0e38 : tail_cut_depth(tail_span(pixel, kth, near_transmittance));
    gl_FragDepth = cut >= 3.0e38 ? 1.0 : host_window_depth(cut, hp_depth_projection, -HP_GATE_SLACK);
}
