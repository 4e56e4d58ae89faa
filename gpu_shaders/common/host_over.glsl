// Hair composited over a host's framebuffer (Blender's viewport): the hair's camera depth as
// the host's window depth, so the host's depth test hides it behind meshes, and the renderer's
// linear colour encoded the way the host's display-space image holds colour.
#ifndef HP_COMMON_HOST_OVER_GLSL
#define HP_COMMON_HOST_OVER_GLSL

// projection: rows 2 and 3 of the camera's projection, z and w columns. bias: the fraction of
// the depth the hair is pulled toward the camera (the host may draw the same strands itself).
float host_window_depth(float camera_depth, vec4 projection, float bias) {
    float z_eye = -camera_depth * (1.0 - bias);
    float z = projection.x * z_eye + projection.y;
    float w = projection.z * z_eye + projection.w;
    float ndc = abs(w) > 1e-20 ? z / w : 1.0;
    return clamp(ndc * 0.5 + 0.5, 0.0, 1.0);
}

vec3 srgb_oetf(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

vec3 srgb_eotf(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}

// Premultiplied linear colour to the host's display space, as Blender's "Standard" view
// transform does it: exposure (x: 2^exposure) in linear, the sRGB OETF (z = 1; 0: none, clipped
// to [0, 1]), then gamma (y: 1 / gamma). w = 1: the framebuffer encodes writes to sRGB itself
// (GL_FRAMEBUFFER_SRGB), so the display value is written as the linear value it encodes from.
vec4 host_display_encode(vec4 premultiplied, vec4 display) {
    float a = premultiplied.a;
    if (!(a > 0.0)) return vec4(0.0);
    vec3 straight = max(premultiplied.rgb / a, vec3(0.0)) * display.x;
    vec3 shown = display.z > 0.5 ? srgb_oetf(straight) : clamp(straight, 0.0, 1.0);
    shown = pow(shown, vec3(display.y));
    if (display.w > 0.5) shown = srgb_eotf(shown);
    return vec4(shown * a, a);
}

// A camera view's passepartout: Blender dims the viewport outside the camera frame by its alpha
// before the hair is drawn, so the hair there is dimmed as much. region_px: this pixel in the
// region; frame: the camera frame there (x0, y0, x1, y1); alpha 0: no passepartout. Only the
// colour is scaled: "over" the dimmed viewport that gives the dimmed composite.
vec4 host_passepartout(vec4 written, vec2 region_px, vec4 frame, float alpha) {
    bool inside = all(greaterThanEqual(region_px, frame.xy)) && all(lessThanEqual(region_px, frame.zw));
    float a = clamp(alpha, 0.0, 1.0);
    return inside || !(a > 0.0) ? written : vec4(written.rgb * (1.0 - a), written.a);
}

#endif
