// Proxy geometry of the strand volume (vkhr): the grid's bounding box, 36 vertices from
// gl_VertexID (no vertex buffer). Front faces from outside, back faces from inside (culling).
#include "common/frame_camera.glsl"

uniform vec3 hp_box_lo;
uniform vec3 hp_box_hi;
out vec3 v_world;

const vec3 HP_CUBE[36] = vec3[36](
    vec3(0,0,1), vec3(0,1,1), vec3(0,1,0), vec3(0,0,1), vec3(0,1,0), vec3(0,0,0),
    vec3(1,0,0), vec3(1,1,0), vec3(1,1,1), vec3(1,0,0), vec3(1,1,1), vec3(1,0,1),
    vec3(0,0,0), vec3(1,0,0), vec3(1,0,1), vec3(0,0,0), vec3(1,0,1), vec3(0,0,1),
    vec3(0,1,1), vec3(1,1,1), vec3(1,1,0), vec3(0,1,1), vec3(1,1,0), vec3(0,1,0),
    vec3(0,1,0), vec3(1,1,0), vec3(1,0,0), vec3(0,1,0), vec3(1,0,0), vec3(0,0,0),
    vec3(0,0,1), vec3(1,0,1), vec3(1,1,1), vec3(0,0,1), vec3(1,1,1), vec3(0,1,1));

void main() {
    v_world = mix(hp_box_lo, hp_box_hi, HP_CUBE[gl_VertexID]);
    gl_Position = hp_projection * hp_view * vec4(v_world, 1.0);
}
