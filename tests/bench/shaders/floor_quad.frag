#version 430
// Kajiya-Kay diffuse and one highlight from one light: the cheapest strand shading.
uniform vec3 light;
uniform vec3 color;

in vec3 tangent;
in vec3 to_eye;
out vec4 frag;

void main() {
    vec3 t = normalize(tangent + vec3(1e-12));
    vec3 e = normalize(to_eye + vec3(1e-12));
    float tl = clamp(dot(t, light), -1.0, 1.0);
    float te = clamp(dot(t, e), -1.0, 1.0);
    float diffuse = sqrt(max(1.0 - tl * tl, 0.0));
    float highlight = pow(max(tl * te + sqrt(max(1.0 - tl * tl, 0.0)) * sqrt(max(1.0 - te * te, 0.0)), 0.0), 80.0);
    frag = vec4(color * (0.1 + 0.8 * diffuse) + 0.3 * highlight, 1.0);
}
