// ShortCut's tail estimate: the fragments behind the K-th layer, their alpha taken as spread
// evenly in depth from the K-th to the farthest key, so that a tail fragment at depth d sees
// (T / T_N)^s of the tail in front of it, s = (d - d_K) / (d_far - d_K): T the whole pixel's
// transmittance (pass 1's product), T_N the near layers'. The shading pass weighs each tail
// fragment by its alpha times this; the gate and the shading pass both leave out the fragments
// whose estimate is under the cut (together they would add about that share of the tail's mean).
#ifndef HP_SHORTCUT_TAIL_ESTIMATE_GLSL
#define HP_SHORTCUT_TAIL_ESTIMATE_GLSL

#include "shortcut/shortcut.glsl"

#define HP_SHORTCUT_HIDDEN (1.0 / 1024.0)     // of the pixel: a fragment behind less is not shaded
#define HP_SHORTCUT_TAIL_CUT (1.0 / 64.0)    // of the tail's front: a tail fragment under it is not

uniform sampler2D hp_shortcut_transmittance;

struct TailSpan {
    float kth_depth;      // camera depth of the K-th key
    float span;           // from it to the farthest key
    float transmittance;  // T / T_N: the whole tail's
    float cut;            // the estimate under which a tail fragment is left out
};

TailSpan tail_span(ivec2 pixel, uint kth, float near_transmittance) {
    TailSpan t;
    t.kth_depth = key_depth(kth);
    t.span = max(key_depth(shortcut_layer(pixel, HP_SHORTCUT_FARTHEST)) - t.kth_depth, 0.0);
    float total = saturate(finite_or(texelFetch(hp_shortcut_transmittance, pixel, 0).r, 0.0));
    t.transmittance = near_transmittance > 1e-20 ? saturate(total / near_transmittance) : 0.0;
    t.cut = max(HP_SHORTCUT_TAIL_CUT, HP_SHORTCUT_HIDDEN / max(near_transmittance, 1e-20));
    return t;
}

float tail_in_front(TailSpan t, float depth) {
    float along = t.span > 1e-20 ? saturate((depth - t.kth_depth) / t.span) : 0.0;
    return safe_pow(t.transmittance, along);
}

// The camera depth past which every tail fragment's estimate is under the cut (3e38: none).
float tail_cut_depth(TailSpan t) {
    if (t.cut >= 1.0) return t.kth_depth;
    float falls = log(max(t.transmittance, 1e-30));   // <= 0
    if (falls > log(t.cut)) return 3.0e38;            // the whole tail stays over the cut
    return t.kth_depth + t.span * log(t.cut) / min(falls, -1e-20);
}

#endif
