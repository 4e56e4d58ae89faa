// The offscreen path's frame "over" Blender's viewport (a gpu-module shader: its inputs are
// declared by the GPUShaderCreateInfo in addon/blender/offscreen.py). The frame's colour is
// linear premultiplied and its depth the camera depth, both with row 0 at the top, of the
// frame's rectangle whose lower left is hp_rect_origin in the region (render/hand_over.py); the depth
// becomes the viewport's window depth for Blender's depth test, the colour the viewport's
// display space (srgbTarget: Blender's framebuffer encodes writes to sRGB itself).
#include "common/host_over.glsl"

void main() {
    ivec2 size = textureSize(hp_color, 0);
    ivec2 p = ivec2(gl_FragCoord.xy) - hp_offset - hp_rect_origin;   // the texture holds the hair's rectangle
    if (p.x < 0 || p.y < 0 || p.x >= size.x || p.y >= size.y) discard;
    p.y = size.y - 1 - p.y;
    vec4 color = texelFetch(hp_color, p, 0);
    if (!(color.a > 0.0)) discard;
    gl_FragDepth = host_window_depth(texelFetch(hp_depth, p, 0).x, hp_depth_projection, hp_depth_bias);
    fragColor = host_passepartout(host_display_encode(color, vec4(hp_display.xyz, srgbTarget ? 1.0 : 0.0)),
                                  gl_FragCoord.xy - vec2(hp_offset), hp_passepartout, hp_passepartout_alpha);
}
