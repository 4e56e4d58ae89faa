// The frame's shading parameters, the same for every strand-shading program and object: one
// uniform block, written once a frame. Its members are HP_SHADING_BLOCK, generated from the one
// description the host packs it by (addon/render/shader_interface.py SHADING_BLOCK, std140): the
// lights (hp_light_count of them; hp_light_position w: the kind, HP_LIGHT_*; direction w and
// radiance w: the spot cone's cosines), their shadow cameras and atlas tiles, the ambient, the
// Kajiya-Kay diffuse weight and the ADSM parameters. Its binding is set from the host.
#ifndef HP_RASTER_FRAME_SHADING_GLSL
#define HP_RASTER_FRAME_SHADING_GLSL

layout(std140) uniform HpShading {
    HP_SHADING_BLOCK
};

#endif
