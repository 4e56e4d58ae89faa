// Fragment-list resolve (TressFX "blend & sort"): the K nearest fragments are kept sorted and
// blended back to front; the rest are blended in list order beneath them. Premultiplied out.
#include "linked_lists/fragment_list.glsl"

uniform float hp_background_depth;

layout(location = 0) out vec4 o_color;  // premultiplied rgba; alpha = coverage
layout(location = 1) out vec4 o_aux;    // nearest camera depth, 1 - its shadow, fragment count, hit

#ifdef HP_AO
// The nodes have no room for the AO (16 bytes, all used), so the AO AOV of the nearest fragment
// is sampled again here at the point its camera depth reconstructs on this pixel's ray.
#include "linked_lists/pixel_ray.glsl"
#include "raster/strand_ao.glsl"
layout(location = 2) out vec4 o_ao;     // 1 - ambient occlusion of the nearest fragment

float nearest_ambient_occlusion(float depth) {
    return saturate(finite_or(strand_ambient_occlusion(pixel_point_at_depth(depth)), 1.0));
}
#endif

void main() {
    vec4 near_rgba[HP_SORTED_FRAGMENTS];
    float near_depth[HP_SORTED_FRAGMENTS];
    int kept = 0;
    vec4 tail = vec4(0.0);
    float nearest = hp_background_depth;
    float nearest_shadow = 1.0;
    int count = 0;

    uint index = imageLoad(hp_fragment_heads, ivec2(gl_FragCoord.xy)).r;
    while (index != HP_LIST_END && index < hp_node_capacity) {
        Fragment f = unpack_fragment(hp_fragment_nodes[index]);
        count += 1;
        if (f.depth < nearest) {
            nearest = f.depth;
            nearest_shadow = f.shadow;
        }
        vec4 rgba = f.rgba;
        float depth = f.depth;
        if (kept == HP_SORTED_FRAGMENTS) {
            if (depth < near_depth[HP_SORTED_FRAGMENTS - 1]) {
                // evict the farthest kept fragment into the tail, keep this one
                vec4 evicted = near_rgba[HP_SORTED_FRAGMENTS - 1];
                tail = evicted + (1.0 - evicted.a) * tail;
                kept -= 1;
            } else {
                tail = rgba + (1.0 - rgba.a) * tail;
                rgba.a = -1.0;
            }
        }
        if (rgba.a >= 0.0) {
            int j = kept;
            while (j > 0 && near_depth[j - 1] > depth) {
                near_rgba[j] = near_rgba[j - 1];
                near_depth[j] = near_depth[j - 1];
                j -= 1;
            }
            near_rgba[j] = rgba;
            near_depth[j] = depth;
            kept += 1;
        }
        // Each node links to an older one (a lower index): the walk always ends.
        if (f.next != HP_LIST_END && f.next >= index) break;
        index = f.next;
    }

    vec4 result = tail;
    for (int i = kept - 1; i >= 0; --i) {
        result = near_rgba[i] + (1.0 - near_rgba[i].a) * result;
    }
    result = clamp(result, vec4(0.0), vec4(65000.0, 65000.0, 65000.0, 1.0));
    o_color = result;
    o_aux = count > 0 ? vec4(max(nearest, 1e-20), 1.0 - nearest_shadow, float(count), 1.0) : vec4(0.0);
#ifdef HP_AO
    o_ao = count > 0 ? vec4(1.0 - nearest_ambient_occlusion(nearest), 0.0, 0.0, 1.0) : vec4(0.0);
#endif
}
