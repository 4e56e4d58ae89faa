// Linear light-space depth of the strand closest to the light (depth test keeps the nearest).
in float v_light_depth;
layout(location = 0) out float o_light_depth;

void main() {
    o_light_depth = v_light_depth;
}
