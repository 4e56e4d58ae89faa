// ShortCut resolve: the K nearest layers' exact front-to-back "over" (pass 2's near sum), then
// the tail beneath them: its weighted mean colour (pass 2's tail sum over its weight, every
// tail fragment shaded with one shadow tap) over the coverage the near layers leave it. With
// T_N the near layers' transmittance (from their keys) and T the whole pixel's (pass 1's
// product), the near layers cover 1 - T_N and the tail T_N (1 - T / T_N) = T_N - T:
//   rgb = near.rgb / near.a * (1 - T_N) + tail.rgb / tail.a * (T_N - T),   alpha = 1 - T.
// near.a is 1 - T_N already (pass 2 weighs each near fragment by the alphas in front of it); the
// normalization only matters where hidden fragments were left unshaded.
// At most K fragments: no tail, and the image is the exact sorted "over" of the pixel's
// fragments (the same unorm8 alphas the lists use). Premultiplied RGBA and the aux vec4 out, as
// the linked-list resolve writes them.
#include "shortcut/shortcut.glsl"

uniform sampler2D hp_shortcut_near;
uniform sampler2D hp_shortcut_nearest;
uniform sampler2D hp_shortcut_tail;
uniform sampler2D hp_shortcut_transmittance;

layout(location = 0) out vec4 o_color;  // premultiplied rgba; alpha = coverage
layout(location = 1) out vec4 o_aux;    // nearest camera depth, 1 - its shadow, fragment count, hit
#ifdef HP_AO
layout(location = 2) out vec4 o_ao;     // 1 - ambient occlusion of the nearest fragment
#endif

void main() {
    ivec2 pixel = ivec2(gl_FragCoord.xy);
    o_color = vec4(0.0);
    o_aux = vec4(0.0);
#ifdef HP_AO
    o_ao = vec4(0.0);
#endif
    if (shortcut_layer(pixel, 0) == HP_SHORTCUT_EMPTY) return;
    float near_transmittance = 1.0;
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        uint layer = shortcut_layer(pixel, k);
        if (layer != HP_SHORTCUT_EMPTY) near_transmittance *= 1.0 - key_alpha(layer);
    }
    bool has_tail = shortcut_layer(pixel, HP_SHORTCUT_LAYERS - 1) != HP_SHORTCUT_EMPTY;
    float total = saturate(finite_or(texelFetch(hp_shortcut_transmittance, pixel, 0).r, 0.0));
    float tail_coverage = has_tail ? max(near_transmittance - total, 0.0) : 0.0;
    float near_coverage = 1.0 - near_transmittance;
    vec4 near = texelFetch(hp_shortcut_near, pixel, 0);
    vec4 tail = texelFetch(hp_shortcut_tail, pixel, 0);
    vec3 near_mean = near.a > 1e-12 ? near.rgb / near.a : vec3(0.0);
    // A tail left all unshaded (hidden behind the near layers) takes their colour.
    vec3 tail_mean = tail.a > 1e-12 ? tail.rgb / tail.a : near_mean;
    vec3 rgb = near_mean * near_coverage + tail_mean * tail_coverage;
    vec4 result = vec4(finite_color(rgb), saturate(finite_or(near_coverage + tail_coverage, 0.0)));
    o_color = clamp(result, vec4(0.0), vec4(65000.0, 65000.0, 65000.0, 1.0));
    vec4 nearest = texelFetch(hp_shortcut_nearest, pixel, 0);
    float count = float(shortcut_layer(pixel, HP_SHORTCUT_COUNT));
    o_aux = vec4(max(finite_or(nearest.x, 0.0), 1e-20), saturate(finite_or(nearest.y, 0.0)), count, 1.0);
#ifdef HP_AO
    o_ao = vec4(saturate(finite_or(nearest.w, 0.0)), 0.0, 0.0, 1.0);
#endif
}
