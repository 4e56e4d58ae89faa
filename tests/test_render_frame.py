"""GPU tests of the raster hair renderer (headless EGL, llvmpipe is fine).

Golden images live in tests/golden/; rewrite them with HAIR_PREVIEW_REGEN_GOLDEN=1.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import moderngl
import numpy as np
import pytest

from hair_preview.addon.gpu import gl_state, shader_source
from hair_preview.addon.strands import StrandSet
from hair_preview.addon.render import (DEFAULT_PASSES, Frame, HairObject, HostTarget, Light, PassSpec, Renderer,
                                       Settings, View, render_frame)
from hair_preview.addon.render.passes import RenderPass
from hair_preview.addon.render.passes.fragment_lists import plan_tiles
from hair_preview.addon.strands import HairError, concatenate

GOLDEN = Path(__file__).parent / "golden"
REGEN = os.environ.get("HAIR_PREVIEW_REGEN_GOLDEN") == "1"
FAST = dict(shadow_map_size=256)


# ---- fixtures and scenes ---------------------------------------------------------------------



def sphere_hair(strands=1200, points=8, radius=0.1, length=0.07, seed=1, thickness=3e-4,
                transparency=None) -> StrandSet:
    """Strands rooted on a sphere, pushed out and drooping under gravity (Z up)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(strands, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t = np.linspace(0.0, 1.0, points)
    grav = np.array([0.0, 0.0, -1.0])
    p = radius * d[:, None] + length * (0.6 * t[None, :, None] * d[:, None]
                                        + 0.5 * (t ** 2)[None, :, None] * grav)
    p = p.reshape(-1, 3)
    n = len(p)
    shade = rng.uniform(0.8, 1.2, size=(strands, 1))
    color = np.repeat(np.array([[0.45, 0.28, 0.14]]) * shade, points, axis=0)
    kw = {} if transparency is None else {"transparency": np.full(n, transparency, np.float32)}
    return StrandSet.from_counts(p, points, thickness=np.full(n, thickness, np.float32),
                                 color=color, **kw)


def straight_strands(starts, direction, length, points=2, thickness=3e-4) -> StrandSet:
    starts = np.asarray(starts, np.float64)
    direction = np.asarray(direction, np.float64) / np.linalg.norm(direction)
    t = np.linspace(0.0, length, points)
    p = starts[:, None] + t[None, :, None] * direction
    return StrandSet.from_counts(p.reshape(-1, 3), points,
                                 thickness=np.full(len(starts) * points, thickness, np.float32))


def sun():
    return Light.sun((0.3, 0.6, -1.0), (1.0, 0.97, 0.92), 2.0)


def framed(hair, size=128, **kw):
    lo, hi = hair.bbox()
    return View.frame_bbox(lo, hi, size, size, **kw)


def assert_finite(frame: Frame):
    h, w = frame.report["height"], frame.report["width"]
    assert frame.color.shape == (h, w, 4) and frame.color.dtype == np.float32
    assert frame.depth.shape == (h, w) and frame.coverage.shape == (h, w)
    for name, arr in [("color", frame.color), ("depth", frame.depth), ("coverage", frame.coverage),
                      *frame.aovs.items()]:
        assert np.isfinite(arr).all(), f"{name} has NaN/Inf"
    assert frame.coverage.min() >= 0.0 and frame.coverage.max() <= 1.0 + 1e-6
    assert frame.color[..., :3].min() >= 0.0
    # premultiplied: colour where there is no coverage is zero
    assert np.all(frame.color[frame.coverage == 0.0] == 0.0)
    s = frame.aovs["shadow"]
    assert s.min() >= 0.0 and s.max() <= 1.0
    assert np.all(s[frame.coverage == 0.0] == 1.0)
    assert frame.depth.min() >= 0.0
    assert np.all(frame.depth[frame.aovs["fragments"] == 0] == 1e10)
    assert np.isfinite(frame.report["total_gpu_ms"])


def passes(frame: Frame) -> dict:
    return {p["name"]: p for p in frame.report["passes"]}


def image_error(a: np.ndarray, b: np.ndarray, threshold=0.1):
    diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
    return float(diff.mean()), float((diff > threshold).mean())


# ---- golden images ---------------------------------------------------------------------------

GOLDEN_SCENES = {
    "sphere_lists_sun": lambda: (sphere_hair(2500), [sun()], Settings(**FAST), {}),
    "sphere_opaque_spot_point": lambda: (
        sphere_hair(2500, seed=2),
        [Light.spot((0.35, -0.35, 0.35), (-1.0, 1.0, -1.0), math.radians(40), (1.0, 0.8, 0.6), 3.0),
         Light.point((-0.3, -0.3, 0.1), (0.5, 0.6, 1.0), 1.5)],
        Settings(coverage_aa=False, **FAST), {}),
    "transparent_from_top": lambda: (
        sphere_hair(2500, seed=3, transparency=0.5), [sun()], Settings(**FAST),
        {"direction": (0.0, 0.3, -1.0), "up": (0.0, 1.0, 0.0)}),
}


@pytest.mark.parametrize("name", sorted(GOLDEN_SCENES))
def test_golden_image(gpu, name):
    hair, lights, settings, view_kw = GOLDEN_SCENES[name]()
    frame = render_frame(hair, framed(hair, 128, margin=0.8, **view_kw), lights, settings, ctx=gpu)
    assert_finite(frame)
    path = GOLDEN / f"{name}.npz"
    shadow = frame.aovs["shadow"]
    if REGEN or not path.exists():
        GOLDEN.mkdir(exist_ok=True)
        np.savez_compressed(path, color=frame.color.astype(np.float16), shadow=shadow.astype(np.float16))
        if not REGEN:
            pytest.fail(f"golden image {path.name} was missing: written, check it in")
        return
    ref = np.load(path)
    mae, over = image_error(frame.color, ref["color"])
    assert mae < 0.01 and over < 0.01, f"{name}: color mean abs error {mae:.4f}, {over:.2%} pixels off"
    mae, over = image_error(shadow, ref["shadow"])
    assert mae < 0.02 and over < 0.02, f"{name}: shadow mean abs error {mae:.4f}, {over:.2%} pixels off"


# ---- linked lists ----------------------------------------------------------------------------

def test_order_independence(gpu):
    hair = sphere_hair(seed=4, transparency=0.3)
    view = framed(hair)
    settings = Settings(**FAST)
    a = render_frame(hair, view, [sun()], settings, ctx=gpu)
    perm = np.random.default_rng(0).permutation(hair.strand_count)
    b = render_frame(hair.select(perm), view, [sun()], settings, ctx=gpu)
    assert_finite(a)
    assert_finite(b)
    assert passes(a)["strand_fragment_lists"]["ran"]
    mae, over = image_error(a.color, b.color, threshold=0.05)
    assert mae < 0.003 and over < 0.01, (mae, over)
    np.testing.assert_allclose(a.depth, b.depth, rtol=1e-5)


def test_small_node_pool_draws_in_tiles_and_loses_nothing(gpu):
    hair = sphere_hair(seed=5, transparency=0.3)
    view = framed(hair)
    full = render_frame(hair, view, [sun()], Settings(**FAST), ctx=gpu)
    whole = full.report["fragment_lists"]
    assert whole["tiles"] == 1 and whole["dropped"] == 0
    for budget in (0, 16 * 300, 16 * (whole["fragments"] // 3)):
        tiny = render_frame(hair, view, [sun()], Settings(node_budget_bytes=budget, **FAST), ctx=gpu)
        assert_finite(tiny)
        stats = tiny.report["fragment_lists"]
        assert stats["dropped"] == 0 and stats["fragments"] == stats["stored"] == whole["fragments"]
        assert stats["tiles"] > 1 and stats["whole_frame_build_overflowed"]
        assert stats["node_capacity"] >= stats["budget_nodes"] == budget // stats["node_bytes"]
        assert int(tiny.aovs["fragments"].sum()) == whole["fragments"]
        np.testing.assert_allclose(tiny.color, full.color, atol=1e-6)
        np.testing.assert_array_equal(tiny.depth, full.depth)
    # the graph still works with a normal budget afterwards
    again = render_frame(hair, view, [sun()], Settings(**FAST), ctx=gpu)
    assert again.report["fragment_lists"]["tiles"] == 1
    np.testing.assert_array_equal(again.color, full.color)


def test_tiled_renderer_counts_first_after_an_overflow(gpu):
    hair = sphere_hair(seed=5)
    view = framed(hair)
    renderer = Renderer(gpu)
    try:
        settings = Settings(node_budget_bytes=16 * 500, **FAST)
        first = renderer.render(hair, view, [sun()], settings, read=("color",))
        second = renderer.render(hair, view, [sun()], settings, read=("color",))
        assert first.report["fragment_lists"]["whole_frame_build_overflowed"]
        assert not second.report["fragment_lists"]["whole_frame_build_overflowed"]
        assert second.report["fragment_lists"]["tiles"] == first.report["fragment_lists"]["tiles"] > 1
        np.testing.assert_array_equal(first.color, second.color)
    finally:
        renderer.release()


def test_plan_tiles_fits_the_pool_and_covers_every_fragment():
    rng = np.random.default_rng(3)
    counts = rng.poisson(3.0, size=(40, 30)).astype(np.uint32)
    counts[7, :] = 50            # a row deeper than the pool: split into column runs
    counts[9:12, :] = 0          # empty rows: in no tile
    tiles, capacity = plan_tiles(counts, 200)
    assert capacity == 200
    covered = np.zeros(counts.shape, np.int32)
    for x, y, w, h in tiles:
        assert counts[y:y + h, x:x + w].sum() <= capacity
        covered[y:y + h, x:x + w] += 1
    assert covered.max() == 1 and np.all(covered[counts > 0] == 1)
    assert any(h == 1 and w < 30 for x, y, w, h in tiles)
    _, deep = plan_tiles(np.array([[5, 900]], np.uint32), 100)
    assert deep == 900                      # one pixel deeper than the pool: the pool grows
    many, grown = plan_tiles(np.full((100, 100), 10, np.uint32), 10, max_tiles=8)
    assert len(many) <= 8 and 100 * 100 * 10 // 8 <= grown <= 100 * 100 * 10 // 6


def test_sorted_fragment_count_setting(gpu):
    hair = sphere_hair(seed=6, transparency=0.4)
    view = framed(hair)
    k1 = render_frame(hair, view, [sun()], Settings(sorted_fragments=1, **FAST), ctx=gpu)
    k16 = render_frame(hair, view, [sun()], Settings(sorted_fragments=16, **FAST), ctx=gpu)
    assert_finite(k1)
    assert_finite(k16)
    np.testing.assert_allclose(k1.coverage, k16.coverage, atol=2e-3)  # 1 - prod(1 - a): order-free


# ---- shadows ---------------------------------------------------------------------------------

def test_adsm_deeper_fragments_darker(gpu):
    # Layers of dense strands along X stacked in Z; the sun shines straight down; the camera
    # looks from the side, so image rows go down through the layers.
    layers, per_layer = 6, 64
    starts = [(-0.05, -0.02 + 0.04 * j / per_layer, -0.006 * k)
              for k in range(layers) for j in range(per_layer)]
    hair = straight_strands(starts, (1, 0, 0), 0.1, points=4, thickness=8e-4)
    view = View.look_at((0.0, -0.4, -0.015), (0.0, 0.0, -0.015), (0, 0, 1), 20.0, 96, 96, 0.1, 1.0)
    settings = Settings(coverage_aa=False, strand_spacing=2e-3, shadow_opacity=0.3,
                        shadow_epsilon=5e-4, pcf_radius=1, shadow_map_size=128)
    frame = render_frame(hair, view, [Light.sun((0.0, 0.0, -1.0))], settings, ctx=gpu)
    assert_finite(frame)
    shadow = frame.aovs["shadow"]
    hit = frame.coverage > 0.5
    rows = [r for r in range(96) if hit[r].sum() > 10]
    groups = [[rows[0]]]  # consecutive image rows = one layer
    for r in rows[1:]:
        (groups[-1].append(r) if r == groups[-1][-1] + 1 else groups.append([r]))
    assert len(groups) == layers
    darkest = [min(float(shadow[r][hit[r]].mean()) for r in g) for g in groups]
    assert darkest[0] > 0.95, darkest          # top layer: fully lit
    assert all(b < a for a, b in zip(darkest, darkest[1:])), darkest
    assert darkest[-1] < 0.05, darkest         # 0.7^(3*5+1)
    # and the shadow darkens the colour
    top = frame.color[..., 0][hit & (shadow > 0.9)].mean()
    low = frame.color[..., 0][hit & (shadow < 0.3)].mean()
    assert low < 0.5 * top


def test_every_light_kind_shadows_and_stays_finite(gpu):
    hair = sphere_hair(seed=7)
    view = framed(hair)
    lights = [Light.sun((0, 0, -1.0)),
              Light.spot((0, -0.4, 0.3), (0, 1, -0.75), math.radians(50)),
              Light.point((0.3, -0.3, 0.3)),
              Light.point((0.0, 0.0, 0.0))]  # inside the hair
    frame = render_frame(hair, view, lights, Settings(**FAST), ctx=gpu)
    assert_finite(frame)
    stats = frame.report["shadow_map"]
    assert stats["lights"] == [0, 1, 2, 3]
    assert "inside" in stats["projections"][3]
    assert frame.aovs["shadow"][frame.coverage > 0.5].min() < 0.9


# ---- shading robustness ----------------------------------------------------------------------

KK_TEST_FRAG = """
#include "raster/kajiya_kay.glsl"
uniform vec3 u_T[8];
uniform vec3 u_L[8];
uniform vec3 u_E[8];
uniform float u_p[8];
out vec4 o;
void main() {
    int i = int(gl_FragCoord.x);
    vec3 N = any_perpendicular(safe_normalize(u_T[i], vec3(0, 0, 1)));
    KajiyaKayParams k = KajiyaKayParams(1.0, 0.1, u_p[i], 1.0, 0.1, u_p[i], 1.0, vec3(1.0), vec3(1.0));
    o = vec4(kajiya_kay_diffuse(u_T[i], u_L[i]), kajiya_kay_specular(u_T[i], u_L[i], u_E[i], u_p[i]),
             tressfx_kajiya_kay(u_T[i], N, u_L[i], u_E[i], vec3(0.5), k).r, 0.0);
}
"""


def test_kajiya_kay_degenerate_inputs_finite(gpu, tmp_path):
    (tmp_path / "raster").mkdir()
    (tmp_path / "common").mkdir()
    for rel in ("raster/kajiya_kay.glsl", "common/math.glsl"):
        (tmp_path / rel).write_text((shader_source.SHADER_ROOT / rel).read_text())
    (tmp_path / "kk_test.frag").write_text(KK_TEST_FRAG)
    fs = shader_source.build("kk_test.frag", 430, root=tmp_path)
    vs = shader_source.build("common/fullscreen.vert", 430)
    ctx = gpu.ctx
    prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
    z, x = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    cases = [  # T, L, E, exponent
        (z, z, x, 0.0),        # T parallel to L, exponent 0 (0^0)
        (z, x, z, 1e4),        # T parallel to E, huge exponent
        (z, z, z, 1.0),        # all parallel
        (z, (0, 0, -1.0), z, 0.0),
        (z, x, x, 1e4),        # perpendicular: the highlight peak, 1^1e4
        ((0, 0, 1.0000001), x, (-1.0, 0, 0), 80.0),  # |cos| slightly over 1
        ((0.0, 0.0, 0.0), x, x, 1.0),  # zero tangent
        (x, (0.6, 0.8, 0), (-0.6, -0.8, 0), 1e4),  # on the mirror cone
    ]
    arr = lambda k, n: np.asarray([c[k] for c in cases], np.float32).reshape(8, n).tobytes()
    prog["u_T"].write(arr(0, 3))
    prog["u_L"].write(arr(1, 3))
    prog["u_E"].write(arr(2, 3))
    prog["u_p"].write(np.asarray([c[3] for c in cases], np.float32).tobytes())
    tex = ctx.texture((8, 1), 4, dtype="f4")
    fbo = ctx.framebuffer([tex])
    fbo.use()
    ctx.vertex_array(prog, []).render(vertices=3)
    out = np.frombuffer(tex.read(), np.float32).reshape(8, 4)
    assert np.isfinite(out).all(), out
    assert (out[:, :3] >= 0).all()
    assert out[0, 0] == pytest.approx(0.0, abs=1e-3)  # diffuse sin(T, L) = 0 for T || L
    assert out[0, 1] == pytest.approx(1.0)  # exponent 0: pow(x, 0) = 1
    assert out[4, 1] == pytest.approx(1.0, abs=1e-3)  # mirror direction, exponent 1e4
    assert out[7, 1] == pytest.approx(1.0, abs=1e-2)
    tex.release()
    fbo.release()


@pytest.mark.parametrize("exponent", [0.0, 1.0, 1e4])
def test_real_shading_tangent_along_light_and_eye(gpu, exponent):
    # strands pointing straight at the camera (T || E) and lit along their length (T || L)
    grid = np.stack(np.meshgrid(np.linspace(-0.02, 0.02, 5), np.linspace(-0.02, 0.02, 5)), -1).reshape(-1, 2)
    starts = np.column_stack([grid[:, 0], np.full(len(grid), 0.05), grid[:, 1]])
    hair = straight_strands(starts, (0, -1, 0), 0.05, points=4, thickness=1e-3)
    view = View.look_at((0, -0.3, 0), (0, 0, 0), (0, 0, 1), 30.0, 64, 64, 0.05, 2.0)
    lights = [Light.sun((0, 1.0, 0)), Light.sun((0, -1.0, 0))]
    s = Settings(primary_exponent=exponent, secondary_exponent=exponent, **FAST)
    for aa in (True, False):
        frame = render_frame(hair, view, lights, s.replace(coverage_aa=aa), ctx=gpu)
        assert_finite(frame)
        assert frame.coverage.max() > 0.0
        assert frame.color[..., :3].max() > 0.0


# ---- strand widths, camera placement, image orientation -------------------------------------

def _px_per_metre(view: View, distance: float) -> float:
    return view.projection[1, 1] * 0.5 * view.height / distance


@pytest.mark.parametrize("width_px", [0.05, 200.0])
def test_extreme_strand_widths(gpu, width_px):
    view = View.look_at((0, -1.0, 0), (0, 0, 0), (0, 0, 1), 40.0, 256, 256, 0.1, 10.0)
    thickness = width_px / _px_per_metre(view, 1.0)
    xs = np.linspace(-0.2, 0.2, 3) if width_px < 1 else np.array([0.0])
    starts = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, -0.25)])
    hair = straight_strands(starts, (0, 0, 1), 0.5, points=5, thickness=thickness)
    frame = render_frame(hair, view, [sun()], Settings(**FAST), ctx=gpu)
    assert_finite(frame)
    mid_row = frame.coverage[128]
    if width_px < 1:
        # drawn one pixel wide but faded to its true width: summed coverage across ~ 0.05 px
        total = mid_row.sum() / len(xs)
        assert 0.02 < total < 0.12, total
        assert frame.coverage.max() <= 0.1
    else:
        covered = (mid_row > 0.5).sum()
        assert 190 <= covered <= 210, covered
        assert mid_row[128] > 0.99
    opaque = render_frame(hair, view, [sun()], Settings(coverage_aa=False, **FAST), ctx=gpu)
    assert_finite(opaque)
    assert (opaque.coverage[128] > 0.5).sum() >= (1 if width_px < 1 else 190)


def test_camera_inside_hair(gpu):
    hair = sphere_hair(strands=1500, seed=8, radius=0.1, length=0.12)
    eye = (0.0, 0.0, 0.0)  # the centre of the head sphere: strands all around, some behind
    view = View.look_at(eye, (0.0, 1.0, 0.0), (0, 0, 1), 90.0, 128, 128, 1e-3, 5.0)
    for settings in (Settings(**FAST), Settings(coverage_aa=False, **FAST)):
        frame = render_frame(hair, view, [sun()], settings, ctx=gpu)
        assert_finite(frame)
        assert frame.coverage.mean() > 0.05
    # and from right among the strands
    view = View.look_at((0.0, -0.13, 0.0), (0.0, 1.0, 0.0), (0, 0, 1), 70.0, 128, 128, 1e-3, 5.0)
    frame = render_frame(hair, view, [sun()], Settings(**FAST), ctx=gpu)
    assert_finite(frame)


def test_row_zero_is_top(gpu):
    hair = straight_strands([(-0.05, 0, 0.05)], (1, 0, 0), 0.1, points=3, thickness=1e-2)
    view = View.look_at((0, -0.5, 0), (0, 0, 0), (0, 0, 1), 40.0, 64, 64, 0.05, 5.0)
    frame = render_frame(hair, view, [], Settings(**FAST), ctx=gpu)
    rows = np.flatnonzero(frame.coverage.max(axis=1) > 0.5)
    assert len(rows) and rows.max() < 32
    assert frame.depth[rows[0]].min() == pytest.approx(0.5, rel=0.02)


# ---- frame graph -----------------------------------------------------------------------------

REPORT_KEYS = {"width", "height", "strands", "segments", "lod", "passes", "total_gpu_ms"}


def test_frame_graph_decisions(gpu):
    hair = sphere_hair(strands=300, seed=9)
    view = framed(hair, 64)
    # no lights: no shadow map
    f = render_frame(hair, view, [], Settings(**FAST), ctx=gpu)
    assert_finite(f)
    assert REPORT_KEYS <= set(f.report)
    assert f.report["lod"] == "raster" and f.report["strands"] == 300 and f.report["segments"] == 300 * 7
    p = passes(f)
    assert not p["light_depth_maps"]["ran"] and "no lights" in p["light_depth_maps"]["reason"]
    assert not p["ambient_occlusion"]["ran"] and "not asked" in p["ambient_occlusion"]["reason"]
    for entry in f.report["passes"]:
        assert set(entry) >= {"name", "ran", "reason", "gpu_ms"} and entry["reason"]
        assert entry["gpu_ms"] >= 0.0 and (entry["ran"] or entry["gpu_ms"] == 0.0)
    assert np.all(f.aovs["shadow"] == 1.0)
    # opaque hair, AA off: no linked lists
    f = render_frame(hair, view, [sun()], Settings(coverage_aa=False, **FAST), ctx=gpu)
    p = passes(f)
    assert p["opaque_strands"]["ran"] and p["light_depth_maps"]["ran"]
    assert not p["strand_fragment_lists"]["ran"] and not p["fragment_list_resolve"]["ran"]
    assert "opaque" in p["strand_fragment_lists"]["reason"]
    # opaque hair with AA on, or transparent hair: linked lists
    f = render_frame(hair, view, [sun()], Settings(**FAST), ctx=gpu)
    assert passes(f)["strand_fragment_lists"]["ran"] and not passes(f)["opaque_strands"]["ran"]
    f = render_frame(hair, view, [sun()], Settings(coverage_aa=False, opaque=False, **FAST), ctx=gpu)
    assert passes(f)["fragment_list_resolve"]["ran"]
    # forced tier 3.3: no linked lists, and the reason says so
    f = render_frame(hair, view, [sun()], Settings(force_tier="3.3", **FAST), ctx=gpu)
    assert_finite(f)
    p = passes(f)
    assert f.report["tier"] == "3.3"
    assert not p["strand_fragment_lists"]["ran"] and "tier 3.3" in p["strand_fragment_lists"]["reason"]
    assert p["opaque_strands"]["ran"] and "tier 3.3" in p["opaque_strands"]["reason"]
    # AO asked: the AO pass runs (tests/test_render_ao.py has the rest)
    f = render_frame(hair, view, [sun()], Settings(ambient_occlusion=True, ao_resolution=32, **FAST), ctx=gpu)
    assert passes(f)["ambient_occlusion"]["ran"] and "density grid" in passes(f)["ambient_occlusion"]["reason"]
    # shadows off / light that casts none
    f = render_frame(hair, view, [sun()], Settings(shadows=False, **FAST), ctx=gpu)
    assert "off" in passes(f)["light_depth_maps"]["reason"]


def test_tier_33_matches_tier_43_opaque(gpu):
    hair = sphere_hair(strands=600, seed=10)
    view = framed(hair, 96)
    s = Settings(coverage_aa=False, **FAST)
    a = render_frame(hair, view, [sun()], s, ctx=gpu)
    b = render_frame(hair, view, [sun()], s.replace(force_tier="3.3"), ctx=gpu)
    assert_finite(b)
    assert a.report["tier"] == "4.3" and b.report["tier"] == "3.3"
    mae, over = image_error(a.color, b.color, 0.02)
    assert mae < 1e-3 and over < 1e-3


def test_empty_strands_and_several_sets(gpu):
    empty = StrandSet(points=np.zeros((0, 3)), offsets=np.zeros(1, np.int64))
    view = View.look_at((0, -1, 0), (0, 0, 0), (0, 0, 1), 40.0, 32, 32, 0.1, 10.0)
    f = render_frame(empty, view, [sun()], Settings(**FAST), ctx=gpu)
    assert_finite(f)
    assert f.coverage.max() == 0.0 and all(not p["ran"] for p in f.report["passes"])
    a, b = sphere_hair(strands=100, seed=11), sphere_hair(strands=50, seed=12)
    f = render_frame([a, b], framed(a, 32), [sun()], Settings(**FAST), ctx=gpu)
    assert f.report["strands"] == 150


def test_versions_decide_what_is_rewritten(gpu):
    """A kept renderer rebuilds, rewrites or reuses an object's buffers by its versions alone:
    unchanged costs no upload, moved points rewrite positions and tangents in place (same GL
    objects, 32 bytes a point), a new version rebuilds that object only."""
    renderer = Renderer(gpu)
    hair = sphere_hair(strands=400, seed=13)
    other = sphere_hair(strands=50, seed=16)
    view = framed(hair, 64)
    s = Settings(coverage_aa=False, **FAST)
    keep = HairObject("other", other, version=1)
    first = renderer.render([HairObject("hair", hair, 1, 0), keep], view, [sun()], s, read=("color",))
    states = {o["name"]: o["gpu_state"] for o in first.report["objects"]}
    assert states == {"hair": "built", "other": "built"} and first.report["uploaded_bytes"] > 0
    buffers = renderer._states["hair"].buffers
    handles = {k: v.glo for k, v in buffers.resources.items()}
    again = renderer.render([HairObject("hair", hair, 1, 0), keep], view, [sun()], s, read=("color",))
    assert again.report["uploaded_bytes"] == 0 and np.array_equal(again.color, first.color)
    assert {o["gpu_state"] for o in again.report["objects"]} == {"reused"}
    moved = StrandSet(points=hair.points + np.float32([0.02, 0.0, 0.0]), offsets=hair.offsets,
                      thickness=hair.thickness, color=hair.color)
    second = renderer.render([HairObject("hair", moved, 1, 1), keep], view, [sun()], s, read=("color",))
    assert second.report["objects"][0]["gpu_state"] == "positions updated"
    assert second.report["objects"][1]["gpu_state"] == "reused"
    assert second.report["uploaded_bytes"] == 32 * moved.point_count
    assert renderer._states["hair"].buffers is buffers
    assert {k: v.glo for k, v in buffers.resources.items()} == handles
    assert image_error(first.color, second.color)[0] > 1e-3
    fresh = render_frame([moved, other], view, [sun()], s, ctx=gpu)
    assert image_error(second.color, fresh.color)[0] < 1e-6
    recolored = StrandSet(points=moved.points, offsets=moved.offsets, thickness=moved.thickness,
                          color=np.full_like(moved.color, 0.9))
    third = renderer.render([HairObject("hair", recolored, 2, 1), keep], view, [sun()], s, read=("color",))
    assert third.report["objects"][0]["gpu_state"] == "rebuilt"
    assert renderer._states["other"].buffers is not None and third.color[..., 0].max() > second.color[..., 0].max()
    renderer.release()


def test_several_objects_draw_from_their_own_buffers(gpu):
    """Two objects in one frame look as the two joined into one set."""
    a, b = sphere_hair(strands=300, seed=21), sphere_hair(strands=200, seed=22, radius=0.08)
    view = framed(a, 64)
    for s in (Settings(coverage_aa=False, **FAST), Settings(**FAST)):
        apart = render_frame([a, b], view, [sun()], s, ctx=gpu)
        joined = render_frame(concatenate([a, b]), view, [sun()], s, ctx=gpu)
        mae, over = image_error(apart.color, joined.color, 0.02)
        assert mae < 1e-4 and over < 1e-3, (mae, over)
        assert apart.report["strands"] == 500 and len(apart.report["objects"]) == 2


def test_pass_list_is_extensible(gpu):
    calls = []

    class CountingPass(RenderPass):
        name = "volume_stub"

        def run(self, frame, obj=None):
            calls.append(frame.plan.mode)

        def release(self):
            calls.append("released")

    before = DEFAULT_PASSES
    renderer = Renderer(gpu)
    renderer.insert_pass(PassSpec("volume_stub", lambda plan: (True, "test pass"),
                                  lambda g, t, p: CountingPass(g, t)), after="light_depth_maps")
    renderer.insert_pass(PassSpec("lod_blend_stub", lambda plan: (False, "lod is raster"), lambda g, t, p: None),
                         before="opaque_strands")
    hair = sphere_hair(strands=50, seed=14)
    f = renderer.render(hair, framed(hair, 32), [], Settings(**FAST))
    names = [p["name"] for p in f.report["passes"]]
    assert names.index("volume_stub") == names.index("light_depth_maps") + 1
    assert names.index("lod_blend_stub") == names.index("opaque_strands") - 1
    assert calls == ["fragment_lists"]
    renderer.release()
    assert calls == ["fragment_lists", "released"]
    assert DEFAULT_PASSES is before and "volume_stub" not in [p.name for p in DEFAULT_PASSES]
    with pytest.raises(ValueError, match="already"):
        renderer.insert_pass(PassSpec("voxelize", lambda plan: (False, ""), lambda g, t, p: None))


def test_timer_queries_are_reused_and_release_frees_everything(gpu):
    renderer = Renderer(gpu)
    hair = sphere_hair(strands=200, seed=17)
    view = framed(hair, 48)
    settings = [Settings(**FAST), Settings(lod="volume", volume_resolution=32, **FAST),
                Settings(ambient_occlusion=True, ao_resolution=32, **FAST)]
    for s in settings:
        renderer.render(hair, view, [sun()], s, read=("color",))
    queries = renderer.timers.query_count
    for _ in range(3):
        for s in settings:
            renderer.render(hair, view, [sun()], s, read=("color",))
    assert renderer.timers.query_count == queries
    held = []
    for state in renderer._states.values():
        held += list(state.buffers.resources.values())
        held += [state.volume.voxelizer.accumulators, state.ao.voxelizer.accumulators]
    held += [layer.fbo for layer in renderer._layers.values()]
    assert all(type(r.mglo).__name__ != "InvalidObject" for r in held)
    renderer.release()
    assert all(type(r.mglo).__name__ == "InvalidObject" for r in held)
    assert not renderer._states and not renderer._pass_objects and not renderer._layers


def test_bad_settings_views_and_lights_are_hair_errors(gpu):
    hair = sphere_hair(strands=20, seed=18)
    for make in (lambda: Settings(strand_spacing=0.0), lambda: Settings(force_tier="9.9"),
                 lambda: View.look_at((0, 0, 0), (0, 0, 0)), lambda: Light(kind="laser"),
                 lambda: render_frame(hair, "not a view", [], ctx=gpu),
                 lambda: Renderer(gpu).render(hair, framed(hair, 16), [], read=("colour",))):
        with pytest.raises(HairError):
            make()


def _host(ctx, size, color, depth):
    """A host framebuffer (the viewport's stand-in): RGBA32F colour filled with ``color``, a
    depth buffer at ``depth``."""
    tex = ctx.texture(size, 4, dtype="f4")
    rb = ctx.depth_renderbuffer(size)
    fbo = ctx.framebuffer(color_attachments=[tex], depth_attachment=rb)
    fbo.clear(*color, depth=depth)
    return fbo, (tex, rb)


def test_host_target_composites_over_and_is_hidden_by_its_depth(gpu):
    hair = sphere_hair(strands=300, seed=19)
    view = framed(hair, 48)
    s = Settings(**FAST)
    ref = render_frame(hair, view, [sun()], s, ctx=gpu)
    renderer = Renderer(gpu)
    blue = (0.0, 0.0, 1.0, 1.0)
    fbo, parts = _host(gpu.ctx, (48, 48), blue, 1.0)
    frame = renderer.render(hair, view, [sun()], s, target=HostTarget(fbo))
    assert frame.report["target"] == "host framebuffer" and frame.report["read_back_bytes"] == 0
    host = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(48, 48, 4)[::-1]
    expected = ref.color + np.float32(blue) * (1.0 - ref.color[..., 3:4])
    assert np.abs(host - expected).max() < 1e-5
    fbo.clear(*blue, depth=0.0)                       # the host's meshes in front of everything
    renderer.render(hair, view, [sun()], s, target=HostTarget(fbo))
    host = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(48, 48, 4)
    assert np.array_equal(host, np.broadcast_to(np.float32(blue), host.shape))
    renderer.release()
    for res in (fbo, *parts):
        res.release()


def test_host_passepartout_dims_the_hair_outside_the_camera_frame_only(gpu):
    hair = sphere_hair(strands=300, seed=24)
    view = framed(hair, 48)
    s = Settings(**FAST)
    renderer = Renderer(gpu)
    black = (0.0, 0.0, 0.0, 1.0)
    plain, plain_parts = _host(gpu.ctx, (48, 48), black, 1.0)
    dimmed, dimmed_parts = _host(gpu.ctx, (48, 48), black, 1.0)
    try:
        renderer.render(hair, view, [sun()], s, target=HostTarget(plain))
        renderer.render(hair, view, [sun()], s, target=HostTarget(dimmed, passepartout=(0.0, 0.0, 23.9, 47.9, 0.75)))
        a = np.frombuffer(plain.read(components=4, dtype="f4"), np.float32).reshape(48, 48, 4)
        b = np.frombuffer(dimmed.read(components=4, dtype="f4"), np.float32).reshape(48, 48, 4)
        assert a[:, 24:, :3].max() > 0.05 and a[:, :24, :3].max() > 0.05
        np.testing.assert_array_equal(b[:, :24], a[:, :24])                     # inside the frame
        np.testing.assert_allclose(b[:, 24:, :3], a[:, 24:, :3] * 0.25, atol=1e-6)  # outside: dimmed
    finally:
        renderer.release()
        for res in (plain, dimmed, *plain_parts, *dimmed_parts):
            res.release()
    for bad in [(0, 0, 1, 1), (0, 0, 1, 1, 1.5), (0, 0, float("nan"), 1, 0.5)]:
        with pytest.raises(ValueError, match="passepartout"):
            HostTarget(plain, passepartout=bad)


@pytest.mark.parametrize("lod", ["raster", "volume"])
def test_composite_again_puts_the_last_frame_on_a_new_host_image_without_drawing(gpu, lod):
    hair = sphere_hair(strands=300, seed=23)
    view = framed(hair, 48)
    s = Settings(lod=lod, volume_resolution=32, **FAST)
    renderer = Renderer(gpu)
    blue = (0.0, 0.0, 1.0, 1.0)
    first, first_parts = _host(gpu.ctx, (48, 48), blue, 1.0)
    again, again_parts = _host(gpu.ctx, (48, 48), blue, 1.0)
    small, small_parts = _host(gpu.ctx, (40, 40), blue, 1.0)
    try:
        assert renderer.composite_again(HostTarget(again)) is None          # nothing drawn yet
        drawn = renderer.render(HairObject("h", hair, 1), view, [sun()], s, target=HostTarget(first))
        report = renderer.composite_again(HostTarget(again))
        assert report["composited_again"] and report["passes"] == drawn.report["passes"]
        assert np.array_equal(np.frombuffer(again.read(components=4, dtype="f4"), np.float32),
                              np.frombuffer(first.read(components=4, dtype="f4"), np.float32))
        assert renderer.composite_again(HostTarget(small)) is None          # another size
        renderer.render(HairObject("h", hair, 1), view, [sun()], s)          # its own target: no host frame
        assert renderer.composite_again(HostTarget(again)) is None
        renderer.render(HairObject("h", hair, 1), view, [sun()], s, target=HostTarget(first))
        renderer.forget("h")
        assert renderer.composite_again(HostTarget(again)) is None
    finally:
        renderer.release()
        for res in (first, again, small, *first_parts, *again_parts, *small_parts):
            res.release()


@pytest.mark.parametrize("settings", [Settings(**FAST), Settings(lod="volume", volume_resolution=32,
                                                                  ambient_occlusion=True, ao_resolution=32, **FAST)],
                         ids=["raster", "volume with AO"])
def test_a_frame_in_an_attached_context_leaves_the_gl_state(gpu, attached, settings):
    """The viewport shares Blender's context: with odd state bound by the host (program, VAO,
    framebuffer, viewport, blend, depth, cull, buffers, images, textures), a frame drawn into
    the host's framebuffer leaves every captured GL field as it found it."""
    hair = sphere_hair(strands=200, seed=20)
    view = framed(hair, 40)
    fbo, parts = _host(attached, (40, 40), (0.1, 0.2, 0.3, 1.0), 1.0)
    prog = attached.program(vertex_shader="#version 330\nvoid main() { gl_Position = vec4(0.0); }",
                            fragment_shader="#version 330\nout vec4 c; void main() { c = vec4(1.0); }")
    vao = attached.vertex_array(prog, [])
    buf = attached.buffer(reserve=64)
    tex = attached.texture((4, 4), 4, dtype="f4")
    renderer = Renderer(attached)
    fbo.use()
    fbo.viewport = (2, 3, 30, 31)
    attached.enable(moderngl.BLEND | moderngl.CULL_FACE | moderngl.DEPTH_TEST)
    attached.blend_func = moderngl.SRC_ALPHA, moderngl.ONE
    attached.depth_func = ">"
    attached.cull_face = "front"
    buf.bind_to_storage_buffer(3)
    buf.bind_to_storage_buffer(11)
    tex.use(5)
    tex.bind_to_image(1, read=True, write=False)
    vao.render(moderngl.POINTS, vertices=1)       # leaves the host's program and VAO bound
    before = gl_state.capture()
    renderer.render(hair, view, [sun()], settings, target=HostTarget(fbo, (0, 0, 40, 40)))
    after = gl_state.capture()
    assert not gl_state.differences(before, after), gl_state.differences(before, after)
    renderer.release()
    for res in (vao, prog, buf, tex, fbo, *parts):
        res.release()


def test_moderngl_context_entry(gpu):
    # the viewport path: a moderngl.Context from moderngl.create_context() in a draw handler,
    # passed straight to render_frame (wrapped once, tier decided once)
    from hair_preview.addon.render import as_gpu_context, attach_current_context
    wrapped = as_gpu_context(gpu.ctx)
    assert wrapped is as_gpu_context(gpu.ctx) and not wrapped.owned
    assert wrapped.tier.name == gpu.tier.name
    hair = sphere_hair(strands=100, seed=15)
    f = render_frame(hair, framed(hair, 32), [sun()], Settings(**FAST), ctx=gpu.ctx)
    assert_finite(f)
    ref = render_frame(hair, framed(hair, 32), [sun()], Settings(**FAST), ctx=gpu)
    assert image_error(f.color, ref.color)[0] < 1e-3
    try:  # needs a GLX/WGL/CGL context current on this thread (Blender's); EGL cannot "detect"
        attached = attach_current_context()
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"no detectable current context here: {exc}")
    assert not attached.owned


def test_degenerate_strand_data_stays_finite(gpu):
    # zero-length segments, zero thickness, fully transparent points, a strand along the view axis
    pts = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0.05], [0, 0, 0.1],          # repeated root point
                    [0.02, 0, 0], [0.02, 0, 0.05], [0.02, 0, 0.05], [0.02, 0, 0.1],  # repeated middle
                    [-0.02, 0, 0.05], [-0.02, 0.05, 0.05], [-0.02, 0.1, 0.05], [-0.02, 0.15, 0.05]],
                   np.float32)
    thickness = np.array([0, 0, 0, 0, 1e-3, 1e-3, 1e-3, 1e-3, 5e-4, 5e-4, 5e-4, 5e-4], np.float32)
    transparency = np.array([0, 0, 0, 0, 1, 1, 0.5, 0, 0, 0, 0, 0], np.float32)
    hair = StrandSet.from_counts(pts, 4, thickness=thickness, transparency=transparency)
    hair.validate()
    view = View.look_at((0, -0.3, 0.05), (0, 0, 0.05), (0, 0, 1), 40.0, 64, 64, 0.05, 2.0)
    lights = [sun(), Light.point((0, 0, 0.05)), Light.spot((0, -0.2, 0.05), (0, 1, 0), 0.01)]
    for settings in (Settings(**FAST), Settings(coverage_aa=False, opaque=True, **FAST),
                     Settings(force_tier="3.3", **FAST), Settings(pcf_radius=0, **FAST)):
        frame = render_frame(hair, view, lights, settings, ctx=gpu)
        assert_finite(frame)
        assert frame.coverage.max() > 0.0


def test_a_moved_light_redraws_only_its_own_depth_map(gpu):
    hair = sphere_hair(strands=600, seed=21, transparency=0.2)
    view = framed(hair)
    still = Light.sun((0.3, 0.6, -1.0), (1.0, 0.97, 0.92), 1.5)
    moving = Light.sun((-0.5, 0.2, -1.0), (0.6, 0.7, 1.0), 1.0)
    moved = Light.sun((-0.2, 0.7, -0.6), (0.6, 0.7, 1.0), 1.0)
    renderer = Renderer(gpu)
    try:
        obj = HairObject("hair", hair, version=1)
        first = renderer.render([obj], view, [still, moving], Settings(**FAST))
        assert first.report["shadow_map"]["rebuilt"] == [0, 1]
        again = renderer.render([obj], view, [still, moving], Settings(**FAST))
        assert not passes(again)["light_depth_maps"]["ran"]
        assert again.report["shadow_map"]["reused"] == [0, 1] and again.report["shadow_map"]["rebuilt"] == []
        after = renderer.render([obj], view, [still, moved], Settings(**FAST), read=("color", "shadow"))
        assert after.report["shadow_map"]["rebuilt"] == [1] and after.report["shadow_map"]["reused"] == [0]
        fresh = render_frame(hair, view, [still, moved], Settings(**FAST), ctx=gpu)
        np.testing.assert_array_equal(after.color, fresh.color)
        np.testing.assert_array_equal(after.aovs["shadow"], fresh.aovs["shadow"])
        grown = renderer.render([HairObject("hair", hair, version=2)], view, [still, moved], Settings(**FAST))
        assert grown.report["shadow_map"]["rebuilt"] == [0, 1]
        forced = renderer.render([HairObject("hair", hair, version=2)], view, [still, moved],
                                 Settings(keep_outputs=False, **FAST), read=("color",))
        assert passes(forced)["light_depth_maps"]["ran"] and forced.report["shadow_map"]["rebuilt"] == [0, 1]
        np.testing.assert_array_equal(forced.color, fresh.color)
    finally:
        renderer.release()
