// ShortCut pass 1: insert the fragment's key into its pixel's K nearest (the atomic-min chain:
// each layer keeps the smaller key and passes the larger one down, so the layers stay sorted
// whatever the arrival order), count the fragment, keep the farthest key, and multiply the pixel's transmittance by
// 1 - alpha (the target blends ZERO, SRC_COLOR and clears to 1). No shading here.
#define HP_SHORTCUT_BUILD
#include "shortcut/strand_fragment.glsl"

layout(location = 0) out vec4 o_transmittance;

void main() {
    uint alpha8 = strand_fragment_alpha8();
    if (alpha8 == 0u) discard;
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    uint key = shortcut_key(v_depth, alpha8);
    imageAtomicAdd(hp_shortcut_depths, ivec3(pixel, HP_SHORTCUT_COUNT), 1u);
    if (key > shortcut_layer(pixel, HP_SHORTCUT_FARTHEST)) {
        imageAtomicMax(hp_shortcut_depths, ivec3(pixel, HP_SHORTCUT_FARTHEST), key);
    }
    // A key at or past the K-th can never enter (the layers only ever get nearer): no atomics.
    bool enters = key < shortcut_layer(pixel, HP_SHORTCUT_LAYERS - 1);
    for (int k = 0; enters && k < HP_SHORTCUT_LAYERS; ++k) {
        uint old = imageAtomicMin(hp_shortcut_depths, ivec3(pixel, k), key);
        if (old == HP_SHORTCUT_EMPTY) break;
        key = max(key, old);
    }
    o_transmittance = vec4(1.0 - float(alpha8) / 255.0);
}
