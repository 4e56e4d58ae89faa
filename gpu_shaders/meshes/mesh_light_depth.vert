// The meshes' light-space depth (an opaque shadow map per light, shadow/light_depth.frag keeps the
// nearest). A corner nearer the light than the camera's near plane is clamped onto it: the light
// camera is fit to the hair, and a head between the light and the hair must still cast.
in vec3 in_position;
uniform mat4 hp_light_view_projection;
uniform mat4 hp_light_view;
out float v_light_depth;

void main() {
    gl_Position = hp_light_view_projection * vec4(in_position, 1.0);
    gl_Position.z = max(gl_Position.z, -gl_Position.w);
    v_light_depth = -(hp_light_view * vec4(in_position, 1.0)).z;
}
