// The frame's layers composited by depth: per pixel the nearer of the strand layer and the
// volume layer goes "over" the farther (premultiplied; on a tie the strands are in front). The
// result goes to the renderer's own target (colour, camera depth) or "over" the host's
// framebuffer, depth-tested against the host's depth (HP_HOST_DEPTH: gl_FragDepth from the
// hair's camera depth), so the host's meshes hide the hair behind them; HP_HOST_DISPLAY encodes
// the colour for a host whose image is in display space (Blender's overlays). HP_SCENE (a headless
// frame with meshes): the result goes "over" the mesh layer, whose depth stands where no hair is
// (the strands and the volume already dropped what the meshes hide).
uniform sampler2D hp_raster_color;   // premultiplied rgba
uniform sampler2D hp_raster_aux;     // camera depth in x (above zero where a strand is)
uniform sampler2D hp_volume_color;   // premultiplied rgba
uniform sampler2D hp_volume_depth;   // camera depth (the background where nothing drew)
uniform int hp_has_raster;
uniform int hp_has_volume;
uniform ivec2 hp_layer_offset;       // the target's pixel of the layers' (0, 0)
uniform float hp_background_depth;

#ifdef HP_SCENE
uniform sampler2D hp_scene_color;    // the mesh layer: opaque where a mesh is
uniform sampler2D hp_scene_depth;    // its camera depth (the background where no mesh is)
#endif

layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_depth;   // camera depth in x (the renderer's own target)

#ifdef HP_HOST_DEPTH
#include "common/host_over.glsl"
uniform vec4 hp_depth_projection;    // projection rows 2 and 3, z and w columns: z_ndc from depth
uniform float hp_depth_bias;         // fraction of the depth the hair is pulled toward the camera
uniform vec4 hp_passepartout;        // the camera frame in the target's region (x0, y0, x1, y1)
uniform float hp_passepartout_alpha; // 0: no passepartout
#ifdef HP_HOST_DISPLAY
uniform vec4 hp_display;             // exposure scale, 1 / gamma, sRGB OETF, framebuffer encodes sRGB
#endif
#endif

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - hp_layer_offset;
    vec4 raster = vec4(0.0);
    float raster_depth = hp_background_depth;
    if (hp_has_raster == 1) {
        raster = texelFetch(hp_raster_color, p, 0);
        vec4 aux = texelFetch(hp_raster_aux, p, 0);
        raster_depth = aux.x > 0.0 ? aux.x : hp_background_depth;
    }
    vec4 volume = vec4(0.0);
    float volume_depth = hp_background_depth;
    if (hp_has_volume == 1) {
        volume = texelFetch(hp_volume_color, p, 0);
        volume_depth = texelFetch(hp_volume_depth, p, 0).x;
    }
    bool raster_near = raster_depth <= volume_depth;
    vec4 near = raster_near ? raster : volume;
    vec4 far = raster_near ? volume : raster;
    o_color = near + far * (1.0 - near.a);
    float depth = max(raster_depth, volume_depth);
    if (volume.a > 0.0) depth = volume_depth;
    if (raster.a > 0.0 && (volume.a <= 0.0 || raster_near)) depth = raster_depth;
#ifdef HP_SCENE
    vec4 scene = texelFetch(hp_scene_color, p, 0);
    if (!(o_color.a > 0.0)) depth = texelFetch(hp_scene_depth, p, 0).x;
    o_color += scene * (1.0 - o_color.a);
#endif
    o_depth = vec4(depth, 0.0, 0.0, 1.0);
#ifdef HP_HOST_DEPTH
    if (!(o_color.a > 0.0)) discard;
    gl_FragDepth = host_window_depth(depth, hp_depth_projection, hp_depth_bias);
#ifdef HP_HOST_DISPLAY
    o_color = host_display_encode(o_color, hp_display);
#endif
    o_color = host_passepartout(o_color, gl_FragCoord.xy - vec2(hp_layer_offset), hp_passepartout,
                                hp_passepartout_alpha);
#endif
}
