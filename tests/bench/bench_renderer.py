"""Redraw cost of the Renderer against a hand-written moderngl floor, in one run at 1280×720.

Scene: the demo groom (``make demo``: 20k wavy strands × 16 points, seed 1) seen from the
demo camera and lit by the demo sun. Cases (aims from the issue):

(a) an unchanged frame redrawn (opaque, coverage AA off, shadow map cached, no readback)
    against the floor: at most 1.3× the floor;
(b) the same with one point moved every frame: at most 1.5× the floor;
(c) the groom far away (~150 px) drawn as a volume, unchanged, so its grid is reused: at most
    1.2× the raymarch alone (see ``case_far_volume``);
(d) uploaded_bytes and read_back_bytes of an unchanged redraw: 0 and 0.

The floor is the fair minimum a hand-written moderngl program needs for the same image work:
the strands uploaded once as SSBOs, 6 vertices per segment expanded to camera-facing quads at
least 1 px wide, Kajiya-Kay diffuse + TressFX dual shifted highlights + ambient, 5×5 PCF ADSM
visibility from a light depth map drawn once before timing. One floor frame = clear + draw +
ctx.finish(); one renderer frame = ``renderer.render(...)`` + ctx.finish(). Each is the best of
``--repeat`` frames (default 5) after warm-up frames. Times are ratios within one run on
whatever GL the machine has (llvmpipe without a GPU): compare ratios, not milliseconds.

Run: ``.venv/bin/python tests/bench/bench_renderer.py [--repeat N] [--floor-only]``
(``--floor-only``: the floor alone, without importing the renderer).
"""
import argparse
import math
import sys
import time

import moderngl
import numpy as np

from hair_preview.addon.groom import scalp_groom

WIDTH, HEIGHT = 1280, 720
WARMUP = 2
NEAR, FAR = 0.1, 1000.0                        # the demo camera's clip range
FOCAL = 50.0 / 18.0                            # 50 mm lens over half the 36 mm sensor width
EYE = np.array([0.0, -1.25, -0.08])            # the demo camera, looking along +Y
SUN_DIRECTION = (-0.548295, 0.425669, -0.719846)  # the demo sun's -Z (rotation 40°, 20°, 30° XYZ)
SUN_RADIANCE = 2.5                             # white, strength 2.5
FAR_VOLUME_PX = 150.0


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """World->camera matrix (OpenGL: the camera looks down -Z)."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up) / np.linalg.norm(np.cross(forward, up))
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, np.cross(right, forward), -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def demo_projection():
    """The demo camera's projection (sensor fit horizontal: 1280 > 720)."""
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = FOCAL, FOCAL * WIDTH / HEIGHT
    m[2, 2], m[2, 3], m[3, 2] = (FAR + NEAR) / (NEAR - FAR), 2.0 * FAR * NEAR / (NEAR - FAR), -1.0
    return m


def mat4(m):
    return np.asarray(m, np.float32).T.tobytes()  # GLSL reads column-major


FLOOR_VERTEX = """#version 430
layout(std430, binding = 0) readonly buffer Positions { vec4 positions[]; };  // xyz, diameter
layout(std430, binding = 1) readonly buffer Tangents { vec4 tangents[]; };    // xyz, colour bits
layout(std430, binding = 2) readonly buffer Segments { uint firsts[]; };
uniform mat4 view_projection;
uniform vec3 eye;
uniform float px_scale;  // projection[1][1] * height / 2
out vec3 v_world, v_center, v_tangent, v_color;
noperspective out float v_side;
const int END[6] = int[6](0, 1, 0, 0, 1, 1);
const float SIDE[6] = float[6](-1.0, -1.0, 1.0, 1.0, -1.0, 1.0);
void main() {
    int i0 = int(firsts[gl_VertexID / 6]), corner = gl_VertexID % 6, i = i0 + END[corner];
    vec4 p = positions[i];
    float px_per_world = px_scale / (view_projection * vec4(p.xyz, 1.0)).w;
    float half_width = max(0.5 * p.w * px_per_world, 0.5) / px_per_world;
    vec3 side = normalize(cross(positions[i0 + 1].xyz - positions[i0].xyz, eye - p.xyz));
    v_world = p.xyz + side * SIDE[corner] * half_width;
    v_center = p.xyz;
    v_tangent = tangents[i].xyz;
    v_color = unpackUnorm4x8(floatBitsToUint(tangents[i].w)).rgb;
    v_side = SIDE[corner];
    gl_Position = view_projection * vec4(v_world, 1.0);
}
"""

# The constants are Settings' defaults: diffuse 0.75, primary (0.08, 120, 0.30), secondary
# (0.10, 24, 0.40), ambient (0.06, 0.06, 0.07), spacing 2 mm, opacity 0.2, epsilon 0.5 mm, PCF r 2.
FLOOR_FRAGMENT = """#version 430
uniform vec3 eye, to_light, radiance;
uniform mat4 light_view_projection, light_view;
uniform sampler2D shadow_map;
in vec3 v_world, v_center, v_tangent, v_color;
noperspective in float v_side;
out vec4 o_color;
float highlight(vec3 T, vec3 L, vec3 E, float exponent) {
    float tl = dot(T, -L), te = dot(T, E);
    return pow(max(tl * te + sqrt(max(1.0 - tl * tl, 0.0) * max(1.0 - te * te, 0.0)), 0.0), exponent);
}
void main() {
    vec3 T = normalize(v_tangent), E = normalize(eye - v_world), L = to_light;
    vec3 n = normalize(E - dot(E, T) * T);
    vec3 N = n * sqrt(1.0 - v_side * v_side) + cross(T, n) * v_side;  // cylinder normal
    float cos_tl = dot(T, L);
    float diffuse = 0.75 * sqrt(max(1.0 - cos_tl * cos_tl, 0.0));
    float primary = 0.30 * highlight(normalize(T + 0.08 * N), L, E, 120.0);
    float secondary = 0.40 * highlight(normalize(T - 0.10 * N), L, E, 24.0);
    vec4 c = light_view_projection * vec4(v_center, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5, texel = 1.0 / vec2(textureSize(shadow_map, 0));
    float depth = -(light_view * vec4(v_center, 1.0)).z, sum = 0.0, weights = 0.0;
    for (int y = -2; y <= 2; ++y) for (int x = -2; x <= 2; ++x) {
        float behind = max(depth - texture(shadow_map, uv + vec2(x, y) * texel).r, 0.0);
        float w = exp(-0.5 * float(x * x + y * y));
        sum += w * pow(0.8, behind / 2e-3 + (behind > 5e-4 ? 1.0 : 0.0));
        weights += w;
    }
    vec3 lit = (diffuse + secondary) * v_color + vec3(primary);
    o_color = vec4(vec3(0.06, 0.06, 0.07) * v_color + radiance * (sum / weights) * lit, 1.0);
}
"""

LIGHT_VERTEX = """#version 430
layout(std430, binding = 0) readonly buffer Positions { vec4 positions[]; };
layout(std430, binding = 2) readonly buffer Segments { uint firsts[]; };
uniform mat4 light_view_projection, light_view;
out float v_depth;
void main() {
    vec3 p = positions[int(firsts[gl_VertexID / 2]) + (gl_VertexID & 1)].xyz;
    v_depth = -(light_view * vec4(p, 1.0)).z;
    gl_Position = light_view_projection * vec4(p, 1.0);
}
"""

LIGHT_FRAGMENT = """#version 430
in float v_depth;
out float o_depth;
void main() { o_depth = v_depth; }
"""


class Floor:
    """The minimal moderngl draw of the demo groom, same camera, light and shading."""

    def __init__(self, ctx, strands, view_matrix, projection):
        self.ctx, self.segments = ctx, strands.segment_count
        positions = np.empty((strands.point_count, 4), np.float32)
        positions[:, :3], positions[:, 3] = strands.points, strands.thickness
        tangents = np.empty((strands.point_count, 4), np.float32)
        tangents[:, :3] = strands.tangents_or_computed()
        rgba = np.clip(np.c_[strands.color, np.ones(strands.point_count)] * 255.0 + 0.5, 0, 255).astype(np.uint8)
        tangents[:, 3] = rgba.view(np.uint32).ravel().view(np.float32)  # packUnorm4x8 order
        self.buffers = [ctx.buffer(a.tobytes()) for a in
                        (positions, tangents, strands.segment_indices()[:, 0].astype(np.uint32))]
        for binding, buffer in enumerate(self.buffers):
            buffer.bind_to_storage_buffer(binding)
        light_view, light_projection = self._light_camera(strands)
        light_vp = light_projection @ light_view
        self.program = ctx.program(vertex_shader=FLOOR_VERTEX, fragment_shader=FLOOR_FRAGMENT)
        uniforms = {"view_projection": mat4(projection @ view_matrix), "eye": tuple(EYE),
                    "px_scale": projection[1, 1] * HEIGHT / 2.0, "to_light": tuple(-np.asarray(SUN_DIRECTION)),
                    "radiance": (SUN_RADIANCE,) * 3, "light_view_projection": mat4(light_vp),
                    "light_view": mat4(light_view), "shadow_map": 0}
        for name, value in uniforms.items():
            if isinstance(value, bytes):
                self.program[name].write(value)
            else:
                self.program[name].value = value
        self.vao = ctx.vertex_array(self.program, [])
        self.color = ctx.texture((WIDTH, HEIGHT), 4, dtype="f4")
        self.fbo = ctx.framebuffer([self.color], ctx.depth_renderbuffer((WIDTH, HEIGHT)))
        self.shadow_map = self._draw_light_depth(light_vp, light_view)

    @staticmethod
    def _light_camera(strands):
        """Orthographic, fitted to the groom's bounding sphere, looking along the sun."""
        lo, hi = strands.bbox()
        center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0 * 1.02
        ortho = np.diag([1.0 / radius, 1.0 / radius, -2.0 / (3.0 * radius), 1.0])
        ortho[2, 3] = -4.0 / 3.0   # depth range 0.5..3.5 radii from the eye
        return look_at(center - np.asarray(SUN_DIRECTION) * 2.0 * radius, center), ortho

    def _draw_light_depth(self, light_vp, light_view):
        program = self.ctx.program(vertex_shader=LIGHT_VERTEX, fragment_shader=LIGHT_FRAGMENT)
        program["light_view_projection"].write(mat4(light_vp))
        program["light_view"].write(mat4(light_view))
        shadow_map = self.ctx.texture((1024, 1024), 1, dtype="f4")
        shadow_map.filter, shadow_map.repeat_x, shadow_map.repeat_y = (moderngl.NEAREST,) * 2, False, False
        depth = self.ctx.depth_renderbuffer((1024, 1024))
        fbo = self.ctx.framebuffer([shadow_map], depth)
        fbo.use()
        fbo.clear(1e10, 1e10, 1e10, 1e10, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        vao = self.ctx.vertex_array(program, [])
        vao.render(moderngl.LINES, vertices=2 * self.segments)
        self.ctx.finish()
        for resource in (vao, program, fbo, depth):
            resource.release()
        return shadow_map

    def frame(self):
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        for binding, buffer in enumerate(self.buffers):
            buffer.bind_to_storage_buffer(binding)
        self.shadow_map.use(0)
        self.vao.render(moderngl.TRIANGLES, vertices=6 * self.segments)
        self.ctx.finish()

    def coverage(self):
        """Share of pixels with alpha > 0, and whether every value is finite (one readback)."""
        rgba = np.frombuffer(self.color.read(), np.float32).reshape(HEIGHT, WIDTH, 4)
        return float((rgba[..., 3] > 0.0).mean()), bool(np.isfinite(rgba).all())


def best_ms(frame, repeat, prepare=lambda: None):
    """Best wall-clock ms of ``frame()`` (which ends with ctx.finish()) and its result, after
    WARMUP frames; ``prepare()`` runs before each frame, off the clock."""
    for _ in range(WARMUP):
        prepare()
        frame()
    best, best_result = math.inf, None
    for _ in range(repeat):
        prepare()
        t = time.perf_counter()
        result = frame()
        ms = (time.perf_counter() - t) * 1e3
        if ms < best:
            best, best_result = ms, result
    return best, best_result


def demo_groom():
    return scalp_groom(20000, 16, "wavy", 1)


def row(case, ours_ms, peer_ms, aim):
    ratio = ours_ms / peer_ms
    return case, f"{ours_ms:.1f}", f"{peer_ms:.1f}", f"{ratio:.2f}x", f"<= {aim}x", "met" if ratio <= aim else "missed"


def case_far_volume(gpu, repeat=5):
    """(c) The demo groom ~150 px across, drawn as a volume and unchanged, so its grid is reused.

    Compared per frame with the "raymarch alone": the ``gpu_ms`` of the "volume_raymarch" pass
    record in that same frame's report, which is the raymarch's ctx.finish()-bracketed wall
    time (software GL's timer queries read ~0). The best frame's pair is printed.
    """
    from hair_preview.addon.render import HairObject, Renderer, Settings, View, Light
    strands = demo_groom()
    lo, hi = strands.bbox()
    center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    projection = demo_projection()
    distance = radius * projection[1, 1] * HEIGHT / FAR_VOLUME_PX  # bounding sphere ~150 px across
    eye = center - np.array([0.0, distance, 0.0])
    view = View(look_at(eye, center), projection, WIDTH, HEIGHT)
    light = Light.sun(SUN_DIRECTION, intensity=SUN_RADIANCE)
    obj = HairObject("far", strands, version=1, positions_version=0)
    renderer = Renderer(gpu)

    def frame():
        result = renderer.render([obj], view, [light], Settings(lod="volume"), read=())
        gpu.ctx.finish()
        return result

    ms, result = best_ms(frame, repeat)
    renderer.release()
    passes = result.report["passes"]
    march = next(p for p in passes if p["name"] == "volume_raymarch")
    rebuilt = any(p["ran"] for p in passes if "voxel" in p["name"])
    case = "(c) far volume, unchanged" + (" (grid rebuilt!)" if rebuilt else "")
    return row(case, ms, march["gpu_ms"], 1.2)


def renderer_cases(gpu, strands, view_matrix, projection, floor_ms, repeat):
    """(a), (b) against the floor and (d) the bytes of an unchanged redraw."""
    from hair_preview.addon.render import HairObject, Renderer, Settings, View, Light
    view = View(view_matrix, projection, WIDTH, HEIGHT)
    light = Light.sun(SUN_DIRECTION, intensity=SUN_RADIANCE)
    settings = Settings(opaque=True, coverage_aa=False, shadows=True)
    renderer = Renderer(gpu)
    obj, moves = HairObject("demo", strands, version=1, positions_version=0), 0

    def frame():
        result = renderer.render([obj], view, [light], settings, read=())
        gpu.ctx.finish()
        return result

    unchanged_ms, unchanged = best_ms(frame, repeat)

    def move_one_point():  # back and forth, so the groom stays the demo's
        nonlocal obj, moves
        moves += 1
        strands.points[strands.point_count // 2] += 1e-3 if moves % 2 else -1e-3
        obj = HairObject("demo", strands, version=1, positions_version=moves)

    moved_ms, _ = best_ms(frame, repeat, move_one_point)
    renderer.release()
    up, back = unchanged.report["uploaded_bytes"], unchanged.report["read_back_bytes"]
    return (row("(a) unchanged redraw", unchanged_ms, floor_ms, 1.3),
            row("(b) one point moved", moved_ms, floor_ms, 1.5),
            ("(d) unchanged: uploaded / read back", f"{up} / {back} B", "-", "-", "0 / 0",
             "met" if up == 0 and back == 0 else "missed"))


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--floor-only", action="store_true")
    args = parser.parse_args(argv)
    if args.floor_only:
        ctx = moderngl.create_standalone_context(backend="egl", require=430)
    else:
        from hair_preview.addon.gpu.gl_context import create_headless_context
        gpu = create_headless_context()
        ctx = gpu.ctx
    print(f"GL: {ctx.info['GL_RENDERER']}")
    strands = demo_groom()
    view_matrix, projection = look_at(EYE, EYE + [0.0, 1.0, 0.0]), demo_projection()
    floor = Floor(ctx, strands, view_matrix, projection)
    floor_ms, _ = best_ms(floor.frame, args.repeat)
    covered, finite = floor.coverage()
    print(f"demo groom: {strands.strand_count} strands / {strands.segment_count} segments at {WIDTH}x{HEIGHT}")
    print(f"floor: {floor_ms:.1f} ms per frame (best of {args.repeat}); alpha > 0 on {covered:.1%} of the "
          f"pixels, {'all finite' if finite else 'NOT all finite'}")
    if args.floor_only:
        return 0 if covered > 0.05 and finite else 1
    unchanged, moved, transfers = renderer_cases(gpu, strands, view_matrix, projection, floor_ms, args.repeat)
    rows = [("case", "renderer ms", "floor/peer ms", "ratio", "aim", "aim met"),
            unchanged, moved, case_far_volume(gpu, args.repeat), transfers]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)))
    gpu.release()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
