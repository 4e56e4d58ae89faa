"""The scene's meshes beside the hair (render/meshes.py, passes/mesh_*): they hide the hair
behind them in every technique and the volume, are lit by the same lights, take the hair's
deep shadow and cast their own onto the hair; without meshes every frame is as before."""
from __future__ import annotations

import numpy as np
import pytest

from hair_preview.addon.render import Light, Renderer, Settings, View
from hair_preview.addon.render.meshes import MeshError, SceneMesh, sphere_mesh, triangle_soup
from test_render_frame import FAST, framed, sphere_hair, sun

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

GREEN = (0.1, 0.6, 0.1)
READ = ("color", "depth", "coverage", "shadow", "fragments")


@pytest.fixture(scope="module")
def renderer(gpu):
    r = Renderer(gpu)
    yield r
    r.release()


@pytest.fixture(scope="module")
def hair():
    return sphere_hair(2500)


def quad(key: str, z: float, half: float, color=(0.7, 0.7, 0.7)) -> SceneMesh:
    corners = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    normals = np.tile([0.0, 0.0, 1.0], (6, 1))
    return triangle_soup(key, corners, [0, 1, 2, 0, 2, 3], normals, np.tile(color, (6, 1)))


def eroded(mask: np.ndarray, steps: int = 1) -> np.ndarray:
    out = mask.copy()
    for _ in range(steps):
        out[1:-1, 1:-1] &= out[:-2, 1:-1] & out[2:, 1:-1] & out[1:-1, :-2] & out[1:-1, 2:]
        out[[0, -1]] = False
        out[:, [0, -1]] = False
    return out


def dilated(mask: np.ndarray, steps: int) -> np.ndarray:
    return ~eroded(~mask, steps)


# ---- occlusion -------------------------------------------------------------------------------

@pytest.mark.parametrize("knobs", [dict(oit_technique="lists"), dict(oit_technique="shortcut"),
                                   dict(oit_technique="opaque"), dict(lod="volume")],
                         ids=["lists", "shortcut", "opaque", "volume"])
def test_a_sphere_in_front_of_half_the_groom_hides_the_hair_behind_it(renderer, hair, knobs):
    view = framed(hair, 128)
    ball = sphere_mesh("ball", (0.04, -0.25, 0.0), 0.035, GREEN)
    s = Settings(**FAST, meshes_cast_shadows=False, hair_shadow_on_meshes=False, **knobs)
    alone = renderer.render([], view, [sun()], s, read=READ, meshes=[ball])
    together = renderer.render(hair, view, [sun()], s, read=READ, meshes=[ball])
    bare = renderer.render(hair, view, [sun()], s, read=READ)
    silhouette = alone.coverage > 0.999
    inside = eroded(silhouette)
    assert 300 < inside.sum() < 0.5 * (bare.coverage > 0).sum()      # it covers part of the groom
    assert (bare.coverage[inside] > 0.05).mean() > 0.95               # hair is there without it
    np.testing.assert_allclose(together.color[inside], alone.color[inside], atol=1e-5)
    assert (together.color[inside][:, 1] > 2.0 * together.color[inside][:, 0]).all()   # green, not hair
    np.testing.assert_allclose(together.depth[inside], alone.depth[inside], rtol=1e-5)
    away = ~dilated(silhouette, 2)
    np.testing.assert_allclose(together.color[away], bare.color[away], atol=1e-5)
    assert (together.aovs["fragments"][inside] == 0).all()            # the hair-only AOVs stay hair's
    assert np.isfinite(together.color).all() and np.isfinite(together.depth).all()


def test_a_lambert_sphere_lit_from_the_camera_shows_its_base_colour_times_the_light(renderer):
    view = View.look_at((0.0, -1.0, 0.0), (0.0, 0.0, 0.0), fov_y_deg=30.0, width=64, height=64)
    ball = sphere_mesh("ball", (0.0, 0.0, 0.0), 0.1, (0.5, 0.25, 0.1), segments=64, rings=32)
    light = Light.sun((0.0, 1.0, 0.0), (1.0, 1.0, 1.0), 2.0)
    s = Settings(ambient=(0.1, 0.1, 0.1))
    frame = renderer.render([], view, [light], s, read=("color", "depth"), meshes=[ball])
    centre = frame.color[31:33, 31:33, :3].mean(axis=(0, 1))
    np.testing.assert_allclose(centre, np.array([0.5, 0.25, 0.1]) * (0.1 + 2.0), rtol=0.01)
    assert frame.depth[32, 32] == pytest.approx(0.9, abs=2e-3)           # the sphere's near side
    rim = frame.color[32, :, 0][frame.color[32, :, 3] > 0]
    assert rim[0] < 0.5 * centre[0]                                       # Lambert falls off to the rim


# ---- shadows both ways -----------------------------------------------------------------------

def test_the_floor_under_the_hair_is_darker_than_without_hair(renderer):
    hair = sphere_hair(4000, seed=4)
    floor = quad("floor", -0.2, 0.5)
    view = View.look_at((0.0, -0.9, 0.7), (0.0, 0.0, -0.2), fov_y_deg=40.0, width=128, height=128)
    above = Light.sun((0.0, 0.0, -1.0), (1.0, 1.0, 1.0), 2.0)
    s = Settings(**FAST)
    alone = renderer.render([], view, [above], s, read=READ, meshes=[floor])
    shaded = renderer.render(hair, view, [above], s, read=READ, meshes=[floor])
    unshaded = renderer.render(hair, view, [above], s.replace(hair_shadow_on_meshes=False), read=READ,
                               meshes=[floor])
    bare_floor = (alone.coverage > 0.999) & (shaded.aovs["fragments"] == 0)
    ratio = shaded.color[..., 0][bare_floor] / alone.color[..., 0][bare_floor]
    assert (ratio <= 1.0 + 1e-5).all()
    assert (ratio < 0.6).sum() > 50                                      # the hair's shadow on the floor
    np.testing.assert_allclose(unshaded.color[bare_floor], alone.color[bare_floor], atol=1e-5)
    denser = renderer.render(sphere_hair(16000, seed=4), view, [above], s, read=READ, meshes=[floor])
    both = bare_floor & (denser.aovs["fragments"] == 0) & (ratio.min() < 1.0)
    shadow = both & (shaded.color[..., 0] < 0.9 * alone.color[..., 0])
    assert denser.color[..., 0][shadow].mean() < shaded.color[..., 0][shadow].mean()   # denser: darker


def test_the_scalp_under_dense_hair_is_darker_than_under_sparse_hair_and_without_hair(renderer):
    """The mesh_shadow AOV holds the share of each scalp pixel's light the hair's shadow leaves,
    also where strands hide the scalp from the camera."""
    head = sphere_mesh("head", (0.0, 0.0, 0.0), 0.098, (0.6, 0.45, 0.35))
    view = View.look_at((0.0, -0.5, 0.35), (0.0, 0.0, 0.0), fov_y_deg=35.0, width=96, height=96)
    above = Light.sun((0.0, 0.3, -1.0), (1.0, 1.0, 1.0), 2.0)
    s = Settings(**FAST, meshes_in_image=False)
    read = ("color", "mesh_shadow", "mesh_depth")
    bare = renderer.render([], view, [above], s, read=read, meshes=[head])
    sparse = renderer.render(sphere_hair(300, seed=5), view, [above], s, read=read, meshes=[head])
    dense = renderer.render(sphere_hair(6000, seed=5), view, [above], s, read=read, meshes=[head])
    scalp = dense.aovs["mesh_depth"] < 1e9
    lit_top = scalp & (np.arange(96)[:, None] < 40)                  # the crown, facing the light
    assert lit_top.sum() > 100 and (bare.aovs["mesh_shadow"][scalp] == 1.0).all()
    assert dense.aovs["mesh_shadow"][lit_top].mean() < 0.75             # 0.58 measured (256² map)
    assert dense.aovs["mesh_shadow"][lit_top].mean() < sparse.aovs["mesh_shadow"][lit_top].mean() < 1.0


def test_a_head_lit_from_behind_darkens_the_hair_in_its_shadow(renderer):
    hair = sphere_hair(2500)
    head = sphere_mesh("head", (0.0, 0.0, 0.0), 0.098, (0.6, 0.45, 0.35))
    view = framed(hair, 128)
    behind = Light.sun((0.0, -1.0, 0.2), (1.0, 1.0, 1.0), 2.0)   # from past the head toward the camera
    s = Settings(**FAST)
    cast = renderer.render(hair, view, [behind], s, read=READ, meshes=[head])
    no_cast = renderer.render(hair, view, [behind], s.replace(meshes_cast_shadows=False), read=READ, meshes=[head])
    hair_px = cast.aovs["fragments"] > 0
    assert cast.aovs["shadow"][hair_px].mean() < 0.8 * no_cast.aovs["shadow"][hair_px].mean()
    assert cast.color[..., :3][hair_px].sum() < 0.9 * no_cast.color[..., :3][hair_px].sum()
    front = Light.sun((0.0, 1.0, -0.2), (1.0, 1.0, 1.0), 2.0)    # from the camera: the head shadows hidden hair
    lit = renderer.render(hair, view, [front], s, read=READ, meshes=[head])
    lit_no_cast = renderer.render(hair, view, [front], s.replace(meshes_cast_shadows=False), read=READ,
                                  meshes=[head])
    assert lit.aovs["shadow"][hair_px].mean() > 0.95 * lit_no_cast.aovs["shadow"][hair_px].mean()


# ---- the frame graph, GPU state, input ------------------------------------------------------------

def test_without_meshes_the_mesh_passes_are_left_out_and_the_frame_is_unchanged(renderer, hair):
    view = framed(hair, 96)
    s = Settings(**FAST)
    first = renderer.render(hair, view, [sun()], s, read=READ)
    passes = {p["name"]: p for p in first.report["passes"]}
    for name in ("mesh_light_depth", "mesh_surfaces"):
        assert not passes[name]["ran"] and passes[name]["reason"] == "no meshes in the frame"
    assert not passes["lod_composite"]["ran"] and first.report["meshes"] == []
    with_ball = renderer.render(hair, view, [sun()], s, read=READ,
                                meshes=[sphere_mesh("ball", (0.3, -0.3, 0.3), 0.01)])
    assert {p["name"]: p["ran"] for p in with_ball.report["passes"]}["lod_composite"]
    again = renderer.render(hair, view, [sun()], s, read=READ)
    for name in READ:
        img = first.color if name == "color" else getattr(first, name, None)
        img = first.aovs[name] if img is None else img
        other = again.color if name == "color" else getattr(again, name, None)
        other = again.aovs[name] if other is None else other
        np.testing.assert_array_equal(img, other)


def test_a_versioned_mesh_is_uploaded_once_and_its_shadow_maps_kept(renderer, hair):
    view = framed(hair, 64)
    head = sphere_mesh("head", (0.0, 0.0, 0.0), 0.098, version=3)
    s = Settings(**FAST)
    from hair_preview.addon.render import HairObject
    obj = HairObject("hair", hair, version=1)
    renderer.render([obj], view, [sun()], s, meshes=[head])
    second = renderer.render([obj], view, [sun()], s, meshes=[head])
    assert second.report["meshes"] == [{"name": "head", "triangles": head.triangle_count, "gpu_state": "reused"}]
    assert second.report["uploaded_bytes"] == 0
    passes = {p["name"]: p for p in second.report["passes"]}
    assert not passes["mesh_light_depth"]["ran"] and "hold" in passes["mesh_light_depth"]["reason"]
    moved = sphere_mesh("head", (0.01, 0.0, 0.0), 0.098, version=4)
    third = renderer.render([obj], view, [sun()], s, meshes=[moved])
    assert third.report["meshes"][0]["gpu_state"] == "rebuilt"
    assert {p["name"]: p["ran"] for p in third.report["passes"]}["mesh_light_depth"]


def test_bad_meshes_say_which_and_what():
    with pytest.raises(MeshError, match="'head'.*corner 1 is not finite"):
        SceneMesh("head", [[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(MeshError, match="'head'.*must be \\(3 x triangles, 3\\)"):
        SceneMesh("head", np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)))
    with pytest.raises(MeshError, match="'head'.*names vertex 7 of 3"):
        triangle_soup("head", np.zeros((3, 3)), [0, 1, 7], np.zeros((3, 3)), np.zeros((3, 3)))
    odd = SceneMesh("odd", np.eye(3), [[np.nan, 0, 0]] * 3, [[-1.0, np.inf, 0.5]] * 3)
    assert np.isfinite(odd.normals).all() and (odd.colors >= 0).all() and np.isfinite(odd.colors).all()


def test_two_meshes_with_one_key_are_refused(renderer, hair):
    view = framed(hair, 32)
    a = sphere_mesh("same", (0.0, -0.3, 0.0), 0.01)
    with pytest.raises(MeshError, match="two meshes share the key 'same'"):
        renderer.render(hair, view, [sun()], Settings(**FAST), meshes=[a, a])


# ---- meshes a host draws itself (the viewport) -------------------------------------------------

def _floor_scene():
    hair = sphere_hair(4000, seed=4)
    view = View.look_at((0.0, -0.9, 0.7), (0.0, 0.0, -0.2), fov_y_deg=40.0, width=96, height=96)
    return hair, view, Light.sun((0.0, 0.0, -1.0), (1.0, 1.0, 1.0), 2.0), quad("floor", -0.2, 0.5)


def test_a_host_frame_multiplies_the_hairs_shadow_onto_the_hosts_own_meshes(gpu):
    from test_render_frame import _host
    from hair_preview.addon.render import HostTarget
    hair, view, above, floor = _floor_scene()
    s = Settings(**FAST)
    reference = Renderer(gpu)
    aovs = reference.render(hair, view, [above], s.replace(meshes_in_image=False), read=("color", "mesh_shadow"),
                            meshes=[floor])
    reference.release()
    factor = aovs.aovs["mesh_shadow"]
    renderer = Renderer(gpu)
    white = (1.0, 1.0, 1.0, 1.0)
    fbo, parts = _host(gpu.ctx, (96, 96), white, 1.0)    # the host's depth: nothing nearer than the floor
    frame = renderer.render(hair, view, [above], s, target=HostTarget(fbo), meshes=[floor])
    assert {p["name"]: p["ran"] for p in frame.report["passes"]}["mesh_surfaces"]
    host = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(96, 96, 4)[::-1]
    bare = (factor < 0.6) & (aovs.color[..., 3] == 0.0)             # shadowed floor, no hair over it
    assert bare.sum() > 30
    np.testing.assert_allclose(host[..., 0][bare], factor[bare], atol=2e-3)   # white times the factor
    fbo.clear(*white, depth=0.0)                                     # the host's geometry in front
    renderer.render(hair, view, [above], s, target=HostTarget(fbo), meshes=[floor])
    host = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(96, 96, 4)
    assert np.array_equal(host, np.broadcast_to(np.float32(white), host.shape))
    off = renderer.render(hair, view, [above], s.replace(hair_shadow_on_meshes=False), target=HostTarget(fbo),
                          meshes=[floor])
    passes = {p["name"]: p for p in off.report["passes"]}
    assert not passes["mesh_surfaces"]["ran"] and "no hair shadow falls" in passes["mesh_surfaces"]["reason"]
    renderer.release()
    for res in (fbo, *parts):
        res.release()


def test_meshes_out_of_the_image_hide_the_hair_and_give_their_shadow_as_aovs(renderer, hair):
    view = framed(hair, 96)
    ball = sphere_mesh("ball", (0.04, -0.25, 0.0), 0.035, GREEN)
    s = Settings(**FAST, meshes_in_image=False)
    alone = renderer.render(hair, view, [sun()], s.replace(meshes_in_image=True), read=READ, meshes=[ball])
    out = renderer.render(hair, view, [sun()], s, read=READ + ("mesh_shadow", "mesh_depth"), meshes=[ball])
    ball_px = out.aovs["mesh_depth"] < 1e9
    assert ball_px.sum() > 100 and (out.aovs["mesh_shadow"][~ball_px] == 1.0).all()
    np.testing.assert_allclose(out.aovs["mesh_depth"][ball_px], alone.depth[ball_px], rtol=1e-5)
    inside = eroded(ball_px)
    assert (out.color[inside] == 0.0).all()                         # the image: the hair alone, none behind it
    with pytest.raises(Exception, match="mesh_shadow and mesh_depth"):
        renderer.render(hair, view, [sun()], s.replace(meshes_in_image=True), read=("mesh_shadow",), meshes=[ball])
