// Deferred fragment-list node (20 bytes, five words; TressFX's deferred OIT): what the resolve
// needs to shade the fragment, stored by the build without shading it.
//   0 camera depth (float bits)     1 next node index
//   2 tangent, octahedral 12+12 bits, and the object's index (8 bits: its look in the resolve)
//   3 sqrt(rgb) as unorm 11, 11, 10 bits (sqrt: the dark end keeps its precision)
//   4 half(signed distance from the centre line, world units), the cross-section coordinate
//     (-1..1) as snorm8 and the coverage alpha as unorm8
// The world point is rebuilt in the resolve from the pixel and the depth, the centre line from
// it, the tangent and that distance.
#ifndef HP_TRANSPARENCY_DEFERRED_NODE_GLSL
#define HP_TRANSPARENCY_DEFERRED_NODE_GLSL

#include "common/math.glsl"

#if HP_DEFERRED_NODE_WORDS != 5
#error "HP_DEFERRED_NODE_WORDS must be 5: the five words listed above"
#endif

layout(std430, binding = HP_SSBO_FRAGMENT_NODES) coherent buffer FragmentWords { uint hp_fragment_words[]; };

vec2 octahedral_encode(vec3 n) {
    n /= max(abs(n.x) + abs(n.y) + abs(n.z), 1e-20);
    vec2 e = n.xy;
    if (n.z < 0.0) e = (1.0 - abs(n.yx)) * vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
    return clamp(e, -1.0, 1.0);
}

vec3 octahedral_decode(vec2 e) {
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    float t = saturate(-n.z);
    n.xy += vec2(n.x >= 0.0 ? -t : t, n.y >= 0.0 ? -t : t);
    return safe_normalize(n, vec3(0.0, 0.0, 1.0));
}

struct DeferredFragment {
    float depth;
    uint next;
    vec3 tangent;
    uint object;
    vec3 color;       // linear, not premultiplied
    float alpha;
    float cross_coord;
    float center_offset;
};

void store_deferred(uint index, DeferredFragment f) {
    vec2 oct = octahedral_encode(safe_normalize(f.tangent, vec3(0.0, 0.0, 1.0))) * 0.5 + 0.5;
    uvec2 q = uvec2(oct * 4095.0 + 0.5);
    uint base = index * uint(HP_DEFERRED_NODE_WORDS);
    hp_fragment_words[base] = floatBitsToUint(max(f.depth, 0.0));
    hp_fragment_words[base + 1u] = f.next;
    hp_fragment_words[base + 2u] = q.x | (q.y << 12) | (min(f.object, 255u) << 24);
    uvec3 c = uvec3(sqrt(clamp(f.color, vec3(0.0), vec3(1.0))) * vec3(2047.0, 2047.0, 1023.0) + 0.5);
    hp_fragment_words[base + 3u] = c.r | (c.g << 11) | (c.b << 22);
    uint u = uint(int(round(clamp(f.cross_coord, -1.0, 1.0) * 127.0)) & 0xFF);
    uint a = uint(saturate(f.alpha) * 255.0 + 0.5);
    hp_fragment_words[base + 4u] = (packHalf2x16(vec2(clamp(f.center_offset, -65000.0, 65000.0), 0.0)) & 0xFFFFu)
                                   | (u << 16) | (a << 24);
}

DeferredFragment load_deferred(uint index) {
    uint base = index * uint(HP_DEFERRED_NODE_WORDS);
    DeferredFragment f;
    f.depth = uintBitsToFloat(hp_fragment_words[base]);
    f.next = hp_fragment_words[base + 1u];
    uint t = hp_fragment_words[base + 2u];
    f.tangent = octahedral_decode(vec2(float(t & 4095u), float((t >> 12) & 4095u)) / 4095.0 * 2.0 - 1.0);
    f.object = t >> 24;
    uint c = hp_fragment_words[base + 3u];
    vec3 root = vec3(float(c & 2047u), float((c >> 11) & 2047u), float(c >> 22)) / vec3(2047.0, 2047.0, 1023.0);
    f.color = root * root;
    uint w = hp_fragment_words[base + 4u];
    f.center_offset = finite_or(unpackHalf2x16(w & 0xFFFFu).x, 0.0);
    int u = int(w << 8) >> 24;                       // the snorm8 in bits 16..23, sign-extended
    f.cross_coord = clamp(float(u) / 127.0, -1.0, 1.0);
    f.alpha = float(w >> 24) / 255.0;
    return f;
}

#endif
