// The scene's meshes from the frame's camera: one triangle corner per vertex (position, normal,
// linear base colour in world space). hp_depth_pull: the fraction of its camera depth a corner is
// pulled toward the camera, so the shadow pass over a host's own drawing of the same mesh passes
// the host's depth test (0 when the frame draws the meshes itself).
#include "common/frame_camera.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
uniform float hp_depth_pull;
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_color = in_color;
    vec4 eye = hp_view * vec4(in_position, 1.0);
    float keep = 1.0 - clamp(hp_depth_pull, 0.0, 0.5);
    if (hp_orthographic == 1) eye.z *= keep; else eye.xyz *= keep;   // the same pixel, nearer
    gl_Position = hp_projection * eye;
}
