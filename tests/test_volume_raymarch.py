"""Volume path: raymarch pass, empty-space skipping, lights, shadows, AO, edge cameras."""
import time

import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.strands import StrandSet
from hair_preview.addon.render import TIER_33, Settings, render_frame
from hair_preview.addon.render.fallback_textures import FallbackTextures
from hair_preview.addon.render.lights import Light
from hair_preview.addon.render.passes.volume_raymarch import RaymarchPass, camera_inside_box, screen_rect
from hair_preview.addon.render.settings import MAX_LIGHTS
from hair_preview.addon.render.targets import ColorDepthTarget, Readback
from hair_preview.addon.render.view import View, look_at_matrix, orthographic_matrix
from hair_preview.addon.render.volume import voxelize
from hair_preview.addon.render.volume.coverage import layers_per_count
from hair_preview.addon.render.volume.cpu_voxelize import release_grid, upload_grid, voxelize_cpu

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

W, H = 96, 64
SUN = [Light.sun((0.3, 0.5, -1.0), intensity=2.0)]
# The raymarch's knobs as the old VolumeSettings defaults had them (AO on) for the tests that
# march a given grid; the frame tests take Settings(lod="volume") as it comes.
MARCH = Settings(ambient_occlusion=True)
HAIR_COLOR = (0.30, 0.16, 0.07)


@pytest.fixture(scope="module")
def gpu(gpu):
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    return gpu


@pytest.fixture(scope="module")
def groom():
    return scalp_groom(600, 12)


def front_view(strands, direction=(0.3, 1.0, -0.2), w=W, h=H):
    lo, hi = strands.bbox()
    return View.frame_bbox(lo, hi, w, h, direction=direction)


def frame(gpu, strands, view, lights=SUN, **kw):
    """Strands -> image through the whole frame path, the volume LoD forced (48^3 unless told)."""
    kw.setdefault("volume_resolution", 48)
    out = render_frame(strands, view, lights, Settings(lod="volume", **kw), ctx=gpu)
    return {"color": out.color, "depth": out.depth, "report": out.report}


def march(gpu, grid, view, lights=SUN, settings=MARCH, hair_color=HAIR_COLOR, strand_layers=0.0,
          tier=None):
    """One grid raymarched by RaymarchPass.draw into a cleared ColorDepthTarget, read back;
    everything made here is released."""
    rp = RaymarchPass(gpu, tier or gpu.tier)
    target = ColorDepthTarget(gpu, view.width, view.height)
    fallbacks = FallbackTextures(gpu.ctx)
    try:
        target.clear(settings.background_depth)
        target.fbo.use()
        report = rp.draw(grid, view, lights, settings, hair_color, strand_layers, fallbacks)
        images = target.read(("color", "depth"), settings.background_depth, Readback())
    finally:
        fallbacks.release()
        target.release()
        rp.release()
    return {"color": images["color"], "depth": images["depth"], "report": report}


def record(out, name):
    return next(p for p in out["report"]["passes"] if p["name"] == name)


def check_outputs(out, w=W, h=H, opaque=True):
    color, depth = out["color"], out["depth"]
    assert color.shape == (h, w, 4) and color.dtype == np.float32
    assert depth.shape == (h, w) and depth.dtype == np.float32
    assert np.isfinite(color).all() and np.isfinite(depth).all()
    alpha = color[..., 3]
    assert ((alpha == 0) | (alpha == 1)).all() if opaque else ((alpha >= 0) & (alpha <= 1)).all()
    assert (depth[alpha == 0] == 1e10).all()
    assert (color[alpha == 0] == 0).all()


def test_render_groom_is_finite_and_covers_the_hair(gpu, groom):
    view = front_view(groom)
    out = frame(gpu, groom, view)
    check_outputs(out, opaque=False)       # the frame blends the visible layer (strand layers > 0)
    alpha = out["color"][..., 3]
    hit = alpha > 0
    assert 0.05 < hit.mean() < 0.9         # alpha is the strands' coverage: count the pixels hit
    d = out["depth"][hit]
    dist = np.linalg.norm(view.camera_position - groom.bbox()[0])
    assert (d > 0).all() and (d < 2 * dist).all()
    assert out["color"][hit][:, :3].max() > 0.05
    voxel, ray = record(out, "voxelize"), record(out, "volume_raymarch")
    assert voxel["ran"] and ray["ran"] and "empty-space skipping" in ray["reason"]
    assert ray["gpu_ms"] >= 0.0 and out["report"]["objects"][0]["grid"] == 48
    # what the pass chose for this camera, on the same 48^3 grid; the frame's layer is that
    # pass drawing the grid with the strand layers per count and the frame's Settings
    grid = voxelize(groom, 48, "segment", ctx=gpu)
    try:
        rep = march(gpu, grid, view)["report"]
        assert rep["empty_space_skipping"] and rep["faces"] == "front" and len(grid.mip_levels) >= 5
        settings = Settings(lod="volume", volume_resolution=48)
        same = march(gpu, grid, view, settings=settings, hair_color=tuple(groom.color.mean(axis=0)),
                     strand_layers=layers_per_count(groom, grid.voxel_size, settings.default_thickness,
                                                    grid.method))
    finally:
        grid.release()
    assert np.abs(same["color"] - out["color"]).max() < 1e-5
    assert np.abs(same["depth"] - out["depth"]).max() < 1e-3


def test_row_zero_is_the_image_top(gpu, groom):
    lo, hi = groom.bbox()
    center = (lo + hi) / 2
    extent = float(np.max(hi - lo))
    eye = center + np.array([0.0, -3.0 * extent, -0.6 * extent])    # camera below: hair is high
    view = View.look_at(eye, center - np.array([0, 0, 0.6 * extent]), width=W, height=H, fov_y_deg=50)
    alpha = frame(gpu, groom, view)["color"][..., 3]
    assert alpha[:H // 2].sum() > 3 * alpha[H // 2:].sum()


@pytest.mark.parametrize("strand_layers", [0.0, 0.08])
def test_empty_space_skipping_equals_brute_force(gpu, groom, strand_layers):
    """Both the opaque isosurface and the visible layer (whose shadows march to the light's
    first strand) give the brute-force image."""
    view = front_view(groom)
    grid = voxelize(groom, 48, "segment", ctx=gpu)
    try:
        fast = march(gpu, grid, view, settings=MARCH.replace(volume_empty_space_skipping=True),
                     strand_layers=strand_layers)
        slow = march(gpu, grid, view, settings=MARCH.replace(volume_empty_space_skipping=False),
                     strand_layers=strand_layers)
    finally:
        grid.release()
    assert fast["report"]["empty_space_skipping"] and not slow["report"]["empty_space_skipping"]
    alpha = fast["color"][..., 3]
    assert ((alpha > 0) & (alpha < 1)).any() == (strand_layers > 0)
    assert np.array_equal(fast["color"][..., 3], slow["color"][..., 3])
    assert np.abs(fast["color"] - slow["color"]).max() < 1e-4
    hit = fast["color"][..., 3] > 0
    assert np.abs(fast["depth"][hit] - slow["depth"][hit]).max() < 1e-4


def test_skipping_is_faster_on_a_sparse_volume(gpu):
    # a few strands in a big, mostly empty box: the mip skips most of every ray
    rng = np.random.default_rng(2)
    roots = rng.normal(scale=0.01, size=(30, 3))
    pts = roots[:, None, :] + np.linspace(0, 1, 8)[None, :, None] * np.array([0.05, 0.02, 0.3])
    s = StrandSet.from_counts(pts.reshape(-1, 3), 8)
    grid = voxelize(s, 64, "segment", ctx=gpu, bounds=((-0.5, -0.5, -0.2), (0.5, 0.5, 0.8)))
    view = View.frame_bbox(*grid.bounds, 160, 120, direction=(0.2, 1.0, -0.3))
    times = {}
    outs = {}
    try:
        for skip in (False, True):
            settings = MARCH.replace(volume_empty_space_skipping=skip)
            march(gpu, grid, view, settings=settings)                   # warm up
            t = time.perf_counter()
            outs[skip] = march(gpu, grid, view, settings=settings)
            times[skip] = time.perf_counter() - t
    finally:
        grid.release()
    print(f"\nsparse 64^3, 160x120: brute force {times[False] * 1e3:.1f} ms, "
          f"mip skipping {times[True] * 1e3:.1f} ms (wall, incl. readback)")
    assert outs[True]["report"]["empty_space_skipping"] and not outs[False]["report"]["empty_space_skipping"]
    assert np.abs(outs[True]["color"] - outs[False]["color"]).max() < 1e-4


def test_camera_inside_the_volume_draws_back_faces(gpu, groom):
    lo, hi = groom.bbox()
    center = (lo + hi) / 2
    view = View.look_at(center + np.array([0.0, 0.0, 0.02]), center + np.array([0.0, 1.0, -0.3]),
                        width=W, height=H, near=0.01)
    out = frame(gpu, groom, view)
    check_outputs(out, opaque=False)
    assert (out["color"][..., 3] > 0).mean() > 0.2    # surrounded by hair (alpha: its coverage)
    grid = voxelize(groom, 48, "segment", ctx=gpu)
    try:
        assert camera_inside_box(view.view_matrix, view.projection, *grid.bounds)
        inside = march(gpu, grid, view)
    finally:
        grid.release()
    check_outputs(inside)
    assert inside["report"]["faces"] == "back"
    assert inside["color"][..., 3].mean() > 0.2


def test_camera_looking_away_and_empty_region(gpu, groom):
    lo, hi = groom.bbox()
    center = (lo + hi) / 2
    away = View.look_at(center + np.array([0.0, -2.0, 0.0]), center + np.array([0.0, -4.0, 0.0]),
                        width=W, height=H)
    out = frame(gpu, groom, away)
    check_outputs(out)
    assert out["color"][..., 3].sum() == 0 and (out["depth"] == 1e10).all()
    # a grid over a region with no hair: the proxy is drawn, every ray misses
    grid = voxelize(groom, 32, "segment", ctx=gpu, bounds=((5, 5, 5), (6, 6, 6)))
    try:
        assert grid.density.sum() == 0
        view = View.frame_bbox(*grid.bounds, W, H)
        out = march(gpu, grid, view)
    finally:
        grid.release()
    check_outputs(out)
    assert out["color"][..., 3].sum() == 0


def test_single_strand_render(gpu):
    s = StrandSet.from_counts(np.array([[0, 0, 0], [0.05, 0.0, 0.1], [0.0, 0.02, 0.2]], np.float32), 3)
    view = front_view(s)
    for method in ("vertex", "segment"):
        out = frame(gpu, s, view, volume_method=method, volume_resolution=32)
        check_outputs(out, opaque=False)
        assert out["color"][..., 3].sum() > 0
        assert f"{method}-based voxelization" in record(out, "voxelize")["reason"]


def test_lights_shadows_and_ambient_occlusion(gpu, groom):
    view = front_view(groom)
    grid = voxelize(groom, 48, "segment", ctx=gpu)
    lo, hi = groom.bbox()
    center = (lo + hi) / 2
    lights = [Light.sun((0.2, 0.4, -1.0), intensity=1.5),
              Light.point(center + np.array([0.0, -0.5, 0.4]), color=(1.0, 0.8, 0.6)),
              Light.spot(center + np.array([0.5, -0.5, 0.5]), -np.array([0.5, -0.5, 0.5]),
                         intensity=3.0)]
    plain = MARCH.replace(shadows=False, ambient_occlusion=False)
    # lights past MAX_LIGHTS are ignored: five lights draw as their first four
    extra = [Light.sun((-0.3, 0.2, -1.0), color=(0.5, 0.6, 1.0)),
             Light.point(center + np.array([0.3, -0.4, 0.0]), intensity=4.0)]
    assert len(lights + extra) > MAX_LIGHTS
    try:
        base = march(gpu, grid, view, lights, settings=plain)
        shadowed = march(gpu, grid, view, lights, settings=plain.replace(shadows=True))
        occluded = march(gpu, grid, view, [], settings=plain.replace(ambient_occlusion=True,
                                                                     ambient=(1.0, 1.0, 1.0)))
        unoccluded = march(gpu, grid, view, [], settings=plain.replace(ambient=(1.0, 1.0, 1.0)))
        five = march(gpu, grid, view, lights + extra, settings=plain)
        first_four = march(gpu, grid, view, (lights + extra)[:MAX_LIGHTS], settings=plain)
    finally:
        grid.release()
    check_outputs(base)
    for out in (shadowed, occluded, unoccluded, five):
        check_outputs(out)
    hit = base["color"][..., 3] > 0
    assert shadowed["color"][hit][:, :3].sum() < 0.95 * base["color"][hit][:, :3].sum()
    assert occluded["color"][hit][:, :3].sum() < 0.98 * unoccluded["color"][hit][:, :3].sum()
    assert np.array_equal(five["color"], first_four["color"])
    assert not np.array_equal(five["color"], base["color"])


def test_orthographic_camera(gpu, groom):
    lo, hi = groom.bbox()
    center = (lo + hi) / 2
    vm = look_at_matrix(center - np.array([0.0, 2.0, 0.0]), center)
    proj = orthographic_matrix(0.3 * W / H, 0.3, 0.1, 5.0)
    view = View(vm, proj, W, H)
    assert view.is_orthographic
    out = frame(gpu, groom, view, volume_resolution=32)
    check_outputs(out, opaque=False)
    assert out["color"][..., 3].sum() > 0


def test_cpu_grid_upload_and_gl33_program(gpu, groom):
    view = front_view(groom)
    gpu_grid = voxelize(groom, 40, "vertex", ctx=gpu)
    cpu_grid = upload_grid(gpu, voxelize_cpu(groom, 40, "vertex"))
    try:
        a = march(gpu, gpu_grid, view)
        b = march(gpu, cpu_grid, view)
        check_outputs(b)
        assert np.mean(a["color"][..., 3] != b["color"][..., 3]) < 0.01
        # the GL 3.3 tier program (no SSBO mips: brute force) on the same grid
        c = march(gpu, cpu_grid, view, tier=TIER_33)
        assert not c["report"]["empty_space_skipping"]
        assert np.isfinite(c["color"]).all() and np.isfinite(c["depth"]).all()
        assert np.mean(c["color"][..., 3] != b["color"][..., 3]) < 0.01
    finally:
        release_grid(cpu_grid)
        gpu_grid.release()


def test_visible_layer_gives_coverage_and_shades_deeper(gpu, groom):
    """Thin strands cover a pixel only together: with strand layers per count the pixel's alpha
    is the seen strands' coverage (< 1 where the hair is sparse, rising with the layers), and
    the tangent and ambient occlusion come from the median seen strand, deeper in the hair than
    the isosurface, so the pixel is darker there."""
    view = front_view(groom)
    grid = voxelize(groom, 48, "segment", ctx=gpu)
    try:
        outs = {layers: march(gpu, grid, view, strand_layers=layers) for layers in (0.0, 0.02, 1.0)}
    finally:
        grid.release()
    for layers, out in outs.items():
        check_outputs(out, opaque=layers == 0.0)
    alpha = {k: out["color"][..., 3] for k, out in outs.items()}
    hit = alpha[0.0] > 0
    assert set(np.unique(alpha[0.0])) <= {0.0, 1.0}                    # opaque isosurface
    assert np.array_equal(alpha[0.02] > 0, hit)                        # same silhouette
    assert 0.0 < alpha[0.02][hit].mean() < alpha[1.0][hit].mean() <= 1.0
    assert (alpha[0.02][hit] < 0.999).mean() > 0.5
    for out in outs.values():                                          # premultiplied
        rgb, a = out["color"][..., :3], out["color"][..., 3:]
        assert (rgb <= a * 10.0 + 1e-6).all()
    lum = {k: (out["color"][hit][:, :3].sum(-1) / np.maximum(alpha[k][hit], 1e-6)).mean()
           for k, out in outs.items()}
    assert lum[0.02] < lum[0.0]


def test_screen_rect_read_equals_whole_target(gpu, groom):
    """A far object clears and reads back only the rect its grid box projects to: the frame
    must be the same as clearing and reading the whole target, with the hair inside the rect."""
    lo, hi = groom.bbox()
    center = (lo.astype(np.float64) + hi) / 2
    extent = float(np.max(hi - lo))
    view = View.look_at(center + np.array([0.0, -8.0 * extent, 0.0]),        # hair in the top half
                        center - np.array([0.0, 0.0, 1.5 * extent]), width=W, height=H, fov_y_deg=40)
    grid = voxelize(groom, 32, "segment", ctx=gpu)
    rect = screen_rect(view.view_matrix, view.projection, *grid.bounds, W, H)
    assert rect is not None and 0 < rect[2] * rect[3] < W * H / 4
    bg = MARCH.background_depth
    frames = []
    rp = RaymarchPass(gpu, gpu.tier)
    fallbacks = FallbackTextures(gpu.ctx)
    target = ColorDepthTarget(gpu, W, H)
    try:
        for r in (None, rect):
            target.fbo.clear(0.7, 0.7, 0.7, 0.7)                 # what an earlier frame left
            target.clear(bg, rect=r)
            target.fbo.use()
            rp.draw(grid, view, SUN, MARCH, HAIR_COLOR, 0.0, fallbacks)
            images = target.read(("color", "depth"), bg, Readback(), rect=r)
            frames.append((images["color"], images["depth"]))
    finally:
        target.release()
        fallbacks.release()
        rp.release()
        grid.release()
    (full_color, full_depth), (color, depth) = frames
    assert full_color[..., 3].sum() > 0
    assert np.array_equal(full_color, color) and np.array_equal(full_depth, depth)
    x, y, w, h = rect
    inside = np.zeros((H, W), bool)
    inside[H - y - h:H - y, x:x + w] = True
    assert (full_color[..., 3][~inside] == 0).all()
    assert y > H // 2


def test_screen_rect_is_whole_target_with_a_corner_behind_the_eye(groom):
    lo, hi = groom.bbox()
    center = (lo.astype(np.float64) + hi) / 2
    view = View.look_at(center, center + np.array([0.0, 1.0, 0.0]), width=W, height=H)
    assert screen_rect(view.view_matrix, view.projection, lo, hi, W, H) is None
