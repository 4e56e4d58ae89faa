"""ShortCut transparency (passes/shortcut.py) against the per-pixel linked lists: the frame
graph's choice and report, fixed memory, the image where few strands overlap (the lists' up to
rounding) and on dense hair (close), the GL 3.3 fallback, the settings, the Blender mapping and
the CLI flag. Headless EGL (llvmpipe is fine)."""
from __future__ import annotations

import json

import moderngl
import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.gpu import gl_state
from hair_preview.addon.render import HairObject, HostTarget, ObjectLook, Renderer, Settings, View
from hair_preview.addon.render.passes.shortcut import shortcut_bytes
from hair_preview.addon.render.renderer import READABLE
from hair_preview.addon.render.settings import SettingsError
from hair_preview.addon.strands import StrandSet, concatenate
from helpers import run_cli
from test_render_frame import FAST, assert_finite, framed, passes, sphere_hair, straight_strands, sun

SHORTCUT_PASSES = ("shortcut_nearest_depths", "shortcut_shaded_accumulation", "shortcut_resolve")
LIST_PASSES = ("strand_fragment_lists", "fragment_list_resolve")
SHORTCUT = dict(oit_technique="shortcut", **FAST)


@pytest.fixture(scope="module")
def renderer(gpu):
    r = Renderer(gpu)
    yield r
    r.release()


def draw(renderer, hair, view, settings, lights=None):
    return renderer.render(hair, view, [sun()] if lights is None else lights, settings, read=READABLE)


def crossing_strands(transparency=0.4) -> StrandSet:
    """Two grids of thick straight strands, one 1 cm behind the other: 1 fragment per pixel
    along a strand, 2 where they cross (at most 3 at the joints of a strand's segments)."""
    xs = np.linspace(-0.04, 0.04, 6)
    front = straight_strands([(x, -0.05, 0.0) for x in xs], (0, 1, 0), 0.1, points=4, thickness=2e-3)
    back = straight_strands([(-0.05, y, -0.01) for y in xs], (1, 0, 0), 0.1, points=4, thickness=2e-3)
    both = concatenate([front, back])
    return StrandSet(points=both.points, offsets=both.offsets, thickness=both.thickness,
                     transparency=np.full(both.point_count, transparency, np.float32))


def crossing_view(hair, size=96):
    lo, hi = hair.bbox()
    return View.frame_bbox(lo, hi, size, size, direction=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0))


# ---- the frame graph -------------------------------------------------------------------------

def test_report_names_the_shortcut_passes_and_leaves_the_lists_out(renderer):
    hair = sphere_hair(400, seed=31)
    view = framed(hair, 64)
    f = draw(renderer, hair, view, Settings(**SHORTCUT))
    assert_finite(f)
    p = passes(f)
    assert f.report["mode"] == "shortcut"
    for name in SHORTCUT_PASSES:
        assert p[name]["ran"] and p[name]["reason"], name
    for name in LIST_PASSES:
        assert not p[name]["ran"] and "ShortCut draws the strands" in p[name]["reason"], name
    assert not p["opaque_strands"]["ran"] and "ShortCut" in p["opaque_strands"]["reason"]
    assert "4 nearest" in p["shortcut_nearest_depths"]["reason"]
    assert f.report["shortcut"] == shortcut_bytes(64, 64, 4) and "fragment_lists" not in f.report
    assert f.report["shortcut"]["bytes"] == 64 * 64 * (4 * (4 + 2) + 56)

    f = draw(renderer, hair, view, Settings(**FAST))
    p = passes(f)
    assert f.report["mode"] == "fragment_lists" and "shortcut" not in f.report
    for name in SHORTCUT_PASSES:
        assert not p[name]["ran"] and "fragment lists draw the strands" in p[name]["reason"], name
    assert all(p[name]["ran"] for name in LIST_PASSES)

    f = draw(renderer, hair, view, Settings(oit_technique="opaque", **FAST))
    p = passes(f)
    assert f.report["mode"] == "opaque" and p["opaque_strands"]["ran"]
    assert "Settings.oit_technique is opaque" in p["opaque_strands"]["reason"]
    for name in SHORTCUT_PASSES + LIST_PASSES:
        assert not p[name]["ran"], name
    same = draw(renderer, hair, view, Settings(opaque=True, coverage_aa=False, **FAST))
    np.testing.assert_array_equal(f.color, same.color)


def test_memory_is_fixed_whatever_the_hair(renderer):
    dense = sphere_hair(6000, seed=32, transparency=0.3)
    view = framed(dense, 96)
    sparse = sphere_hair(150, seed=33)
    few, many = (draw(renderer, h, view, Settings(**SHORTCUT)) for h in (sparse, dense))
    assert few.report["shortcut"] == many.report["shortcut"] == shortcut_bytes(96, 96, 4)
    assert many.aovs["fragments"].sum() > 20 * few.aovs["fragments"].sum()
    eight = draw(renderer, dense, view, Settings(**{**SHORTCUT, "shortcut_layers": 8}))
    assert eight.report["shortcut"]["layer_bytes"] == 96 * 96 * (8 + 2) * 4
    for f in (few, many, eight):
        assert_finite(f)


# ---- the image -------------------------------------------------------------------------------

@pytest.mark.parametrize("layers", [1, 4])
def test_few_fragments_per_pixel_give_the_lists_image(renderer, layers):
    """At most K fragments: the near layers are the lists' sorted "over" with the same unorm8
    alphas (the lists round colour to half floats: ~3e-4 here). K = 1 with 2-deep crossings puts
    one fragment in the tail: shaded (one shadow tap) and alone there, it is the exact "over" too
    where the shadows are off (the lists shade their 8 nearest with the PCF kernel)."""
    hair = crossing_strands()
    view = crossing_view(hair)
    settings = Settings(**FAST) if layers > 1 else Settings(shadows=False, **FAST)
    lists = draw(renderer, hair, view, settings)
    fragments = lists.aovs["fragments"]
    assert fragments.max() >= 2 and (fragments == 2).sum() > 50
    shortcut = draw(renderer, hair, view, settings.replace(oit_technique="shortcut", shortcut_layers=layers))
    assert_finite(shortcut)
    diff = np.abs(shortcut.color - lists.color)
    assert diff.max() < 0.01 and diff.mean() < 1e-4, (diff.max(), diff.mean())
    np.testing.assert_array_equal(shortcut.depth, lists.depth)
    np.testing.assert_array_equal(shortcut.aovs["fragments"], fragments)
    np.testing.assert_allclose(shortcut.coverage, lists.coverage, atol=1e-5)
    assert np.abs(shortcut.aovs["shadow"] - lists.aovs["shadow"]).mean() < 2e-3


def stacked_strands(alphas, colors, spacing=2e-3) -> StrandSet:
    """Thick straight strands along x, one behind the other ``spacing`` apart (the first
    nearest, looking down -z), each with its own opacity and colour: every pixel on their line
    holds the whole stack."""
    n = len(alphas)
    strands = straight_strands([(-0.03, 0.0, -i * spacing) for i in range(n)], (1, 0, 0), 0.06, points=3,
                               thickness=6e-3)
    per_point = strands.point_count // n
    return StrandSet(points=strands.points, offsets=strands.offsets, thickness=strands.thickness,
                     transparency=np.repeat(1.0 - np.asarray(alphas, np.float32), per_point),
                     color=np.repeat(np.asarray(colors, np.float32), per_point, axis=0))


def tail_model(depths, alphas, colors, layers) -> np.ndarray:
    """ShortCut's premultiplied RGB of one pixel stack by its formula: the K nearest's exact
    "over", then the tail's mean weighted by alpha times T_tail^s (s from the K-th to the
    farthest depth), less the fragments under the cut, under the near layers' coverage."""
    a = np.round(np.asarray(alphas, np.float64) * 255.0) / 255.0
    c, d = np.asarray(colors, np.float64), np.asarray(depths, np.float64)
    in_front = np.concatenate([[1.0], np.cumprod(1.0 - a)[:-1]])
    near = (c[:layers] * (a[:layers] * in_front[:layers])[:, None]).sum(axis=0)
    near_t, total = np.prod(1.0 - a[:layers]), np.prod(1.0 - a)
    s = (d[layers:] - d[layers - 1]) / (d[-1] - d[layers - 1])
    behind = (total / near_t) ** s
    keep = behind >= max(1.0 / 64.0, 1.0 / 1024.0 / near_t)
    w = (a[layers:] * behind)[keep]
    return near + (c[layers:][keep] * w[:, None]).sum(axis=0) / w.sum() * (near_t - total)


@pytest.mark.parametrize("even", [True, False])
def test_the_tail_weight_on_a_pixel_stack(renderer, even):
    """24 strands one behind the other, lit by the ambient alone (colour = base colour), K = 4:
    the centre pixel is tail_model's to float rounding, and the exact "over" (the lists sorting
    32) to the model's own error: none where the alphas are even and evenly spaced (the tail's
    estimate is then the exact transmittance in front), and it beats the alpha-weighted mean
    TressFX's fill pass keeps where they are not."""
    n, k = 24, 4
    rng = np.random.default_rng(7)
    alphas = np.full(n, 0.2) if even else rng.uniform(0.05, 0.5, n)
    colors = np.stack([np.linspace(1.0, 0.1, n), np.full(n, 0.3), np.linspace(0.0, 0.9, n)], axis=1)
    hair = stacked_strands(alphas, colors)
    lo, hi = hair.bbox()
    view = View.frame_bbox(lo, hi, 64, 64, direction=(0.0, 0.0, -1.0), up=(0.0, 1.0, 0.0))
    settings = Settings(shadows=False, coverage_aa=False, ambient=(1.0, 1.0, 1.0), **FAST)
    exact = draw(renderer, hair, view, settings.replace(sorted_fragments=32), lights=[])
    short = draw(renderer, hair, view, settings.replace(oit_technique="shortcut", shortcut_layers=k), lights=[])
    row, col = 32, 32
    assert exact.aovs["fragments"][row, col] == n
    centres = np.stack([np.zeros(n), np.zeros(n), -np.arange(n) * 2e-3, np.ones(n)], axis=1)
    depths = -(np.asarray(view.view_matrix, np.float64) @ centres.T)[2]
    model = tail_model(depths, alphas, colors, k)
    pixel, truth = short.color[row, col, :3].astype(np.float64), exact.color[row, col, :3].astype(np.float64)
    np.testing.assert_allclose(pixel, model, atol=3e-3)
    np.testing.assert_allclose(short.color[row, col, 3], exact.color[row, col, 3], atol=1e-5)
    a = np.round(alphas * 255.0) / 255.0
    plain = (colors[k:] * a[k:, None]).sum(axis=0) / a[k:].sum() * (np.prod(1 - a[:k]) - np.prod(1 - a))
    plain += (colors[:k] * (a[:k] * np.concatenate([[1.0], np.cumprod(1 - a[:k])[:-1]]))[:, None]).sum(axis=0)
    if even:
        np.testing.assert_allclose(pixel, truth, atol=4e-3)
    assert np.abs(pixel - truth).max() < 0.5 * np.abs(plain - truth).max(), (pixel, truth, plain)


def test_dense_low_alpha_hair_is_as_near_the_reference_as_the_lists(renderer):
    """Dense, low-alpha hair (6000 strands at 0.85 transparency on 64 x 64 pixels, hundreds of
    fragments a pixel), both against the lists sorting 32 (the exact order of the nearest 32) by
    mean FLIP (the report's metric on the hair's crop): ShortCut's shaded, depth-weighted tail is
    nearer than the lists' 8 sorted and the rest in list order (measured, llvmpipe: lists
    0.0057; K = 1, 4, 8: 0.0023, 0.0020, 0.0017); the coverage is the lists' (the same product
    of 1 - alpha)."""
    from hair_preview.addon.jobs.quality_report import hair_crop
    from hair_preview.addon.metrics import image_error
    base = scalp_groom(6000, 12)
    hair = StrandSet(points=base.points, offsets=base.offsets, thickness=base.thickness,
                     transparency=np.full(base.point_count, 0.85, np.float32))
    view = framed(hair, 64)
    lists = draw(renderer, hair, view, Settings(**FAST))
    sorted_32 = draw(renderer, hair, view, Settings(sorted_fragments=32, **FAST))
    assert lists.aovs["fragments"].max() > 50

    def flip(frame):
        crop = hair_crop(sorted_32.color, frame.color)
        return image_error(sorted_32.color[crop], frame.color[crop])[0].mean_flip
    errors = {"lists": flip(lists)}
    for k in (1, 4, 8):
        f = draw(renderer, hair, view, Settings(**{**SHORTCUT, "shortcut_layers": k}))
        assert_finite(f)
        errors[k] = flip(f)
        np.testing.assert_allclose(f.coverage, lists.coverage, atol=2e-4)
    assert errors[4] < errors["lists"] and errors[8] <= errors[1], errors


def test_lod_band_and_ambient_occlusion_variants(renderer):
    """The dithered band (HP_LOD_DITHER) and AO (HP_AO) draw as in the lists: same pixels, AO AOV
    of the nearest fragment (the lists sample it again at the depth; ShortCut keeps the shaded
    one)."""
    hair = sphere_hair(800, seed=34, transparency=0.2)
    view = framed(hair, 64)
    band = ObjectLook(lod_raster_px=200.0, lod_volume_px=10.0)
    obj = HairObject("band", hair, version=1, look=band)
    settings = Settings(lod="auto", ambient_occlusion=True, ao_resolution=32, ao_strength=4.0, volume_resolution=32,
                        **FAST)
    lists = draw(renderer, obj, view, settings)
    shortcut = draw(renderer, obj, view, settings.replace(oit_technique="shortcut"))
    assert shortcut.report["objects"][0]["lod"] == "blend"
    assert passes(shortcut)["shortcut_resolve"]["ran"] and passes(shortcut)["volume_raymarch"]["ran"]
    assert all(np.isfinite(image).all() for image in (shortcut.color, shortcut.depth, *shortcut.aovs.values()))
    assert np.abs(shortcut.color - lists.color).mean() < 0.003
    np.testing.assert_array_equal(shortcut.aovs["fragments"] > 0, lists.aovs["fragments"] > 0)
    hair_px = lists.aovs["fragments"] > 0
    ao_s, ao_l = shortcut.aovs["ao"], lists.aovs["ao"]
    assert ao_s.min() < 0.95 and np.abs(ao_s - ao_l)[hair_px].mean() < 0.01


def test_gl_33_falls_back_to_opaque_with_a_note(renderer):
    hair = sphere_hair(300, seed=35, transparency=0.3)
    f = draw(renderer, hair, framed(hair, 48), Settings(force_tier="3.3", **SHORTCUT))
    assert_finite(f)
    p = passes(f)
    assert f.report["mode"] == "opaque" and p["opaque_strands"]["ran"]
    assert any("tier 3.3" in n and "ShortCut" in n for n in f.report["notes"]), f.report["notes"]
    for name in SHORTCUT_PASSES:
        assert not p[name]["ran"] and "tier 3.3" in p[name]["reason"], name


def test_a_shortcut_frame_leaves_the_host_gl_state(gpu, attached):
    hair = sphere_hair(200, seed=36)
    view = framed(hair, 40)
    tex = attached.texture((40, 40), 4, dtype="f4")
    rb = attached.depth_renderbuffer((40, 40))
    fbo = attached.framebuffer(color_attachments=[tex], depth_attachment=rb)
    fbo.clear(0.1, 0.2, 0.3, 1.0, depth=1.0)
    renderer = Renderer(attached)
    fbo.use()
    attached.enable(moderngl.BLEND | moderngl.DEPTH_TEST)
    attached.blend_func = moderngl.SRC_ALPHA, moderngl.ONE
    tex.bind_to_image(1, read=True, write=False)
    before = gl_state.capture()
    renderer.render(hair, view, [sun()], Settings(**SHORTCUT), target=HostTarget(fbo, (0, 0, 40, 40)))
    after = gl_state.capture()
    assert not gl_state.differences(before, after), gl_state.differences(before, after)
    renderer.release()
    for res in (fbo, tex, rb):
        res.release()


# ---- settings, Blender, CLI ------------------------------------------------------------------

def test_settings_are_checked():
    assert Settings().oit_technique == "lists" and Settings().shortcut_layers == 4
    with pytest.raises(SettingsError, match="Settings.oit_technique must be lists, shortcut or opaque"):
        Settings(oit_technique="weighted")
    for k in (0, 9):
        with pytest.raises(SettingsError, match="Settings.shortcut_layers must be 1..8"):
            Settings(shortcut_layers=k)


@pytest.mark.usefixtures("addon")
def test_the_scene_technique_maps_to_settings(empty_scene):
    from hair_preview.addon.blender import hair_io, properties, settings_map
    hair = hair_io.add_curves_object(sphere_hair(200, seed=37), "Hair")
    preview = empty_scene.hair_preview
    assert settings_map.frame_settings(empty_scene).oit_technique == "lists"
    items = {i.identifier: i for i in properties.HairPreviewSceneSettings.bl_rna.properties["oit_technique"].enum_items}
    assert set(items) == {"LISTS", "SHORTCUT"} and all(len(i.description) > 30 for i in items.values())
    preview.oit_technique, preview.shortcut_layers = "SHORTCUT", 6
    s = settings_map.frame_settings(empty_scene)
    assert (s.oit_technique, s.shortcut_layers) == ("shortcut", 6)
    hair.hair_preview.blend_mode = "OPAQUE"
    s = settings_map.frame_settings(empty_scene)
    assert (s.oit_technique, s.opaque, s.coverage_aa) == ("shortcut", True, False), "Opaque objects stay opaque"


def test_cli_render_takes_the_technique(tmp_path):
    from hair_preview.addon.groom import scalp_groom as groom
    from hair_preview.addon.formats import hair_format
    path = tmp_path / "g.hair"
    hair_format.write(str(path), groom(300, 6), extended=True)
    report = tmp_path / "r.json"
    res = run_cli("render", path, "--out", tmp_path / "f.exr", "--report", report, "--width", 48, "--height", 32,
                  "--transparency", "shortcut")
    assert res.returncode == 0, res.stderr
    r = json.loads(report.read_text())
    assert r["mode"] == "shortcut" and r["shortcut"]["layers"] == 4
    assert {p["name"] for p in r["passes"] if p["ran"]} >= set(SHORTCUT_PASSES)
    # the new flag name, and the old one's wrong value named with the registered choices
    res = run_cli("render", path, "--out", tmp_path / "g.exr", "--report", report, "--width", 48, "--height", 32,
                  "--oit-technique", "opaque")
    assert res.returncode == 0, res.stderr
    assert json.loads(report.read_text())["mode"] == "opaque"
    res = run_cli("render", path, "--out", tmp_path / "h.exr", "--transparency", "weighted")
    assert res.returncode != 0 and "'lists', 'shortcut', 'opaque'" in res.stderr
