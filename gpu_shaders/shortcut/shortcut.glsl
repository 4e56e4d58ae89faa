// ShortCut order-independent transparency (TressFX 3, AMD 2016; after Bavoil & Myers' K-buffer):
// the K nearest fragment keys of each pixel in layers 0..K-1 of an r32ui image, kept by atomic
// min, the pixel's fragment count in layer K and its farthest key in layer K + 1 (atomic max).
// Key: the camera depth's float bits with their low 8 mantissa bits replaced by the fragment's
// alpha (unorm8). Positive floats order as their bits, so the min keeps the nearest (to 2^-15
// of the depth), and the alpha rides along: a later pass composites the near layers in order.
#ifndef HP_SHORTCUT_SHORTCUT_GLSL
#define HP_SHORTCUT_SHORTCUT_GLSL

#include "common/math.glsl"

#define HP_SHORTCUT_EMPTY 0xFFFFFFFFu   // a cleared near layer; no key reaches it (its sign bit is 0)
#define HP_SHORTCUT_COUNT (HP_SHORTCUT_LAYERS + HP_SHORTCUT_SLOT_COUNT)        // fragment count (cleared to 0)
#define HP_SHORTCUT_FARTHEST (HP_SHORTCUT_LAYERS + HP_SHORTCUT_SLOT_FARTHEST)  // farthest key (cleared to 0)

// Read-only but in the passes that build it (HP_SHORTCUT_BUILD): loads may then be cached.
#ifdef HP_SHORTCUT_BUILD
layout(r32ui, binding = HP_IMAGE_SHORTCUT_DEPTHS) uniform uimage2DArray hp_shortcut_depths;
#else
layout(r32ui, binding = HP_IMAGE_SHORTCUT_DEPTHS) uniform readonly uimage2DArray hp_shortcut_depths;
#endif

uint alpha_unorm8(float alpha) { return uint(saturate(alpha) * 255.0 + 0.5); }

float key_alpha(uint key) { return float(key & 0xFFu) / 255.0; }

// NaN and negative depths key as 0, infinity as the largest finite float: never the empty key.
uint shortcut_key(float depth, uint alpha8) {
    float d = depth > 0.0 ? min(depth, 3.0e38) : 0.0;
    return (floatBitsToUint(d) & 0xFFFFFF00u) | (alpha8 & 0xFFu);
}

uint shortcut_layer(ivec2 pixel, int k) { return imageLoad(hp_shortcut_depths, ivec3(pixel, k)).r; }

float key_depth(uint key) { return uintBitsToFloat(key & 0xFFFFFF00u); }

#endif
