"""Automatic level of detail: choice, hysteresis, dither, override, mixed frames."""
import json

import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from types import SimpleNamespace

from hair_preview.addon.render import HairObject, Renderer, Settings, View, render_frame
from hair_preview.addon.gpu.gl_context import as_gpu_context
from hair_preview.addon.render.lod import choose_lod, projected_size_px
from hair_preview.addon.render.passes import LodCompositePass
from hair_preview.addon.render.targets import ColorDepthTarget, FrameTargets, Readback
from hair_preview.addon.jobs import render_job
from hair_preview.addon.metrics import block_tone_error
from hair_preview.addon.formats import hair_format
from helpers import run_cli


W, H = 160, 90


def _view(distance):
    return View.look_at((0.0, -distance, -0.05), (0.0, 0.0, -0.05), fov_y_deg=30, width=W, height=H)


@pytest.fixture(scope="module")
def groom():
    return scalp_groom(3000, 12, "wavy", seed=5)


def test_projected_size_shrinks_with_distance(groom):
    sizes = [projected_size_px(groom, _view(d)) for d in (0.6, 1.2, 2.4, 4.8)]
    assert all(a > b for a, b in zip(sizes, sizes[1:]))
    assert sizes[2] / sizes[3] == pytest.approx(2.0, rel=0.05)
    assert projected_size_px(groom, _view(0.01)) == float("inf"), "camera inside the hair's sphere"


def test_thresholds_band_and_hysteresis():
    s = Settings(lod="auto", lod_raster_px=400, lod_volume_px=200, lod_hysteresis=0.1)
    assert choose_lod("h", 500, s, None, None).lod == "raster"
    assert choose_lod("h", 100, s, None, None).lod == "volume"
    band = choose_lod("h", 300, s, None, None)
    assert band.lod == "blend" and band.raster_weight == pytest.approx(0.5)
    assert choose_lod("h", 380, s, "raster", None).lod == "raster", "hysteresis keeps raster"
    assert choose_lod("h", 215, s, "volume", None).lod == "volume", "hysteresis keeps volume"
    assert choose_lod("h", 500, s, None, "volume").lod == "volume"
    assert choose_lod("h", 10, Settings(lod="raster"), None, None).lod == "raster"


def test_no_flicker_when_the_size_wobbles_around_a_threshold():
    s = Settings(lod="auto", lod_raster_px=400, lod_volume_px=200, lod_hysteresis=0.1)
    previous, levels = "raster", []
    for size in 400 * (1 + 0.03 * np.sin(np.arange(40))):
        choice = choose_lod("h", size, s, previous, None)
        previous = choice.lod if choice.lod != "blend" else previous
        levels.append(choice.lod)
    assert set(levels) == {"raster"}


def bayer_raster_pixels(width, height, weight):
    """The pixels (row 0 = top) whose 4x4 Bayer threshold is below the raster weight, counted
    from the bottom row as gl_FragCoord is (lod/bayer_dither.glsl)."""
    bayer = np.array([[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]], np.float32)
    threshold = (bayer + 0.5) / 16.0
    rows_up = np.arange(height)[::-1] % 4
    return threshold[rows_up[:, None], (np.arange(width) % 4)[None, :]] < weight


def test_band_blend_splits_the_pixels_by_the_dither(groom):
    """A band object's strands draw only in the Bayer pixels its raster weight gives, its
    volume only in the others: each pixel equals the strands-only or the volume-only frame,
    exactly, and the strands' share of pixels is the weight (the thinned tier off: its strands
    are the forced raster's, all of them)."""
    view = _view(1.0)
    size = projected_size_px(groom, view)
    lights = render_job.default_lights(view)
    band = Settings(lod="auto", lod_raster_px=size * 1.6, lod_volume_px=size * 0.6, volume_resolution=32,
                    lod_strands_per_px=0.0)
    frame = render_frame(groom, view, lights, band)
    weight = frame.report["objects"][0]["raster_weight"]
    assert frame.report["objects"][0]["lod"] == "blend" and 0.3 < weight < 0.5
    raster = render_frame(groom, view, lights, band.replace(lod="raster"))
    volume = render_frame(groom, view, lights, band.replace(lod="volume"))
    mask = bayer_raster_pixels(W, H, weight)
    assert abs(mask.mean() - weight) < 0.06
    assert np.array_equal(frame.color[mask], raster.color[mask])
    assert np.array_equal(frame.color[~mask], volume.color[~mask])
    assert np.array_equal(frame.depth[mask], raster.depth[mask])
    again = render_frame(groom, view, lights, band)
    assert np.array_equal(again.color, frame.color)            # stable from frame to frame


def depth_sorted_over(layers):
    """The reference: per pixel, layers sorted by depth (stable), "over" nearest first; depth
    of the nearest layer with alpha, else the farthest."""
    colors = np.stack([c for c, _ in layers])
    depths = np.stack([d for _, d in layers])
    order = np.argsort(depths, axis=0, kind="stable")
    out = np.zeros(colors.shape[1:], np.float32)
    for layer in np.take_along_axis(colors, order[..., None], axis=0):
        out += layer * (1.0 - out[..., 3:4])
    with_alpha = np.where(colors[..., 3] > 0, depths, np.inf).min(axis=0)
    return out, np.where(np.isfinite(with_alpha), with_alpha, depths.max(axis=0))


def test_gpu_composite_equals_the_depth_sorted_over():
    """The LoD composite pass on random strand and volume layers that overlap in places gives
    the per-pixel depth-sorted over, to float rounding."""
    gpu = as_gpu_context(None)
    gpu.make_current()
    rng = np.random.default_rng(3)
    h, w = 24, 40
    layers = []
    for _ in range(2):
        color = rng.uniform(0, 1, (h, w, 4)).astype(np.float32)
        color[..., :3] *= color[..., 3:4]
        color[rng.uniform(size=(h, w)) < 0.5] = 0.0
        depth = rng.uniform(1, 5, (h, w)).astype(np.float32)
        depth[color[..., 3] == 0] = 1e10
        layers.append((color, depth))
    raster, volume, target = FrameTargets(gpu, w, h), ColorDepthTarget(gpu, w, h), ColorDepthTarget(gpu, w, h)
    (rc, rd), (vc, vd) = layers
    aux = np.zeros((h, w, 4), np.float32)
    aux[..., 0], aux[..., 3] = rd, (rc[..., 3] > 0)
    for tex, data in ((raster.color, rc), (raster.aux, aux), (volume.color, vc), (volume.depth, vd)):
        tex.write(np.ascontiguousarray(data[::-1]).tobytes())
    plan = SimpleNamespace(raster=[1], volume=[1], settings=Settings(), view=_view(1.0))
    frame = SimpleNamespace(plan=plan, target=target, target_viewport=(0, 0, w, h), raster_layer=raster,
                            volume_layer=volume, volume_rect=None, composite_rect=(0, 0, w, h), mesh_layer=None)
    composite = LodCompositePass(gpu, gpu.tier)
    composite.run(frame)
    images = target.read(("color", "depth"), 1e10, Readback())
    color, depth = depth_sorted_over(layers)
    drawn = sum((c[..., 3] > 0).astype(int) for c, _ in layers)
    assert (drawn == 2).any() and (drawn == 1).any() and (drawn == 0).any()
    assert np.abs(images["color"] - color).max() < 1e-6
    assert np.array_equal(images["depth"], depth)
    for res in (composite, raster, volume, target):
        res.release()


def test_volume_matches_raster_far_away_within_the_stated_bound(groom):
    """At ~30 px on screen the far LoD may differ from the strands by at most 0.01 mean
    absolute error per RGBA channel (measured ~0.002)."""
    view = _view(8.0)
    lights = render_job.default_lights(view)
    raster = render_frame(groom, view, lights, Settings(lod="raster"))
    volume = render_frame(groom, view, lights, Settings(lod="volume", volume_resolution=64))
    assert projected_size_px(groom, view) < 40
    error = np.abs(raster.color - volume.color).mean()
    assert error < 0.01, error
    assert raster.color[..., 3].sum() > 0 and volume.color[..., 3].sum() > 0


@pytest.mark.parametrize("distance", [3.0, 6.0])
def test_volume_tone_matches_the_strands_with_shadows(groom, distance):
    """Far away (~90 and ~45 px) the LoD switch must not change the hair's tone: the sRGB
    means of 4x4 blocks differ by under 0.085 on average (measured 0.072 and 0.071; the
    volume's old optical-depth shadows gave 0.091 and 0.105), with the default sun and
    deep shadows on."""
    w, h = 320, 180
    view = View.look_at((0.0, -distance, -0.05), (0.0, 0.0, -0.05), fov_y_deg=30, width=w, height=h)
    lights = render_job.default_lights(view)
    raster = render_frame(groom, view, lights, Settings(lod="raster"))
    volume = render_frame(groom, view, lights, Settings(lod="volume"))
    assert Settings().shadows
    error = block_tone_error(raster.color, volume.color)
    assert 0.0 < error < 0.085, error


def test_volume_shadows_follow_the_strand_spacing(groom):
    """The volume's shadows are the raster path's deep shadow model: fewer strands per metre
    toward the light (a wider spacing) lets more light through, and with no strand in the
    way (spacing and epsilon beyond the hair's size) the frame is the unshadowed one."""
    view = _view(3.0)
    lights = render_job.default_lights(view)

    def brightness(**kw):
        frame = render_frame(groom, view, lights, Settings(lod="volume", **kw))
        return frame.color, float(frame.color[..., :3].sum())
    unshadowed, free = brightness(shadows=False)
    no_strands, clear = brightness(strand_spacing=1e3, shadow_epsilon=1e3)
    assert np.abs(no_strands - unshadowed).max() < 1e-4    # strands in the way ~1e-5
    levels = [brightness(strand_spacing=spacing)[1] for spacing in (5e-4, 2e-3, 8e-3)]
    assert levels[0] < levels[1] < levels[2] < free


def test_mixed_frame_reports_each_object(groom):
    renderer = Renderer()
    near = groom.select(np.arange(0, 3000, 2))
    far = groom.transformed(np.array([[1, 0, 0, 0], [0, 1, 0, 30.0], [0, 0, 1, 0], [0, 0, 0, 1]]))
    view = _view(0.7)
    lights = render_job.default_lights(view)
    settings = Settings(lod="auto", lod_raster_px=120, lod_volume_px=60, volume_resolution=32)
    hair = [HairObject("near", near, 1), HairObject("far", far, 1)]
    frame = renderer.render(hair, view, lights, settings, read=("color", "depth", "coverage", "shadow"))
    objects = {o["name"]: o for o in frame.report["objects"]}
    assert objects["near"]["lod"] == "raster" and objects["far"]["lod"] == "volume"
    assert objects["far"]["gpu_state"] == "built" and objects["far"]["grid"] == 32
    passes = frame.report["passes"]
    assert any(p["name"] == "voxelize" and p.get("object") == "far" and p["ran"] for p in passes)
    assert any(p["name"] == "lod_composite" and p["ran"] for p in passes)
    for image in (frame.color, frame.depth, frame.coverage, *frame.aovs.values()):
        assert np.isfinite(image).all()
    again = renderer.render(hair, view, lights, settings, read=("color",))
    voxelize_pass = next(p for p in again.report["passes"] if p["name"] == "voxelize")
    assert voxelize_pass["ran"] is False and "did not change" in voxelize_pass["reason"]
    shadow_pass = next(p for p in again.report["passes"] if p["name"] == "light_depth_maps")
    assert shadow_pass["ran"] is False and "hold" in shadow_pass["reason"]
    assert {o["gpu_state"] for o in again.report["objects"]} == {"reused"}
    assert again.report["uploaded_bytes"] == 0
    assert np.array_equal(again.color, frame.color)        # the kept grid draws the same image
    far.points = far.points + np.float32(1e-3)               # the hair moved: rebuilt
    hair[1] = HairObject("far", far, 1, 1)
    moved = renderer.render(hair, view, lights, settings, read=("color",))
    assert next(p for p in moved.report["passes"] if p["name"] == "voxelize")["ran"] is True
    assert {o["name"]: o["gpu_state"] for o in moved.report["objects"]}["far"] == "positions updated"
    far.meta["lod"] = "raster"
    frame = renderer.render(hair, view, (), settings, read=("color",))
    assert {o["name"]: o["lod"] for o in frame.report["objects"]}["far"] == "raster"
    assert [p for p in frame.report["passes"] if p["name"] == "voxelize"][0]["ran"] is False
    renderer.release()


def test_band_blend_mixes_both_paths(groom):
    view = _view(1.0)
    size = projected_size_px(groom, view)
    settings = Settings(lod="auto", lod_raster_px=size * 1.5, lod_volume_px=size * 0.5, volume_resolution=32)
    frame = render_frame(groom, view, (), settings)
    obj = frame.report["objects"][0]
    assert obj["lod"] == "blend" and obj["raster_weight"] == pytest.approx(0.5, abs=0.01)
    names = [p["name"] for p in frame.report["passes"] if p["ran"]]
    assert "volume_raymarch" in names and "fragment_list_resolve" in names
    assert np.isfinite(frame.color).all()


def test_cli_lod_volume_and_voxelize(tmp_path, groom):
    hair = tmp_path / "g.hair"
    hair_format.write(str(hair), groom)
    exr, rep = tmp_path / "f.exr", tmp_path / "r.json"
    res = run_cli("render", hair, "--out", exr, "--report", rep, "--width", 64, "--height", 36, "--lod", "volume")
    assert res.returncode == 0, res.stderr
    report = json.loads(rep.read_text())
    assert report["objects"][0]["lod"] == "volume"
    grid = tmp_path / "grid.npz"
    res = run_cli("voxelize", hair, "--res", 32, "--method", "vertex", "--out", grid)
    assert res.returncode == 0, res.stderr
    data = np.load(grid)
    assert data["density"].shape == (32, 32, 32) and data["density"].dtype == np.uint32
    assert data["tangent"].shape == (32, 32, 32, 3) and data["tangent"].dtype == np.float32
    assert int(data["density"].sum()) == groom.point_count, "vertex binning conserves points"
    assert data["origin"].shape == (3,) and data["voxel_size"].shape == (3,)
    res = run_cli("voxelize", hair, "--res", 9999, "--out", grid)
    assert res.returncode == 2 and "outside 32..512" in res.stderr


def test_volume_grid_follows_screen_size_unless_fixed():
    from hair_preview.addon.render.passes.voxelize import grid_resolution
    auto = Settings()
    assert [grid_resolution(auto, px) for px in (5, 82, 165, 200, 334, 400, 900, float("inf"))] == \
        [64, 64, 64, 128, 128, 256, 256, 256]
    assert grid_resolution(Settings(volume_resolution=96), 5) == 96
    with pytest.raises(ValueError, match="volume_resolution"):
        Settings(volume_resolution=16)


def test_strand_stride_follows_strands_per_voxel_unless_fixed():
    from hair_preview.addon.render.passes.voxelize import strand_stride
    hair = scalp_groom(20000, 4)
    auto = Settings()
    assert [strand_stride(auto, hair, n) for n in (256, 128, 64, 32)] == [1, 1, 2, 9]
    dense = scalp_groom(70000, 2)
    assert strand_stride(auto, dense, 32) == 32                    # capped
    # a grid finer than two pixels a voxel: the screen's 2x2-pixel cells count instead
    assert strand_stride(auto, hair, 64, projected_px=400.0) == 2
    assert strand_stride(auto, hair, 64, projected_px=60.0) == 11
    assert strand_stride(Settings(volume_strand_stride=7), hair, 256) == 7
    with pytest.raises(ValueError, match="volume_strand_stride"):
        Settings(volume_strand_stride=-1)


@pytest.mark.parametrize("lod", ["raster", "volume"])
def test_a_centimetre_scene_looks_like_the_metre_one(groom, lod):
    """TressFX assets are in centimetres: with the lengths of the settings in those units
    (Settings.in_scene_units) the hair 100 times larger renders as the metre hair does --
    strand width, deep shadows and the volume's first-strand march alike."""
    metres = groom.transformed(np.eye(4))
    metres.thickness = None
    centimetres = metres.transformed(np.diag([100.0, 100.0, 100.0, 1.0]))
    frames = []
    for hair, units in ((metres, 1.0), (centimetres, 100.0)):
        view = render_job.auto_view(hair, W, H)
        settings = Settings(lod=lod, volume_resolution=64).in_scene_units(units)
        frames.append(render_frame(hair, view, render_job.default_lights(view), settings).color)
    assert frames[0][..., 3].sum() > 0
    assert block_tone_error(frames[0], frames[1]) < 0.01
    assert abs(frames[0][..., 3].mean() - frames[1][..., 3].mean()) < 0.01 * frames[0][..., 3].mean()
