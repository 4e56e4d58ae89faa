// A stable 4x4 Bayer threshold per pixel (no noise crawl between frames): a pixel keeps a
// surface drawn with weight w when its threshold is below w, so the kept pixels approach
// the share w without blending.
#ifndef HP_COMMON_BAYER_GLSL
#define HP_COMMON_BAYER_GLSL

const int HP_BAYER_4X4[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);

bool bayer_keeps(vec2 frag_coord, float weight) {
    ivec2 p = ivec2(floor(frag_coord)) & 3;
    return (float(HP_BAYER_4X4[p.y * 4 + p.x]) + 0.5) / 16.0 < weight;
}

#endif
