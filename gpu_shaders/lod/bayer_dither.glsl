// The LoD band's dither (a stable 4x4 Bayer pattern, no noise crawl between frames): a pixel
// takes an object's strands when its threshold is below the object's raster weight, and its
// volume otherwise, so the two paths split the pixels by the weight.
#ifndef HP_LOD_BAYER_DITHER_GLSL
#define HP_LOD_BAYER_DITHER_GLSL

uniform float hp_lod_raster_weight;   // 1: strands only, 0: volume only

const int HP_BAYER_4X4[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);

bool lod_pixel_is_raster(vec2 frag_coord) {
    ivec2 p = ivec2(floor(frag_coord)) & 3;
    return (float(HP_BAYER_4X4[p.y * 4 + p.x]) + 0.5) / 16.0 < hp_lod_raster_weight;
}

#endif
