// Per-pixel linked lists (Yang et al., "Real-Time Concurrent Linked List Construction on the
// GPU", EGSR 2010) as in TressFX: head-pointer image, node pool, atomic counter.
// Shaded node (16 bytes): packHalf2x16(r, g); half(b) | alpha unorm8 << 16 | shadow unorm8 << 24;
// camera depth (float bits); next node index. HP_DEFERRED: what shading needs instead
// (linked_lists/deferred_node.glsl).
#ifndef HP_TRANSPARENCY_FRAGMENT_LIST_GLSL
#define HP_TRANSPARENCY_FRAGMENT_LIST_GLSL

#include "common/math.glsl"

// HP_LIST_END (an empty list's head, the last node's next) and HP_NODE_WORDS come from
// addon/render/shader_interface.py; a shaded node is one uvec4.
#if HP_NODE_WORDS != 4
#error "HP_NODE_WORDS must be 4: a shaded fragment-list node is one uvec4"
#endif

layout(r32ui, binding = HP_IMAGE_FRAGMENT_HEADS) uniform coherent uimage2D hp_fragment_heads;
#ifndef HP_DEFERRED
layout(std430, binding = HP_SSBO_FRAGMENT_NODES) coherent buffer FragmentNodes { uvec4 hp_fragment_nodes[]; };
#endif
layout(std430, binding = HP_SSBO_FRAGMENT_COUNTER) coherent buffer FragmentCounter { uint hp_fragment_counter; };
uniform uint hp_node_capacity;

uvec4 pack_fragment(vec3 rgb, float alpha, float shadow, float depth, uint next) {
    vec3 c = clamp(rgb, vec3(0.0), vec3(65000.0));
    uint a = uint(saturate(alpha) * 255.0 + 0.5);
    uint s = uint(saturate(shadow) * 255.0 + 0.5);
    uint b_half = packHalf2x16(vec2(c.b, 0.0)) & 0xFFFFu;
    return uvec4(packHalf2x16(c.rg), b_half | (a << 16) | (s << 24), floatBitsToUint(max(depth, 0.0)), next);
}

struct Fragment {
    vec4 rgba;     // premultiplied
    float shadow;
    float depth;
    uint next;
};

Fragment unpack_fragment(uvec4 node) {
    Fragment f;
    vec2 rg = unpackHalf2x16(node.x);
    float b = unpackHalf2x16(node.y & 0xFFFFu).x;
    float a = float((node.y >> 16) & 0xFFu) / 255.0;
    vec3 rgb = clamp(vec3(rg, b), vec3(0.0), vec3(65000.0));
    f.rgba = vec4(rgb * a, a);
    f.shadow = float(node.y >> 24) / 255.0;
    f.depth = uintBitsToFloat(node.z);
    f.next = node.w;
    return f;
}

#endif
