// One triangle covering the viewport (Blender's gpu module: the position comes as an attribute).
void main() {
    gl_Position = vec4(pos, 0.0, 1.0);
}
