// Deferred fragment-list resolve (TressFX's deferred "blend & sort"): the walk keeps the
// HP_SORTED_FRAGMENTS nearest nodes sorted by depth, unshaded; every other fragment is shaded
// with the cheap term (one shadow tap) and blended beneath them in list order; then the kept
// ones are shaded fully (the PCF kernel) and blended back to front over that tail. Each
// fragment's look comes from its object's entry in the look arrays. Premultiplied out.
#include "raster/strand_lighting.glsl"
#include "linked_lists/fragment_list.glsl"
#include "linked_lists/deferred_node.glsl"
#include "linked_lists/pixel_ray.glsl"

uniform float hp_background_depth;
uniform vec3 hp_object_primary[HP_DEFERRED_OBJECTS];      // shift, exponent, strength
uniform vec3 hp_object_secondary[HP_DEFERRED_OBJECTS];
uniform vec3 hp_object_primary_tint[HP_DEFERRED_OBJECTS];
uniform vec3 hp_object_secondary_tint[HP_DEFERRED_OBJECTS];
uniform int hp_object_shadowed[HP_DEFERRED_OBJECTS];     // 0: the object's look reads no shadow map

layout(location = 0) out vec4 o_color;  // premultiplied rgba; alpha = coverage
layout(location = 1) out vec4 o_aux;    // nearest camera depth, 1 - its shadow, fragment count, hit
#ifdef HP_AO
layout(location = 2) out vec4 o_ao;     // 1 - ambient occlusion of the nearest fragment
#endif

StrandShading shade_fragment(DeferredFragment f, PixelRay ray, bool filtered) {
    uint o = min(f.object, uint(HP_DEFERRED_OBJECTS - 1));
    vec3 world = point_at_depth(ray, f.depth);
    vec3 side = safe_normalize(cross(f.tangent, view_vector(world)), any_perpendicular(f.tangent));
    vec3 center = world - side * f.center_offset;
    KajiyaKayParams k = look_params(hp_object_primary[o], hp_object_secondary[o], hp_object_primary_tint[o],
                                    hp_object_secondary_tint[o]);
    return shade_strand_with(world, center, f.tangent, f.color, f.cross_coord, k, hp_object_shadowed[o] != 0,
                             filtered);
}

vec4 premultiplied(DeferredFragment f, StrandShading s) { return vec4(s.color * f.alpha, f.alpha); }

void main() {
    uint near_index[HP_SORTED_FRAGMENTS];
    float near_depth[HP_SORTED_FRAGMENTS];
    int kept = 0;
    vec4 tail = vec4(0.0);
    int count = 0;
    PixelRay ray = pixel_ray();

    uint index = imageLoad(hp_fragment_heads, ivec2(gl_FragCoord.xy)).r;
    while (index != HP_LIST_END && index < hp_node_capacity) {
        DeferredFragment f = load_deferred(index);
        count += 1;
        uint entering = index;
        float depth = f.depth;
        if (kept == HP_SORTED_FRAGMENTS) {
            uint behind = entering;
            if (depth < near_depth[HP_SORTED_FRAGMENTS - 1]) {
                behind = near_index[HP_SORTED_FRAGMENTS - 1];   // the farthest kept one leaves
                kept -= 1;
            } else {
                entering = HP_LIST_END;
            }
            DeferredFragment b = behind == index ? f : load_deferred(behind);
            vec4 rgba = premultiplied(b, shade_fragment(b, ray, false));
            tail = rgba + (1.0 - rgba.a) * tail;
        }
        if (entering != HP_LIST_END) {
            int j = kept;
            while (j > 0 && near_depth[j - 1] > depth) {
                near_index[j] = near_index[j - 1];
                near_depth[j] = near_depth[j - 1];
                j -= 1;
            }
            near_index[j] = entering;
            near_depth[j] = depth;
            kept += 1;
        }
        // Each node links to an older one (a lower index): the walk always ends.
        if (f.next != HP_LIST_END && f.next >= index) break;
        index = f.next;
    }

    vec4 result = tail;
    float nearest_shadow = 1.0;
    for (int i = kept - 1; i >= 0; --i) {
        DeferredFragment f = load_deferred(near_index[i]);
        StrandShading s = shade_fragment(f, ray, true);
        vec4 rgba = premultiplied(f, s);
        result = rgba + (1.0 - rgba.a) * result;
        nearest_shadow = s.shadow;
    }
    result = clamp(result, vec4(0.0), vec4(65000.0, 65000.0, 65000.0, 1.0));
    o_color = result;
    float nearest = kept > 0 ? near_depth[0] : hp_background_depth;
    o_aux = count > 0 ? vec4(max(nearest, 1e-20), 1.0 - nearest_shadow, float(count), 1.0) : vec4(0.0);
#ifdef HP_AO
    o_ao = count > 0 ? vec4(1.0 - saturate(finite_or(strand_ambient_occlusion(point_at_depth(ray, nearest)), 1.0)),
                            0.0, 0.0, 1.0) : vec4(0.0);
#endif
}
