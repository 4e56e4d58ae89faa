// ShortCut pass 2: the fragments at or in front of the K-th key (the rest never get here: the
// gate's depth test rejects them before the shader runs), each shaded with PCF and weighted by
// the transmittance of the near layers in front of it, read from the depth image's keys (their
// alphas): additive blending then sums the near layers' exact front-to-back "over". m fragments
// with one key (same depth to 2^-15, same alpha) each take 1/m of the m layers' joint coverage
// 1 - (1 - a)^m. The tail behind is not shaded: the resolve gives it the colour of the K-th
// layer, the deepest one shaded, darkened by the shadow maps between it and the tail's middle
// (one lookup per pixel), over the coverage pass 1's product leaves it.
// A fragment the layers in front leave less than HP_SHORTCUT_HIDDEN of the pixel is not shaded.
// The nearest layer's fragments leave its depth, shadow and AO (each 1/m of them: their mean).
#include "raster/strand_lighting.glsl"
#include "shortcut/strand_fragment.glsl"

#define HP_SHORTCUT_HIDDEN (1.0 / 1024.0)

layout(location = 0) out vec4 o_near;     // sum of colour * alpha * transmittance in front; its alpha
layout(location = 1) out vec4 o_nearest;  // nearest layer: depth, 1 - shadow, K-th layer's shadow, 1 - AO
layout(location = 2) out vec4 o_deepest;  // K-th layer: its colour (the tail's stand-in), 1

StrandShading shade_fragment() {
    KajiyaKayParams look = look_params(hp_kk_primary, hp_kk_secondary, hp_kk_primary_tint, hp_kk_secondary_tint);
    return shade_strand_with(v_world, v_center, v_tangent, v_color.rgb, strand_fragment_cross(), look, true, true);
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
    o_nearest = vec4(0.0);
    o_deepest = vec4(0.0);
    float in_front = 1.0;     // transmittance of the layers in front of this fragment (near: exact)
    int same = 0;             // layers holding this very key
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        if (layers[k] < key) in_front *= 1.0 - key_alpha(layers[k]);
        else if (layers[k] == key) same += 1;
    }
    if (in_front < HP_SHORTCUT_HIDDEN || key > layers[HP_SHORTCUT_LAYERS - 1]) discard;
    StrandShading s = shade_fragment();
    float m = float(max(same, 1));
    float share = same > 1 ? (1.0 - safe_pow(1.0 - alpha, m)) / m : alpha;
    float weight = in_front * share;
    o_near = vec4(s.color * weight, weight);
    o_deepest = vec4(s.shadow * weight, 0.0, 0.0, 0.0);
    if (key <= layers[0]) {
        o_nearest = vec4(v_depth / m, (1.0 - s.shadow) / m, 0.0, (1.0 - s.ao) / m);
    }

}
