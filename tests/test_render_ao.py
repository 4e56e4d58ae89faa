"""Local ambient occlusion on the raster path (passes/ambient_occlusion.py): the density grid
pass, AO in the strand shading (opaque and fragment lists), the 'ao' AOV, the 3.3 CPU fallback."""
from __future__ import annotations

import numpy as np
import pytest

from hair_preview.addon.strands import StrandSet
from hair_preview.addon.render import Light, Settings, View, render_frame

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

FAST = dict(shadow_map_size=128, ao_resolution=32)
DISTANCE = 0.1      # camera to bundle axis




@pytest.fixture(scope="module")
def bundle() -> StrandSet:
    """A dense bundle: 600 straight strands along X in a cylinder of radius 4 mm, 4 cm long."""
    rng = np.random.default_rng(4)
    n, points, radius, length = 600, 41, 4e-3, 0.04
    r = radius * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    starts = np.stack([np.full(n, -length / 2), r * np.cos(a), r * np.sin(a)], axis=1)
    t = np.linspace(0.0, length, points)
    p = starts[:, None] + t[None, :, None] * np.array([1.0, 0.0, 0.0])
    return StrandSet.from_counts(p.reshape(-1, 3), points,
                                 thickness=np.full(n * points, 3e-4, np.float32),
                                 color=np.tile([0.45, 0.3, 0.15], (n * points, 1)))


def side_view(near=0.05, size=64) -> View:
    """From -Y toward the bundle's axis; near=DISTANCE cuts the bundle in half."""
    return View.look_at((0.0, -DISTANCE, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 30.0, size, size,
                        near, 1.0)


def front_light():
    return Light.sun((0.2, 1.0, -0.3), (1.0, 1.0, 1.0), 2.0)


def passes(frame) -> dict:
    return {p["name"]: p for p in frame.report["passes"]}


def check_frame(frame):
    for name, arr in [("color", frame.color), ("depth", frame.depth), *frame.aovs.items()]:
        assert np.isfinite(arr).all(), f"{name} has NaN/Inf"
    assert frame.color[..., :3].min() >= 0.0


def check_ao(frame):
    assert "ao" in frame.aovs
    ao = frame.aovs["ao"]
    assert ao.shape == frame.depth.shape and ao.dtype == np.float32
    assert np.isfinite(ao).all() and ao.min() >= 0.0 and ao.max() <= 1.0
    assert np.all(ao[frame.aovs["fragments"] == 0] == 1.0)    # 1 where no hair
    return ao


def centre(mask: np.ndarray) -> np.ndarray:
    """The middle of the image (the bundle's projected middle, away from its ends)."""
    h, w = mask.shape
    out = np.zeros_like(mask)
    out[h // 2 - 4:h // 2 + 4, w // 4:3 * w // 4] = True
    return mask & out


@pytest.mark.parametrize("opaque", [False, True], ids=["fragment_lists", "opaque"])
def test_ao_runs_occludes_inside_and_darkens(gpu, bundle, opaque):
    extra = dict(coverage_aa=False) if opaque else {}
    s = Settings(ambient_occlusion=True, **FAST, **extra)
    surface = render_frame(bundle, side_view(), [front_light()], s, ctx=gpu)
    check_frame(surface)
    p = passes(surface)
    assert p["ambient_occlusion"]["ran"]
    assert p["ambient_occlusion"]["reason"] == "local AO from a 32\u00b3 strand density grid"
    assert p["opaque_strands" if opaque else "fragment_list_resolve"]["ran"]
    assert surface.report["ambient_occlusion"]["voxelized_on"] == "gpu"
    ao_surface = check_ao(surface)
    hit = surface.aovs["fragments"] > 0
    assert hit.mean() > 0.1
    # the near plane through the bundle's axis: the nearest hair is deep inside the bundle
    inside = render_frame(bundle, side_view(near=DISTANCE), [front_light()], s, ctx=gpu)
    ao_inside = check_ao(inside)
    both = centre(hit & (inside.aovs["fragments"] > 0))
    assert both.sum() > 50
    assert ao_inside[both].mean() < ao_surface[both].mean() - 0.05
    assert ao_surface[both].mean() < 0.99        # the surface itself is partly occluded too
    # shading: AO darkens the ambient and diffuse terms
    plain = render_frame(bundle, side_view(), [front_light()], s.replace(ambient_occlusion=False),
                         ctx=gpu)
    lum = lambda f: float(f.color[hit][:, :3].mean())  # noqa: E731
    assert lum(surface) < 0.97 * lum(plain)
    # stronger AO, darker still
    strong = render_frame(bundle, side_view(), [front_light()], s.replace(ao_strength=2.0), ctx=gpu)
    assert lum(strong) < lum(surface) and check_ao(strong)[hit].mean() < ao_surface[hit].mean()


def test_ao_not_asked(gpu, bundle):
    f = render_frame(bundle, side_view(), [front_light()], Settings(**FAST), ctx=gpu)
    check_frame(f)
    p = passes(f)["ambient_occlusion"]
    assert not p["ran"] and p["reason"] == "ambient occlusion not asked" and p["gpu_ms"] == 0.0
    assert "ao" not in f.aovs and "ambient_occlusion" not in f.report
    # AO after a frame without it (targets reused) and the other way round
    g = render_frame(bundle, side_view(), [front_light()], Settings(ambient_occlusion=True, **FAST), ctx=gpu)
    assert "ao" in g.aovs
    f = render_frame(bundle, side_view(), [front_light()], Settings(**FAST), ctx=gpu)
    assert "ao" not in f.aovs


def test_ao_tier_33_cpu_voxelization(gpu, bundle):
    s = Settings(ambient_occlusion=True, force_tier="3.3", **FAST)
    f = render_frame(bundle, side_view(), [front_light()], s, ctx=gpu)
    check_frame(f)
    p = passes(f)
    assert f.report["tier"] == "3.3" and p["opaque_strands"]["ran"]
    assert p["ambient_occlusion"]["ran"]
    assert "CPU" in p["ambient_occlusion"]["reason"] and "32\u00b3" in p["ambient_occlusion"]["reason"]
    assert f.report["ambient_occlusion"]["voxelized_on"] == "cpu"
    ao = check_ao(f)
    # the same grid (vertex binning is exact on the CPU) and shading as the 4.3 opaque path
    g = render_frame(bundle, side_view(), [front_light()], s.replace(force_tier=None, coverage_aa=False),
                     ctx=gpu)
    hit = (f.aovs["fragments"] > 0) & (g.aovs["fragments"] > 0)
    assert np.abs(ao[hit] - g.aovs["ao"][hit]).mean() < 0.01
    plain = render_frame(bundle, side_view(), [front_light()], s.replace(ambient_occlusion=False), ctx=gpu)
    assert float(f.color[hit][:, :3].mean()) < float(plain.color[hit][:, :3].mean())


def test_ao_no_strands_and_settings(gpu):
    empty = StrandSet(points=np.zeros((0, 3)), offsets=np.zeros(1, np.int64))
    f = render_frame(empty, side_view(), [front_light()], Settings(ambient_occlusion=True, **FAST), ctx=gpu)
    check_frame(f)
    p = passes(f)["ambient_occlusion"]
    assert not p["ran"] and "no strands" in p["reason"] and "ao" not in f.aovs
    s = Settings()
    assert (s.ao_resolution, s.ao_strength, s.ao_radius_voxels) == (64, 0.5, 1.5)
    for bad in (dict(ao_resolution=16), dict(ao_resolution=1024), dict(ao_strength=-1.0),
                dict(ao_strength=float("nan")), dict(ao_radius_voxels=float("inf"))):
        with pytest.raises(ValueError):
            Settings(**bad)
