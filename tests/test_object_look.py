"""Per-object looks (render/object_look.py): each object drawn as the frame with its look alone
would draw it, a look change costing nothing outside that object, and the knobs a look holds
(shadows, LoD thresholds, grid size) acting on its object only."""
from dataclasses import replace

import numpy as np
import pytest

from hair_preview.addon.render import HairObject, Light, ObjectLook, Renderer, Settings, View, render_frame
from hair_preview.addon.render.lod import projected_size_px
from hair_preview.addon.render.passes.voxelize import grid_resolution
from hair_preview.addon.render.settings import SettingsError
from hair_preview.addon.strands import StrandSet
from test_render_frame import FAST, sphere_hair

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

W, H = 128, 64
SUN = Light.sun((0.3, 0.6, -1.0), (1.0, 0.97, 0.92), 2.0)
WARM = ObjectLook(base_color=(0.6, 0.25, 0.1), primary_strength=0.0, secondary_tint=(0.5, 1.0, 1.0))
COOL = ObjectLook(base_color=(0.1, 0.2, 0.5), primary_strength=0.9, primary_tint=(1.0, 0.6, 0.6),
                  secondary_exponent=60.0, min_width_px=2.0)


def uncoloured(hair: StrandSet, dx: float) -> StrandSet:
    """``hair`` moved along x, without its colours (so the look's base colour shows)."""
    return StrandSet(points=hair.points + np.float32([dx, 0.0, 0.0]), offsets=hair.offsets,
                     thickness=hair.thickness)


@pytest.fixture(scope="module")
def pair():
    """Two heads side by side: 'left' fills the left half of the view, 'right' the right."""
    left, right = uncoloured(sphere_hair(900, seed=31), -0.26), uncoloured(sphere_hair(900, seed=32), 0.26)
    view = View.look_at((0.0, -1.1, 0.0), (0.0, 0.0, 0.0), fov_y_deg=25.0, width=W, height=H)
    return left, right, view


def as_settings(look: ObjectLook, base: Settings) -> Settings:
    """The frame Settings whose look is ``look``."""
    knobs = {"default_color": look.base_color, "default_thickness": look.strand_diameter}
    same = ("primary_shift", "primary_exponent", "primary_strength", "primary_tint", "secondary_shift",
            "secondary_exponent", "secondary_strength", "secondary_tint", "min_width_px", "lod_raster_px",
            "lod_volume_px", "volume_resolution")
    settings = base.replace(**knobs, **{name: getattr(look, name) for name in same})
    assert ObjectLook.of(settings) == look
    return settings


@pytest.mark.parametrize("base", [Settings(**FAST), Settings(coverage_aa=False, **FAST),
                                  Settings(lod="volume", **FAST)],
                         ids=["fragment_lists", "opaque", "volume"])
def test_each_half_is_the_frame_drawn_with_that_objects_look(gpu, pair, base):
    left, right, view = pair
    alone = render_frame(right, view, [SUN], base, ctx=gpu)
    assert alone.coverage[:, : W // 2].max() == 0.0 and alone.coverage[:, W // 2:].max() > 0.2, \
        "the scene must keep each head in its own half"
    both = render_frame([HairObject("left", left, look=WARM), HairObject("right", right, look=COOL)],
                        view, [SUN], base, ctx=gpu)
    warm = render_frame([left, right], view, [SUN], as_settings(WARM, base), ctx=gpu)
    cool = render_frame([left, right], view, [SUN], as_settings(COOL, base), ctx=gpu)
    half = W // 2
    assert np.array_equal(both.color[:, :half], warm.color[:, :half])
    assert np.array_equal(both.color[:, half:], cool.color[:, half:])
    assert not np.array_equal(both.color[:, :half], cool.color[:, :half]), "the looks must differ there"
    if base.lod == "raster":
        assert both.coverage[:, half:].sum() > warm.coverage[:, half:].sum(), "the right look's strands are wider"
    lit = both.coverage > 0.2
    red_over_blue = both.color[..., 0][lit] / np.maximum(both.color[..., 2][lit], 1e-6)
    columns = np.nonzero(lit)[1]
    assert np.median(red_over_blue[columns < half]) > 2.0 > 0.7 > np.median(red_over_blue[columns >= half])


@pytest.mark.parametrize("lod", ["raster", "volume"])
def test_tints_colour_their_highlight_only(gpu, pair, lod):
    """White tints are the untinted shading; a tint scales its own highlight's channels."""
    right, view = pair[1], pair[2]
    s = Settings(coverage_aa=False, lod=lod, **FAST)

    def colour(**tints):
        return render_frame(HairObject("h", right, look=ObjectLook(**tints)), view, [SUN], s, ctx=gpu).color

    white = colour()
    assert np.array_equal(white, render_frame(right, view, [SUN], s, ctx=gpu).color)
    for name, tint, kept, cut in (("primary_tint", (1.0, 0.3, 0.3), 0, (1, 2)),
                                  ("secondary_tint", (0.3, 1.0, 1.0), 1, (0,))):
        tinted = colour(**{name: tint})
        assert np.allclose(tinted[..., kept], white[..., kept], atol=1e-6), name
        for c in cut:
            assert tinted[..., c].sum() < white[..., c].sum() * 0.97, (name, c)


def test_a_look_change_rebuilds_nothing_outside_its_object(gpu, pair):
    left, right, view = pair
    renderer = Renderer(gpu)
    s = Settings(**FAST)
    keep = HairObject("right", right, version=1, look=COOL)
    first = renderer.render([HairObject("left", left, 1, look=WARM), keep], view, [SUN], s, read=("color",))
    right_buffers = renderer._states["right"].buffers
    left_buffers = renderer._states["left"].buffers

    brighter = replace(WARM, primary_strength=0.8)
    second = renderer.render([HairObject("left", left, 1, look=brighter), keep], view, [SUN], s, read=("color",))
    assert second.report["uploaded_bytes"] == 0
    assert {o["gpu_state"] for o in second.report["objects"]} == {"reused"}
    shadow = next(p for p in second.report["passes"] if p["name"] == "light_depth_maps")
    assert not shadow["ran"] and "hold" in shadow["reason"]
    assert renderer._states["left"].buffers is left_buffers and renderer._states["right"].buffers is right_buffers
    assert np.array_equal(second.color[:, W // 2:], first.color[:, W // 2:])
    assert not np.array_equal(second.color[:, : W // 2], first.color[:, : W // 2])

    recoloured = replace(brighter, base_color=(0.2, 0.6, 0.2))
    third = renderer.render([HairObject("left", left, 1, look=recoloured), keep], view, [SUN], s, read=("color",))
    states = {o["name"]: o["gpu_state"] for o in third.report["objects"]}
    assert states == {"left": "rebuilt (its base colour, strand diameter or tier changed)", "right": "reused"}
    assert third.report["uploaded_bytes"] == renderer._states["left"].buffers.uploaded_bytes > 0
    assert renderer._states["right"].buffers is right_buffers
    assert np.array_equal(third.color[:, W // 2:], first.color[:, W // 2:])
    renderer.release()


def test_an_object_without_shadows_neither_casts_nor_receives(gpu, pair):
    left, right, view = pair
    s = Settings(coverage_aa=False, **FAST)
    half = W // 2
    sides = {"left": np.s_[:, :half], "right": np.s_[:, half:]}

    def shadow(light_x, right_look):
        """Mean shadow visibility of each head's pixels under a sun from ``light_x``."""
        sun = Light.sun((-light_x, 0.0, -0.15), (1.0, 1.0, 1.0), 2.0)
        f = render_frame([HairObject("left", left), HairObject("right", right, look=right_look)],
                         view, [sun], s, ctx=gpu)
        hit = f.coverage > 0.2
        return {k: float(f.aovs["shadow"][sl][hit[sl]].mean()) for k, sl in sides.items()}, f

    off = ObjectLook(shadows=False)
    (cast, _), (not_cast, _) = shadow(1.0, None), shadow(1.0, off)      # the right head nearer the light
    assert not_cast["left"] > cast["left"] + 0.05
    (received, _), (not_received, f) = shadow(-1.0, None), shadow(-1.0, off)   # the left head nearer
    assert received["right"] < 0.95 and (f.aovs["shadow"][sides["right"]] == 1.0).all()
    none_cast = render_frame([HairObject("left", left, look=off), HairObject("right", right, look=off)],
                             view, [Light.sun((1.0, 0.0, -0.15))], s, ctx=gpu)
    light_depth = next(p for p in none_cast.report["passes"] if p["name"] == "light_depth_maps")
    assert not light_depth["ran"] and "casts shadows" in light_depth["reason"]


def test_lod_thresholds_override_and_grid_are_the_objects(gpu, pair):
    left, right, view = pair
    near = ObjectLook(lod_raster_px=20.0, lod_volume_px=10.0)
    far = ObjectLook(lod_raster_px=5000.0, lod_volume_px=4000.0, volume_resolution=32)
    f = render_frame([HairObject("left", left, look=near), HairObject("right", right, look=far)], view, [SUN],
                     Settings(lod="auto", **FAST), ctx=gpu)
    objects = {o["name"]: o for o in f.report["objects"]}
    assert objects["left"]["lod"] == "raster" and objects["right"]["lod"] == "volume"
    assert objects["right"]["grid"] == 32 and "grid" not in objects["left"]
    f = render_frame([HairObject("left", left, look=ObjectLook(lod="volume"))], view, [SUN],
                     Settings(lod="raster", **FAST), ctx=gpu)
    assert (f.report["objects"][0]["lod"], f.report["objects"][0]["reason"]) == ("volume", "object override")


def test_held_grids_keep_their_size_while_the_camera_moves(gpu, pair):
    hair = pair[0]
    centre = (hair.bbox()[0] + hair.bbox()[1]) / 2.0
    views = [View.look_at(centre + np.array([0.0, -d, 0.0]), centre, fov_y_deg=25.0, width=4 * W, height=4 * H)
             for d in (0.9, 2.2)]
    sizes = [grid_resolution(Settings(), projected_size_px(hair, v)) for v in views]
    assert sizes[0] != sizes[1], "the two views must ask different grids"
    for hold, expected in ((False, sizes[1]), (True, sizes[0])):
        renderer = Renderer(gpu)
        s = Settings(lod="volume", hold_volume_grids=hold, **FAST)
        renderer.render([HairObject("h", hair, 1)], views[0], [SUN], s)
        moved = renderer.render([HairObject("h", hair, 1)], views[1], [SUN], s)
        assert moved.report["objects"][0]["grid"] == expected
        voxelize = next(p for p in moved.report["passes"] if p["name"] == "voxelize")
        assert voxelize["ran"] is not hold
        renderer.release()


def test_looks_follow_settings_and_refuse_bad_values(gpu, pair):
    assert ObjectLook.of(Settings()) == ObjectLook()
    assert ObjectLook.of(Settings(primary_strength=0.1, default_color=(1, 0, 0))) == \
        ObjectLook(primary_strength=0.1, base_color=(1.0, 0.0, 0.0))
    for bad, message in [({"lod": "far"}, "ObjectLook.lod"), ({"primary_exponent": -1.0}, "primary_exponent"),
                         ({"base_color": (np.nan, 0, 0)}, "base_color must be finite"),
                         ({"primary_tint": (1, 1)}, "three numbers"),
                         ({"lod_volume_px": 700.0}, "lod_volume_px"), ({"volume_resolution": 16}, "32..512")]:
        with pytest.raises(SettingsError, match=message):
            ObjectLook(**bad)
    with pytest.raises(SettingsError, match="expected an ObjectLook"):
        render_frame([HairObject("h", pair[0], look={"base_color": (1, 0, 0)})], pair[2], [SUN], ctx=gpu)
