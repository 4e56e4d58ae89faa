// The LoD band's dither: a pixel takes an object's strands when its Bayer threshold is below
// the object's raster weight, and its volume otherwise, so the two paths split the pixels by
// the weight.
#ifndef HP_LOD_BAYER_DITHER_GLSL
#define HP_LOD_BAYER_DITHER_GLSL

#include "common/bayer.glsl"

uniform float hp_lod_raster_weight;   // 1: strands only, 0: volume only

bool lod_pixel_is_raster(vec2 frag_coord) { return bayer_keeps(frag_coord, hp_lod_raster_weight); }

#endif
