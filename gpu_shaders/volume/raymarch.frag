// Direct volume rendering of the strand density (vkhr's minified LoD, Jansson 2019): march the
// view ray with constant steps to the density isosurface, shade it with the strands' own TressFX
// Kajiya-Kay (dual shifted highlights; the voxelized tangent, shifted along the isosurface
// normal, its highlights prefiltered by the spread of strand directions), self-shadow by
// marching density toward each light (the raster path's approximated deep shadow, its depth map
// taken from the grid), and local ambient occlusion from the density around the point.
// Output: premultiplied RGBA (alpha: the coverage of the seen strands; the fragment is discarded
// where the ray never reaches the isosurface),
// camera depth (distance along the view axis) in location 1, and gl_FragDepth. Volume objects
// blend "over" far to near into one layer (passes/volume_raymarch.py).
#include "common/math.glsl"
#include "common/camera.glsl"
#include "raster/kajiya_kay.glsl"
#include "shadow/adsm.glsl"
#include "volume/volume_common.glsl"
#include "common/scene_depth.glsl"
#include "volume/ambient_occlusion.glsl"
#include "volume/empty_space_skipping.glsl"
#ifdef HP_LOD_DITHER
#include "lod/bayer_dither.glsl"
#endif

in vec3 v_world;
layout(location = 0) out vec4 out_color;
layout(location = 1) out vec4 out_depth;   // camera depth in x; alpha 1 replaces it under "over"

uniform sampler3D hp_tangent;        // rgba16f: xyz principal axis, w anisotropy
uniform float hp_step_voxels;
uniform float hp_threshold;
uniform vec3 hp_hair_color;
uniform vec3 hp_ambient;
uniform float hp_kk_diffuse;
uniform vec3 hp_kk_primary;    // shift, exponent, strength (as the raster path)
uniform vec3 hp_kk_secondary;  // shift, exponent, strength
uniform vec3 hp_kk_primary_tint;
uniform vec3 hp_kk_secondary_tint;
uniform int hp_shadows;
uniform float hp_shadow_opacity;        // one strand's opacity for the light (as the raster path)
uniform float hp_inv_strand_spacing;    // 1 / the raster path's strand spacing along a light ray
uniform float hp_shadow_epsilon;        // depth past the first strand that counts as behind it
uniform float hp_shadow_step_voxels;   // at most one strand spacing (raymarch.py)
uniform int hp_ao;
uniform float hp_ao_radius;
uniform float hp_ao_strength;
uniform float hp_strand_layers;     // optical depth of one density count per voxel of path (0: opaque)
uniform int hp_light_count;
uniform vec4 hp_light_position[HP_MAX_LIGHTS];   // xyz, w kind (HP_LIGHT_SUN, _POINT, _SPOT)
uniform vec4 hp_light_direction[HP_MAX_LIGHTS];  // xyz light -> scene, w cos(outer half angle)
uniform vec4 hp_light_radiance[HP_MAX_LIGHTS];   // rgb, w cos(inner half angle)

// Principal tangent axis near grid point g: 3^3 voxels, each aligned to the first non-zero one
// (the stored sign is arbitrary), weighted by anisotropy and closeness. w: how coherent the
// strand directions are there, in [0, 1] -- the length of the weighted mean axis times the
// mean anisotropy mapped from [1/3, 1] (isotropic .. one direction) -- for prefiltering.
vec4 volume_tangent(vec3 g, vec3 fallback) {
    ivec3 c = clamp(ivec3(floor(g)), ivec3(0), ivec3(hp_grid_n - 1));
    vec3 ref = vec3(0.0);
    vec3 sum = vec3(0.0);
    float weights = 0.0, anisotropy = 0.0;
    for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
    for (int x = -1; x <= 1; ++x) {
        ivec3 v = c + ivec3(x, y, z);
        if (any(lessThan(v, ivec3(0))) || any(greaterThanEqual(v, ivec3(hp_grid_n)))) continue;
        vec4 t = texelFetch(hp_tangent, v, 0);
        if (!(t.w > 0.0)) continue;
        if (dot(ref, ref) == 0.0) ref = t.xyz;
        vec3 d = vec3(v) + 0.5 - g;
        float w = 1.0 / (0.25 + dot(d, d));
        sum += (dot(t.xyz, ref) < 0.0 ? -t.xyz : t.xyz) * (w * t.w);
        weights += w * t.w;
        anisotropy += w * t.w * t.w;
    }
    if (!(weights > 0.0)) return vec4(fallback, 0.0);
    float aligned = saturate(length(sum) / weights);
    float consistent = saturate((1.5 * anisotropy / weights) - 0.5);
    return vec4(safe_normalize(sum, fallback), aligned * consistent);
}

// A highlight lobe pow(cos, s) seen through a spread of tangents of coherence c (Toksvig,
// "Mipmapping Normal Maps", 2005, applied to the voxel's strand directions): the exponent
// narrows to c s / (c + s (1 - c)) and the strength scales by (s' + 1) / (s + 1), so a voxel of
// mixed strands shows a wide, dim highlight instead of a sharp one no strand in it has.
vec3 prefiltered_lobe(vec3 lobe, float coherence) {
    float s = max(lobe.y, 0.0);
    float c = clamp(coherence, 1e-3, 1.0);
    float s_eff = c * s / (c + s * (1.0 - c));
    return vec3(lobe.x, s_eff, lobe.z * (s_eff + 1.0) / (s + 1.0));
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

// The strands a pixel sees are not all on the isosurface: thin strands cover a pixel only
// together (the raster path blends many). From the hit on, the view ray accumulates optical
// depth (density x strand layers per count) front to back; `alpha` is the pixel's coverage,
// 1 - transmittance, and the return value holds the ray parameters where 1/6, 1/2 and 5/6 of it
// are reached: the seen strands in three equal shares. The median one's tangent and ambient
// occlusion shade the pixel; the light reaches each share differently (deeper strands lie in
// the shadow of the ones above), so the shadow is their mean, as the raster path's blend of
// strands gives. hp_strand_layers = 0 keeps the opaque isosurface (alpha 1, all at the hit).
float layer_transmittance(vec3 ro, vec3 rd, float t) {
    return exp(-max(density_at(ro + rd * t), 0.0) * hp_strand_layers * hp_step_voxels);
}

vec3 visible_layer(vec3 ro, vec3 rd, float t_hit, float t_exit, float step, out float alpha) {
    alpha = 1.0;
    if (!(hp_strand_layers > 0.0)) return vec3(t_hit);
    float seen = 1.0;
    for (int i = 0; i < HP_VOLUME_LAYER_STEPS; ++i) {
        float t = t_hit + float(i) * step;
        if (t > t_exit || seen < 0.02) break;
        seen *= layer_transmittance(ro, rd, t);
    }
    alpha = saturate(1.0 - seen);
    const vec3 shares = vec3(1.0, 3.0, 5.0) / 6.0;
    vec3 quantiles = vec3(t_hit);
    bvec3 found = bvec3(false);
    // A sample's coverage builds up over its step, [t - step / 2, t + step / 2]: each share's
    // position is interpolated there, so it moves smoothly from pixel to pixel.
    seen = 1.0;
    for (int i = 0; i < HP_VOLUME_LAYER_STEPS; ++i) {
        float t = t_hit + float(i) * step;
        if (t > t_exit || all(found)) break;
        float before = 1.0 - seen;
        seen *= layer_transmittance(ro, rd, t);
        float after = 1.0 - seen;
        for (int q = 0; q < 3; ++q) {
            float target = shares[q] * alpha;
            if (!found[q] && after >= target) {
                float f = saturate((target - before) / max(after - before, 1e-30));
                quantiles[q] = max(t + step * (f - 0.5), t_hit);
                found[q] = true;
            }
        }
    }
    return quantiles;
}

// Shadow visibility of grid point g toward a light (direction L, distance light_distance): the
// raster path's approximated deep shadow (shadow/adsm.glsl) with the light's depth map read from
// the grid, so far and near objects darken alike. The map's depth is the light's first strand:
// where a march from the light's side toward g has crossed HP_VOLUME_FIRST_STRAND strands
// (density x strand layers; without strand layers, where it reaches the threshold). The
// strands in the way are (depth past it) / strand spacing, each letting 1 - shadow_opacity
// through. A shadow map texel keeps the nearest of the strands in it, nearer than one ray's
// expected first strand: a tenth of a strand matched the strands' tone (bench_lod, ponytail
// and bear), half a strand left the volume too bright, the density threshold too dark.
#define HP_VOLUME_FIRST_STRAND 0.1

float volume_light_visibility(vec3 g, vec3 L, float light_distance) {
    vec3 lrd = L * hp_grid_inv_voxel;        // grid units per world unit toward the light
    vec2 lspan = grid_box_interval(g, safe_inverse(lrd));
    float l_exit = min(lspan.y, light_distance);
    if (!(l_exit > 0.0)) return 1.0;
    float lstep = hp_shadow_step_voxels / max(length(lrd), 1e-20);
    vec3 from_light = g + lrd * l_exit;
    int samples;
    float t = hp_strand_layers > 0.0
        ? march_to_strands(from_light, -lrd, 0.0, l_exit, lstep, hp_shadow_step_voxels, hp_strand_layers,
                           HP_VOLUME_FIRST_STRAND)
        : march_to_threshold(from_light, -lrd, 0.0, l_exit, lstep, hp_threshold, samples);
    float depth_past_first = t < 0.0 ? 0.0 : max(l_exit - t, 0.0);
    return saturate(approximate_deep_shadow(depth_past_first, 0.0, hp_inv_strand_spacing,
                                            hp_shadow_opacity, hp_shadow_epsilon));
}

void main() {
#ifdef HP_LOD_DITHER
    if (lod_pixel_is_raster(gl_FragCoord.xy)) discard;
#endif
    vec3 rd_world = hp_orthographic == 1 ? hp_eye_forward : safe_normalize(v_world - hp_eye, hp_eye_forward);
    // Ray origin on the camera: the eye, or the fragment's point on the camera plane.
    vec3 ro_world = hp_orthographic == 1 ? v_world - rd_world * dot(v_world - hp_eye, rd_world) : hp_eye;
    vec3 ro = world_to_grid(ro_world);
    vec3 rd = rd_world * hp_grid_inv_voxel;    // grid units per world unit along the ray
    vec2 span = grid_box_interval(ro, safe_inverse(rd));
    // Start at the near plane, not the eye: a camera inside the hair sees what the strands show
    // (they are clipped there too), and no hit lands at or behind the eye (camera depth <= 0).
    float t_enter = max(span.x, hp_near / max(dot(rd_world, hp_eye_forward), 1e-6));
    float t_exit = span.y;
    if (!(t_enter <= t_exit)) discard;
    float step = hp_step_voxels / max(length(rd), 1e-20);
    int samples;
    float t = march_to_threshold(ro, rd, t_enter, t_exit, step, hp_threshold, samples);
    if (t < 0.0) discard;

    float alpha;
    vec3 t_shares = visible_layer(ro, rd, t, t_exit, step, alpha);
    float t_seen = t_shares.y;
    vec3 world = ro_world + rd_world * t;        // the isosurface: depth, normal, shadows
    vec3 g_hit = ro + rd * t;
    vec3 E = view_vector(world);
    vec3 N0 = isosurface_normal(g_hit, E);
    vec3 g = ro + rd * t_seen;                   // the median seen strand: tangent, AO
    vec4 axis = volume_tangent(g, any_perpendicular(E));
    vec3 T = axis.xyz;
    // The strand normal for the highlight shifts: the isosurface normal made perpendicular to T.
    vec3 N = safe_normalize(N0 - dot(N0, T) * T, safe_normalize(E - dot(E, T) * T, any_perpendicular(T)));
    vec3 primary = prefiltered_lobe(hp_kk_primary, axis.w);
    vec3 secondary = prefiltered_lobe(hp_kk_secondary, axis.w);
    KajiyaKayParams k = KajiyaKayParams(hp_kk_diffuse, primary.x, primary.y, primary.z,
                                        secondary.x, secondary.y, secondary.z,
                                        hp_kk_primary_tint, hp_kk_secondary_tint);
    float n = float(hp_grid_n);
    // AO from strand layers, as on the strands (a count is one strand without strand layers).
    float ao_per_count = hp_ao_strength * (hp_strand_layers > 0.0 ? hp_strand_layers : 1.0);
    float ao = hp_ao != 0 ? local_ambient_occlusion(hp_density, g, n, hp_ao_radius, ao_per_count) : 1.0;

    vec3 color = hp_ambient * hp_hair_color * ao;
    for (int i = 0; i < HP_MAX_LIGHTS; ++i) {
        if (i >= hp_light_count) break;
        int kind = int(hp_light_position[i].w + 0.5);
        vec3 to_light = kind == HP_LIGHT_SUN ? -hp_light_direction[i].xyz : hp_light_position[i].xyz - world;
        float light_distance = kind == HP_LIGHT_SUN ? 1e30 : length(to_light);
        vec3 L = safe_normalize(to_light, -hp_light_direction[i].xyz);
        float cone = 1.0;
        if (kind == HP_LIGHT_SPOT) {
            float c = dot(-L, safe_normalize(hp_light_direction[i].xyz, vec3(0.0, 0.0, -1.0)));
            float outer = hp_light_direction[i].w;
            float inner = max(hp_light_radiance[i].w, outer + 1e-4);
            cone = smoothstep(outer, inner, c);
        }
        float visibility = 1.0;
        if (hp_shadows != 0 && cone > 0.0) {
            int shares = hp_strand_layers > 0.0 ? 3 : 1;    // an opaque isosurface: all at the hit
            visibility = 0.0;
            for (int q = 0; q < shares; ++q)
                visibility += volume_light_visibility(ro + rd * t_shares[q], L, light_distance);
            visibility /= float(shares);
        }
        vec3 radiance = max(hp_light_radiance[i].rgb, vec3(0.0)) * cone * visibility;
        vec3 lit = tressfx_kajiya_kay(T, N, L, E, hp_hair_color, k);
        // AO on the diffuse term only, as on the strands (the highlights are left alone)
        lit -= (1.0 - ao) * k.diffuse * kajiya_kay_diffuse(T, L) * hp_hair_color;
        color += radiance * lit;
    }
    float depth = finite_or(camera_depth(world), HP_FAR_DEPTH);
    if (behind_scene(depth)) discard;
    out_color = vec4(finite_color(color) * alpha, alpha);
    out_depth = vec4(depth, 0.0, 0.0, 1.0);
    vec4 clip = hp_projection * hp_view * vec4(world, 1.0);
    float ndc = clip.w > 1e-20 ? clip.z / clip.w : 1.0;
    gl_FragDepth = clamp(finite_or(ndc * 0.5 + 0.5, 1.0), 0.0, 1.0);
}
