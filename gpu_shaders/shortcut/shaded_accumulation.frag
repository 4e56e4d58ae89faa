// ShortCut pass 2: every fragment shaded once and summed by additive blending into one of two
// targets, by where its key falls among the K nearest of pass 1.
// Near (at or in front of the K-th key): the full PCF kernel, weighted by its alpha times the
// transmittance of the near layers in front of it (read from their keys), so the near target
// sums the K nearest's exact front-to-back "over". m fragments with one key (same depth to
// 2^-15, same alpha) each take 1/m of the m layers' joint coverage 1 - (1 - a)^m.
// Tail (behind the K-th): one shadow tap, weighted by its own alpha times the estimate of the
// tail in front of it (shortcut/tail_estimate.glsl: the over of a tail whose alpha is spread
// evenly in depth). The resolve normalizes the tail's sum (its weighted mean colour) and lays it
// under the near layers with the coverage they leave. The gate's depth test keeps most of what
// the estimate leaves out from reaching this shader; the rest is discarded here, as is a
// fragment the near layers leave less than HP_SHORTCUT_HIDDEN of the pixel.
// The nearest layer's fragments leave its depth, shadow and AO (each 1/m of them: their mean).
#include "raster/strand_lighting.glsl"
#include "shortcut/strand_fragment.glsl"
#include "shortcut/tail_estimate.glsl"

layout(location = 0) out vec4 o_near;     // sum of colour * alpha * transmittance in front; its alpha
layout(location = 1) out vec4 o_nearest;  // nearest layer: depth, 1 - shadow, 0, 1 - AO
layout(location = 2) out vec4 o_tail;     // sum of colour * tail weight; the weight

StrandShading shade_fragment(bool filtered) {
    KajiyaKayParams look = look_params(hp_kk_primary, hp_kk_secondary, hp_kk_primary_tint, hp_kk_secondary_tint);
    return shade_strand_with(v_world, v_center, v_tangent, v_color.rgb, strand_fragment_cross(), look, true, filtered);
}

void main() {
    uint alpha8 = strand_fragment_alpha8();
    if (alpha8 == 0u) discard;
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    uint key = shortcut_key(v_depth, alpha8);
    float alpha = float(alpha8) / 255.0;
    float in_front = 1.0;     // transmittance of the near layers in front of this fragment
    int same = 0;             // layers holding this very key
    uint kth = HP_SHORTCUT_EMPTY;
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        uint layer = shortcut_layer(pixel, k);
        if (layer < key) in_front *= 1.0 - key_alpha(layer);
        else if (layer == key) same += 1;
        kth = layer;
    }
    if (in_front < HP_SHORTCUT_HIDDEN) discard;
    o_near = vec4(0.0);
    o_nearest = vec4(0.0);
    o_tail = vec4(0.0);
    if (key > kth) {
        TailSpan tail = tail_span(pixel, kth, in_front);
        float behind = tail_in_front(tail, v_depth);
        if (behind < tail.cut) discard;
        float weight = alpha * behind;
        o_tail = vec4(shade_fragment(false).color * weight, weight);
        return;
    }
    StrandShading s = shade_fragment(true);
    float m = float(max(same, 1));
    float share = same > 1 ? (1.0 - safe_pow(1.0 - alpha, m)) / m : alpha;
    float weight = in_front * share;
    o_near = vec4(s.color * weight, weight);
    if (key <= shortcut_layer(pixel, 0)) {
        o_nearest = vec4(v_depth / m, (1.0 - s.shadow) / m, 0.0, (1.0 - s.ao) / m);
    }
}
