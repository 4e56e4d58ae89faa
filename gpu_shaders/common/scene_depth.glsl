// The meshes a headless frame draws beside the hair (programs built with HP_SCENE_DEPTH): their
// camera depth per pixel (the mesh layer, passes/mesh_surfaces.py), so a hair fragment behind a
// head is dropped before it is shaded, stored or counted. Without the define nothing is hidden.
#ifndef HP_COMMON_SCENE_DEPTH_GLSL
#define HP_COMMON_SCENE_DEPTH_GLSL

#ifdef HP_SCENE_DEPTH
uniform sampler2D hp_scene_depth;   // R32F camera depth of the nearest mesh (background: far)

bool behind_scene(float camera_depth) {
    return camera_depth > texelFetch(hp_scene_depth, ivec2(gl_FragCoord.xy), 0).r;
}
#else
bool behind_scene(float camera_depth) { return false; }
#endif

#endif
