// ShortCut's gate (TressFX 3's "depths resolve"): the K-th nearest key of each pixel written as
// the window depth of a depth buffer, so that the shading pass's depth test (LEQUAL, no depth
// writes) rejects every fragment behind it before its shader runs: only the K nearest of a
// pixel are shaded. The key's depth is truncated (2^-15 relative) and the strands' window
// depth rasterized: the gate sits HP_GATE_SLACK of the depth farther, and the shader sorts out
// the few tail fragments that pass. A pixel with fewer than K keys lets everything through.
#include "shortcut/shortcut.glsl"
#include "common/host_over.glsl"

#define HP_GATE_SLACK 2e-4

uniform vec4 hp_depth_projection;    // projection rows 2 and 3, z and w columns

void main() {
    uint kth = shortcut_layer(ivec2(gl_FragCoord.xy), HP_SHORTCUT_LAYERS - 1);
    gl_FragDepth = kth == HP_SHORTCUT_EMPTY ? 1.0
                 : host_window_depth(key_depth(kth), hp_depth_projection, -HP_GATE_SLACK);
}
