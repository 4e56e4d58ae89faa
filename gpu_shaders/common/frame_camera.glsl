// The frame's camera, the same for every program drawn from the frame's view: one uniform block,
// written once a frame. Its members are HP_CAMERA_BLOCK, generated from the one description the
// host packs it by (addon/render/shader_interface.py CAMERA_BLOCK, std140): world->camera
// (OpenGL, looks down -Z) and the projection, the eye and its viewing direction, whether the view
// is orthographic (the view vector is -forward everywhere), the near plane's distance along the
// view axis, the viewport in pixels. Its binding is set from the host.
#ifndef HP_COMMON_FRAME_CAMERA_GLSL
#define HP_COMMON_FRAME_CAMERA_GLSL

layout(std140) uniform HpCamera {
    HP_CAMERA_BLOCK
};

#endif
