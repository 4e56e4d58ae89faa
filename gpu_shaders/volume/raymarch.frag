// Direct volume rendering of the strand density (vkhr's minified LoD, Jansson 2019): march the
// view ray with constant steps to the density isosurface, shade it with the strands' own TressFX
// Kajiya-Kay (dual shifted highlights; the voxelized tangent, shifted along the isosurface
// normal), self-shadow by marching density toward each light -- the raster path's approximated
// deep shadow (ADSM) of the depth behind the first strand, found in the density instead of a
// shadow map -- and local ambient occlusion from the density around the point.
// Output: premultiplied RGBA (alpha: the coverage of the seen strands; the fragment is discarded
// where the ray never reaches the isosurface),
// camera depth (distance along the view axis) in location 1, and gl_FragDepth.
#include "common/math.glsl"
#include "common/camera.glsl"
#include "raster/kajiya_kay.glsl"
#include "shadow/adsm.glsl"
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
uniform vec3 hp_kk_primary;    // shift, exponent, strength (as the raster path)
uniform vec3 hp_kk_secondary;  // shift, exponent, strength
uniform int hp_shadows;
uniform float hp_inv_strand_spacing;   // ADSM, as the raster path: strands per unit depth
uniform float hp_shadow_opacity;        // one strand's opacity for the light
uniform float hp_shadow_epsilon;        // depth past the first strand that counts as behind it
uniform float hp_shadow_step_voxels;
uniform int hp_ao;
uniform float hp_ao_radius;
uniform float hp_ao_strength;
uniform float hp_strand_layers;     // optical depth of one density count per voxel of path (0: opaque)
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

// Isosurface normal at grid point g: minus the density gradient (central differences), or
// toward the eye where the density is flat.
vec3 isosurface_normal(vec3 g, vec3 E) {
    vec3 grad = vec3(density_at(g + vec3(1, 0, 0)) - density_at(g - vec3(1, 0, 0)),
                     density_at(g + vec3(0, 1, 0)) - density_at(g - vec3(0, 1, 0)),
                     density_at(g + vec3(0, 0, 1)) - density_at(g - vec3(0, 0, 1)));
    return safe_normalize(-grad * hp_grid_inv_voxel, E);
}

#define HP_VOLUME_LAYER_STEPS 64
#define HP_VOLUME_LAYER_POINTS 3

// The strands a pixel sees are not all on the isosurface: thin strands cover a pixel only
// together, so the raster path blends many, lying deeper (and more in shadow) the thinner they
// are. From the hit on, the view ray accumulates optical depth (density x strand layers per
// count) front to back; `alpha` is the pixel's coverage, 1 - transmittance, and `seen` the ray
// parameters splitting what shows into HP_VOLUME_LAYER_POINTS equal parts (at their middles):
// the shadow is averaged over them, since the mean of the visibilities is what the blended
// strands show, not the visibility at their mean depth. hp_strand_layers = 0 keeps the opaque
// isosurface (every point at the hit, alpha 1).
float layer_optical_depth(vec3 ro, vec3 rd, float t) {
    return max(density_at(ro + rd * t), 0.0) * hp_strand_layers * hp_step_voxels;
}

void visible_layer(vec3 ro, vec3 rd, float t_hit, float t_exit, float step,
                   out float alpha, out float seen[HP_VOLUME_LAYER_POINTS]) {
    for (int k = 0; k < HP_VOLUME_LAYER_POINTS; ++k) seen[k] = t_hit;
    alpha = 1.0;
    if (!(hp_strand_layers > 0.0)) return;
    float transmittance = 1.0;
    for (int i = 0; i < HP_VOLUME_LAYER_STEPS; ++i) {
        float t = t_hit + float(i) * step;
        if (t > t_exit || transmittance < 0.02) break;
        transmittance *= exp(-layer_optical_depth(ro, rd, t));
    }
    alpha = saturate(1.0 - transmittance);
    transmittance = 1.0;
    int next = 0;
    for (int i = 0; i < HP_VOLUME_LAYER_STEPS && next < HP_VOLUME_LAYER_POINTS; ++i) {
        float t = t_hit + float(i) * step;
        if (t > t_exit || transmittance < 0.02) break;
        transmittance *= exp(-layer_optical_depth(ro, rd, t));
        while (next < HP_VOLUME_LAYER_POINTS
               && 1.0 - transmittance >= alpha * (float(next) + 0.5) / float(HP_VOLUME_LAYER_POINTS)) {
            seen[next] = t;
            next += 1;
        }
    }
}

// ADSM visibility of grid point g toward a light (direction L, distance light_distance).
float volume_light_visibility(vec3 g, vec3 L, float light_distance) {
    vec3 lrd = L * hp_grid_inv_voxel;
    vec2 lspan = grid_box_interval(g, safe_inverse(lrd));
    float lstep = hp_shadow_step_voxels / max(length(lrd), 1e-20);
    float l_exit = min(lspan.y, light_distance);
    float depth = march_last_above(g, lrd, 0.0, l_exit, lstep, hp_threshold);
    return approximate_deep_shadow(max(depth, 0.0), 0.0, hp_inv_strand_spacing,
                                   hp_shadow_opacity, hp_shadow_epsilon);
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

    float alpha;
    float seen[HP_VOLUME_LAYER_POINTS];
    visible_layer(ro, rd, t, t_exit, step, alpha, seen);
    vec3 world = ro_world + rd_world * t;        // the isosurface: depth and normal
    vec3 E = view_vector(world);
    vec3 N0 = isosurface_normal(ro + rd * t, E);
    float t_seen = seen[HP_VOLUME_LAYER_POINTS / 2];   // the seen strands: tangent, AO, lights
    vec3 world_seen = ro_world + rd_world * t_seen;
    vec3 g = ro + rd * t_seen;
    vec3 T = volume_tangent(g, any_perpendicular(E));
    // The strand normal for the highlight shifts: the isosurface normal made perpendicular to T.
    vec3 N = safe_normalize(N0 - dot(N0, T) * T, safe_normalize(E - dot(E, T) * T, any_perpendicular(T)));
    KajiyaKayParams k = KajiyaKayParams(hp_kk_diffuse,
        hp_kk_primary.x, max(hp_kk_primary.y, 0.0), hp_kk_primary.z,
        hp_kk_secondary.x, max(hp_kk_secondary.y, 0.0), hp_kk_secondary.z);
    float n = float(hp_grid_n);
    float ao = hp_ao != 0 ? local_ambient_occlusion(hp_density, g, n, hp_ao_radius, hp_ao_strength) : 1.0;

    vec3 color = hp_ambient * hp_hair_color * ao;
    for (int i = 0; i < HP_VOLUME_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        int kind = int(hp_light_position[i].w + 0.5);
        vec3 to_light = kind == 0 ? -hp_light_direction[i].xyz : hp_light_position[i].xyz - world_seen;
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
            visibility = 0.0;
            for (int q = 0; q < HP_VOLUME_LAYER_POINTS; ++q)
                visibility += volume_light_visibility(ro + rd * seen[q], L, light_distance);
            visibility /= float(HP_VOLUME_LAYER_POINTS);
        }
        vec3 radiance = max(hp_light_radiance[i].rgb, vec3(0.0)) * cone * visibility;
        vec3 lit = tressfx_kajiya_kay(T, N, L, E, hp_hair_color, k);
        // AO on the diffuse term only, as on the strands (the highlights are left alone)
        lit -= (1.0 - ao) * k.diffuse * kajiya_kay_diffuse(T, L) * hp_hair_color;
        color += radiance * lit;
    }
    out_color = vec4(finite_color(color) * alpha, alpha);
    out_depth = finite_or(camera_depth(world), 1e10);
    vec4 clip = hp_projection * hp_view * vec4(world, 1.0);
    float ndc = clip.w > 1e-20 ? clip.z / clip.w : 1.0;
    gl_FragDepth = clamp(finite_or(ndc * 0.5 + 0.5, 1.0), 0.0, 1.0);
}
