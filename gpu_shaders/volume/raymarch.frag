// Direct volume rendering of the strand density (vkhr's minified LoD, Jansson 2019): march the
// view ray with constant steps to the density isosurface, shade it with Kajiya-Kay using the
// voxelized tangent, self-shadow by marching density toward each light (visibility
// exp(-k * optical depth)), and local ambient occlusion from the density around the point.
// Output: premultiplied RGBA (alpha 1 on the hair, the fragment is discarded elsewhere),
// camera depth (distance along the view axis) in location 1, and gl_FragDepth.
#include "common/math.glsl"
#include "common/camera.glsl"
#include "raster/kajiya_kay.glsl"
#include "volume/volume_common.glsl"
#include "volume/ambient_occlusion.glsl"
#include "volume/empty_space_skipping.glsl"

#define HP_VOLUME_MAX_LIGHTS 4

in vec3 v_world;
layout(location = 0) out vec4 out_color;
layout(location = 1) out float out_depth;

uniform sampler3D hp_tangent;        // rgba16f: xyz principal axis, w anisotropy
uniform float hp_step_voxels;
uniform float hp_threshold;
uniform vec3 hp_hair_color;
uniform vec3 hp_ambient;
uniform float hp_kk_diffuse;
uniform float hp_kk_specular;
uniform float hp_kk_exponent;
uniform int hp_shadows;
uniform float hp_shadow_extinction;
uniform float hp_shadow_step_voxels;
uniform int hp_ao;
uniform float hp_ao_radius;
uniform float hp_ao_strength;
uniform int hp_light_count;
uniform vec4 hp_light_position[HP_VOLUME_MAX_LIGHTS];   // xyz, w kind (0 sun, 1 point, 2 spot)
uniform vec4 hp_light_direction[HP_VOLUME_MAX_LIGHTS];  // xyz light -> scene, w cos(outer half angle)
uniform vec4 hp_light_radiance[HP_VOLUME_MAX_LIGHTS];   // rgb, w cos(inner half angle)

// Principal tangent axis near grid point g: 3^3 voxels, each aligned to the first non-zero one
// (the stored sign is arbitrary), weighted by anisotropy and closeness.
vec3 volume_tangent(vec3 g, vec3 fallback) {
    ivec3 c = clamp(ivec3(floor(g)), ivec3(0), ivec3(hp_grid_n - 1));
    vec3 ref = vec3(0.0);
    vec3 sum = vec3(0.0);
    for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
    for (int x = -1; x <= 1; ++x) {
        ivec3 v = c + ivec3(x, y, z);
        if (any(lessThan(v, ivec3(0))) || any(greaterThanEqual(v, ivec3(hp_grid_n)))) continue;
        vec4 t = texelFetch(hp_tangent, v, 0);
        if (!(t.w > 0.0)) continue;
        if (dot(ref, ref) == 0.0) ref = t.xyz;
        vec3 d = vec3(v) + 0.5 - g;
        float w = t.w / (0.25 + dot(d, d));
        sum += (dot(t.xyz, ref) < 0.0 ? -t.xyz : t.xyz) * w;
    }
    return safe_normalize(sum, fallback);
}

void main() {
    vec3 rd_world = hp_orthographic == 1 ? hp_eye_forward : safe_normalize(v_world - hp_eye, hp_eye_forward);
    // Ray origin on the camera: the eye, or the fragment's point on the camera plane.
    vec3 ro_world = hp_orthographic == 1 ? v_world - rd_world * dot(v_world - hp_eye, rd_world) : hp_eye;
    vec3 ro = world_to_grid(ro_world);
    vec3 rd = rd_world * hp_grid_inv_voxel;    // grid units per world unit along the ray
    vec2 span = grid_box_interval(ro, safe_inverse(rd));
    float t_enter = max(span.x, 0.0);
    float t_exit = span.y;
    if (!(t_enter <= t_exit)) discard;
    float step = hp_step_voxels / max(length(rd), 1e-20);
    int samples;
    float t = march_to_threshold(ro, rd, t_enter, t_exit, step, hp_threshold, samples);
    if (t < 0.0) discard;

    vec3 world = ro_world + rd_world * t;
    vec3 g = ro + rd * t;
    vec3 E = view_vector(world);
    vec3 T = volume_tangent(g, any_perpendicular(E));
    float n = float(hp_grid_n);
    float ao = hp_ao != 0 ? local_ambient_occlusion(hp_density, g, n, hp_ao_radius, hp_ao_strength) : 1.0;

    vec3 color = hp_ambient * hp_hair_color * ao;
    for (int i = 0; i < HP_VOLUME_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        int kind = int(hp_light_position[i].w + 0.5);
        vec3 to_light = kind == 0 ? -hp_light_direction[i].xyz : hp_light_position[i].xyz - world;
        float light_distance = kind == 0 ? 1e30 : length(to_light);
        vec3 L = safe_normalize(to_light, -hp_light_direction[i].xyz);
        float cone = 1.0;
        if (kind == 2) {
            float c = dot(-L, safe_normalize(hp_light_direction[i].xyz, vec3(0.0, 0.0, -1.0)));
            float outer = hp_light_direction[i].w;
            float inner = max(hp_light_radiance[i].w, outer + 1e-4);
            cone = smoothstep(outer, inner, c);
        }
        float visibility = 1.0;
        if (hp_shadows != 0 && cone > 0.0) {
            vec3 lrd = L * hp_grid_inv_voxel;
            vec2 lspan = grid_box_interval(g, safe_inverse(lrd));
            float lstep = hp_shadow_step_voxels / max(length(lrd), 1e-20);
            float l_exit = min(lspan.y, light_distance);
            float depth = march_optical_depth(g, lrd, lstep, l_exit, lstep, hp_shadow_step_voxels);
            visibility = exp(-max(hp_shadow_extinction, 0.0) * depth);
        }
        vec3 radiance = max(hp_light_radiance[i].rgb, vec3(0.0)) * cone * visibility;
        float diffuse = hp_kk_diffuse * kajiya_kay_diffuse(T, L);
        float specular = hp_kk_specular * kajiya_kay_specular(T, L, E, hp_kk_exponent);
        color += radiance * (diffuse * hp_hair_color + vec3(specular));
    }
    out_color = vec4(finite_color(color), 1.0);
    out_depth = finite_or(camera_depth(world), 1e10);
    vec4 clip = hp_projection * hp_view * vec4(world, 1.0);
    float ndc = clip.w > 1e-20 ? clip.z / clip.w : 1.0;
    gl_FragDepth = clamp(finite_or(ndc * 0.5 + 0.5, 1.0), 0.0, 1.0);
}
