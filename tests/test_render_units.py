"""CPU-only tests of the renderer's pieces: shader preprocessor, View, lights, Settings."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hair_preview.addon.gpu import shader_source
from hair_preview.addon.gpu.gl_context import TIER_33, TIER_43, parse_tier, tier_for_version
from hair_preview.addon.render import Light, Settings, View, light_camera

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


# ---- shader preprocessor ---------------------------------------------------------------------

def test_include_once_with_guards(tmp_path):
    (tmp_path / "common").mkdir()
    (tmp_path / "common" / "a.glsl").write_text("#ifndef A\n#define A\nfloat a() { return 1.0; }\n#endif\n")
    (tmp_path / "common" / "b.glsl").write_text('#include "common/a.glsl"\nfloat b() { return a(); }\n')
    (tmp_path / "main.frag").write_text('#include "common/a.glsl"\n#include "common/b.glsl"\nvoid main() {}\n')
    src = shader_source.build("main.frag", 430, {"HP_TIER": 43}, root=tmp_path)
    assert src.startswith("#version 430 core\n#define HP_TIER 43\n")
    assert src.count("float a()") == 1 and src.count("float b()") == 1
    assert "#include" not in src


def test_include_errors(tmp_path):
    (tmp_path / "x.glsl").write_text('#include "y.glsl"\n')
    (tmp_path / "y.glsl").write_text('#include "x.glsl"\n')
    (tmp_path / "m.glsl").write_text('#include "missing.glsl"\n')
    with pytest.raises(shader_source.ShaderSourceError, match="cycle"):
        shader_source.expand("x.glsl", tmp_path)
    with pytest.raises(shader_source.ShaderSourceError, match="not found"):
        shader_source.expand("m.glsl", tmp_path)
    with pytest.raises(shader_source.ShaderSourceError, match="leaves"):
        shader_source.expand("../etc/passwd", tmp_path)


def test_shader_tree_layout():
    root = shader_source.SHADER_ROOT
    for folder in ("common", "raster", "shadow", "linked_lists"):
        assert (root / folder).is_dir()
    for path in root.rglob("*.glsl"):
        text = path.read_text()
        assert "#ifndef HP_" in text and "#endif" in text, f"{path.name} has no include guard"
    assert "float kajiya_kay_specular" in (root / "raster" / "kajiya_kay.glsl").read_text()
    # every stage expands without error (the defines each needs: test_shader_interface.py)
    for path in list(root.rglob("*.vert")) + list(root.rglob("*.frag")):
        src = shader_source.build(str(path.relative_to(root)), 430, {"HP_TIER": 43, "HP_MAX_LIGHTS": 4}, check=False)
        assert "#include" not in src


# ---- tiers -----------------------------------------------------------------------------------

def test_tiers():
    assert tier_for_version(450) is TIER_43 and tier_for_version(410) is TIER_33
    assert TIER_43.linked_lists and not TIER_33.linked_lists and not TIER_33.compute
    assert parse_tier("3.3") is TIER_33 and parse_tier(43) is TIER_43 and parse_tier(None) is None
    assert TIER_33.missing() and not TIER_43.missing()
    with pytest.raises(RuntimeError):
        tier_for_version(320)
    with pytest.raises(ValueError):
        parse_tier("2.1")


# ---- View ------------------------------------------------------------------------------------

def _ndc(view: View, p):
    c = view.view_projection @ np.append(np.asarray(p, float), 1.0)
    return c[:3] / c[3]


def test_look_at_conventions():
    view = View.look_at((0, -2, 0.5), (0, 0, 0.5), (0, 0, 1), 40.0, 200, 100, 0.1, 10.0)
    np.testing.assert_allclose(view.camera_position, (0, -2, 0.5), atol=1e-12)
    np.testing.assert_allclose(view.forward, (0, 1, 0), atol=1e-12)
    cam = view.view_matrix @ np.array([0, 0, 0.5, 1.0])
    assert cam[2] == pytest.approx(-2.0)  # camera looks down -Z
    assert _ndc(view, (0, 0, 1.0))[1] > 0  # world up is image up
    assert _ndc(view, (1.0, 0, 0.5))[0] > 0  # +X is to the right seen from -Y
    assert not view.is_orthographic
    # looking straight down the up vector still works
    down = View.look_at((0, 0, 3), (0, 0, 0), (0, 0, 1))
    np.testing.assert_allclose(down.forward, (0, 0, -1), atol=1e-12)


def test_frame_bbox_contains_bbox():
    lo, hi = np.array([-0.2, -0.1, 0.0]), np.array([0.2, 0.1, 0.5])
    for w, h in ((256, 256), (1280, 720), (300, 900)):
        view = View.frame_bbox(lo, hi, w, h)
        for corner in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
            n = _ndc(view, corner)
            assert np.all(np.abs(n) <= 1.0), (w, h, corner, n)


def test_view_validation():
    with pytest.raises(ValueError):
        View(np.eye(4), np.eye(4), 0, 10)
    with pytest.raises(ValueError):
        View(np.full((4, 4), np.nan), np.eye(4), 10, 10)


# ---- lights ----------------------------------------------------------------------------------

BOX = (np.array([-0.15, -0.1, -0.2]), np.array([0.15, 0.12, 0.2]))


def _corners():
    lo, hi = BOX
    return np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3)


@pytest.mark.parametrize("light", [
    Light.sun((0.3, 0.5, -1.0)),
    Light.sun((0.0, 0.0, -1.0)),
    Light.point((1.0, -1.0, 1.0)),
    Light.spot((0.0, -1.5, 0.0), (0.0, 1.0, 0.0), math.radians(60)),
])
def test_light_camera_covers_hair(light):
    cam = light_camera(light, *BOX)
    for corner in _corners():
        c = cam.view_projection @ np.append(corner, 1.0)
        assert c[3] > 0
        n = c[:3] / c[3]
        assert np.all(np.abs(n) <= 1.0 + 1e-9), (light.kind, corner, n)


def test_point_light_inside_hair_is_documented():
    cam = light_camera(Light.point((0.0, 0.0, 0.0)), *BOX)
    assert "inside" in cam.note
    assert np.isfinite(cam.view_projection).all()


def test_light_validation():
    with pytest.raises(ValueError):
        Light(kind="area")
    with pytest.raises(ValueError):
        Light.sun((0, 0, 0))
    light = Light.spot((0, 0, 1), (0, 0, -2), math.radians(30), (1, 0.5, 0.25), 2.0)
    np.testing.assert_allclose(light.direction, (0, 0, -1))
    np.testing.assert_allclose(light.radiance, (2, 1, 0.5))


# ---- Settings --------------------------------------------------------------------------------

def test_settings_validation():
    s = Settings()
    assert s.sorted_fragments == 8 and s.node_capacity == s.node_budget_bytes // 16
    assert Settings(pcf_radius=99).pcf_radius == 4
    for bad in (dict(sorted_fragments=0), dict(sorted_fragments=64), dict(strand_spacing=0.0),
                dict(primary_exponent=-1.0), dict(diffuse=float("nan")), dict(force_tier="1.0")):
        with pytest.raises(ValueError):
            Settings(**bad)
    assert s.replace(coverage_aa=False).coverage_aa is False and s.coverage_aa is True


def test_settings_in_scene_units_scale_only_lengths():
    base = Settings()
    cm = base.in_scene_units(100.0)
    assert cm.default_thickness == pytest.approx(base.default_thickness * 100)
    assert cm.strand_spacing == pytest.approx(base.strand_spacing * 100)
    assert cm.shadow_epsilon == pytest.approx(base.shadow_epsilon * 100)
    assert cm.mesh_shadow_bias == pytest.approx(base.mesh_shadow_bias * 100)
    assert cm.replace(default_thickness=base.default_thickness, strand_spacing=base.strand_spacing,
                      shadow_epsilon=base.shadow_epsilon, mesh_shadow_bias=base.mesh_shadow_bias) == base
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="units per metre"):
            base.in_scene_units(bad)
