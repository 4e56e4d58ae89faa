// Light-space depth map of the hair: each segment drawn as a line (TressFX shadow pass).
#include "common/strand_layout.glsl"

uniform mat4 hp_light_view_projection;
uniform mat4 hp_light_view;
out float v_light_depth;

void main() {
    int point = segment_first_point(gl_VertexID / 2) + (gl_VertexID & 1);
    vec3 world = point_position(point).xyz;
    gl_Position = hp_light_view_projection * vec4(world, 1.0);
    v_light_depth = -(hp_light_view * vec4(world, 1.0)).z;
}
