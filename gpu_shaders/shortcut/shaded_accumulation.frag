// ShortCut pass 2: each fragment shaded once, by where its key falls among the K nearest.
//  near (key <= the K-th key): PCF shadows, weighted by the transmittance of the near layers in
//    front of it, read from the depth image's keys (their alphas): additive blending then sums
//    the near layers' exact front-to-back "over". m fragments with one key (same depth to 2^-15,
//    same alpha) each take 1/m of the m layers' joint coverage 1 - (1 - a)^m.
//  tail (behind the K-th key): one shadow tap, weighted by alpha times the transmittance an
//    "over" in depth order would leave it, taking the tail's optical depth ln(T_N / T) (pass 1's
//    product T, the near layers' T_N) as spread evenly from the K-th key to the farthest: a
//    fragment a fraction f of the way in sits behind (T / T_N)^f. The resolve divides by the
//    summed weight (an average of the tail's colours that favours its front, as "over" would).
// A fragment the layers in front leave less than HP_SHORTCUT_HIDDEN of the pixel is counted and
// not shaded (below an 8-bit step; behind an opaque near layer, nothing): the resolve scales the
// near sum to the layers' coverage, and a tail left unshaded covers less than that.
// Every fragment adds 1 to the count; the nearest layer's fragments leave its depth, shadow and
// AO (each 1/m of them: their mean).
#include "raster/strand_lighting.glsl"
#include "shortcut/strand_fragment.glsl"

#define HP_SHORTCUT_HIDDEN (1.0 / 1024.0)

layout(location = 0) out vec4 o_near;     // sum of colour * alpha * transmittance in front; its alpha
layout(location = 1) out vec4 o_tail;     // sum of colour * weight; sum of weight (behind the K-th key)
layout(location = 2) out vec4 o_nearest;  // nearest layer: depth, 1 - shadow, (count: every fragment), 1 - AO

uniform sampler2D hp_shortcut_transmittance;   // pass 1: the pixel's product of (1 - alpha)

// (T / T_N)^f for a fragment a fraction f into the tail (see the header).
float tail_visibility(ivec2 pixel, uint layers[HP_SHORTCUT_LAYERS], float near_transmittance, float depth) {
    float front = key_depth(layers[HP_SHORTCUT_LAYERS - 1]);
    float extent = key_depth(shortcut_layer(pixel, HP_SHORTCUT_FARTHEST)) - front;
    float total = max(texelFetch(hp_shortcut_transmittance, pixel, 0).r, 1e-6);
    float optical_depth = max(log(max(near_transmittance, total) / total), 0.0);
    float f = extent > 0.0 ? saturate((depth - front) / extent) : 0.0;
    return exp(-optical_depth * f);
}

StrandShading shade_fragment(bool filtered) {
    KajiyaKayParams look = look_params(hp_kk_primary, hp_kk_secondary, hp_kk_primary_tint, hp_kk_secondary_tint);
    return shade_strand_with(v_world, v_center, v_tangent, v_color.rgb, strand_fragment_cross(), look, true,
                             filtered);
}

void main() {
    uint alpha8 = strand_fragment_alpha8();
    if (alpha8 == 0u) discard;
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    uint layers[HP_SHORTCUT_LAYERS];
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) layers[k] = shortcut_layer(pixel, k);
    uint key = shortcut_key(v_depth, alpha8);
    float alpha = float(alpha8) / 255.0;
    o_near = vec4(0.0);
    o_tail = vec4(0.0);
    o_nearest = vec4(0.0, 0.0, 1.0, 0.0);
    float in_front = 1.0;     // transmittance of the layers in front of this fragment (near: exact)
    int same = 0;             // layers holding this very key
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        if (layers[k] < key) in_front *= 1.0 - key_alpha(layers[k]);
        else if (layers[k] == key) same += 1;
    }
    if (in_front < HP_SHORTCUT_HIDDEN) return;
    if (key > layers[HP_SHORTCUT_LAYERS - 1]) {
        StrandShading s = shade_fragment(false);
        float weight = alpha * tail_visibility(pixel, layers, in_front, v_depth);
        o_tail = vec4(s.color * weight, weight);
        return;
    }
    StrandShading s = shade_fragment(true);
    float m = float(max(same, 1));
    float share = same > 1 ? (1.0 - safe_pow(1.0 - alpha, m)) / m : alpha;
    float weight = in_front * share;
    o_near = vec4(s.color * weight, weight);
    if (key <= layers[0]) {
        o_nearest = vec4(v_depth / m, (1.0 - s.shadow) / m, 1.0, (1.0 - s.ao) / m);
    }
}
