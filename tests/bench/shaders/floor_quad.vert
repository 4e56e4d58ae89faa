#version 430
// The bench's rasterizer floor: each segment an instanced camera-facing quad one pixel wide,
// no shadows, no strand buffers, no coverage: what any strand renderer pays at least.
uniform mat4 view_projection;
uniform vec3 eye;
uniform vec2 viewport;

in vec3 a;
in vec3 b;
out vec3 tangent;
out vec3 to_eye;

void main() {
    int end = (gl_VertexID == 1 || gl_VertexID == 4 || gl_VertexID == 5) ? 1 : 0;
    float side = (gl_VertexID == 2 || gl_VertexID == 3 || gl_VertexID == 5) ? 1.0 : -1.0;
    vec3 p = end == 0 ? a : b;
    vec3 d = b - a;
    tangent = d / max(length(d), 1e-12);
    to_eye = eye - p;
    vec4 c = view_projection * vec4(p, 1.0);
    vec4 q = view_projection * vec4(p + d, 1.0);
    vec2 s = (q.xy / max(q.w, 1e-8) - c.xy / max(c.w, 1e-8)) * viewport;
    vec2 n = normalize(vec2(-s.y, s.x) + vec2(1e-12, 0.0));
    c.xy += n * side / viewport * c.w;
    gl_Position = c;
}
