"""The Hair Preview settings in the .blend (properties.py), their one mapping onto the renderer
(settings_map.py), headless renders that use it, and the Sidebar panel (panel.py).

The panel is drawn headless by calling its ``draw`` as a plain function with a recording layout
that checks every call against ``bpy.types.UILayout``'s own RNA functions and every drawn
property against the data's RNA: a background bpy has no region to draw a real one in."""
import json
import math
from types import SimpleNamespace

import bpy
import numpy as np
import pytest

import hair_preview
from hair_preview.addon.blender import hair_export, hair_io, panel, properties, settings_map, sim_scene
from hair_preview.addon.blender.scene_builder import build_demo_scene
from hair_preview.addon.blender.scene_view import camera_view, scene_lights
from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.render import HairObject, ObjectLook, Settings, render_frame
from hair_preview.addon.sim.params import PROFILES
from hair_preview.addon.strands import HairError, StrandSet
from helpers import run_cli
from test_render_frame import sphere_hair

GROUPS = (properties.HairPreviewSceneSettings, properties.HairPreviewObjectSettings,
          properties.HairPreviewSimulationSettings)
BUILT_IN = ("rna_type", "name")     # every PropertyGroup's own


def settings_of(group) -> list:
    """A group's settings, less the groups nested in it (whose settings are their own)."""
    nested = {g.bl_rna.identifier for g in GROUPS}
    return [p for p in group.bl_rna.properties if p.identifier not in BUILT_IN
            and not (p.type == "POINTER" and p.fixed_type.identifier in nested)]


pytestmark = pytest.mark.usefixtures("addon")


@pytest.fixture
def scene(empty_scene):
    return empty_scene


def hair_object(name="Hair", dx=0.0, colour=False):
    hair = sphere_hair(600, seed=41)
    strands = StrandSet(points=hair.points + np.float32([dx, 0.0, 0.0]), offsets=hair.offsets,
                        thickness=hair.thickness, color=hair.color if colour else None)
    return hair_io.add_curves_object(strands, name)


def in_float32(value):
    """A dataclass's fields as Blender stores them (float properties are float32)."""
    def f32(v):
        if isinstance(v, float):
            return np.float32(v)
        if isinstance(v, tuple):
            return tuple(f32(x) for x in v)
        return v
    return {k: f32(v) for k, v in vars(value).items()}


# ---- properties and the mapping --------------------------------------------------------------

def test_every_property_is_named_explained_and_defaults_to_the_renderers(scene):
    for group in GROUPS:
        for prop in settings_of(group):
            assert prop.name and len(prop.description) > 15, (group.__name__, prop.identifier)
    obj = hair_object()
    assert in_float32(settings_map.object_look(obj)) == in_float32(ObjectLook())
    assert settings_map.frame_settings(scene) == Settings(lod="auto")
    assert settings_map.frame_settings(scene, objects=[]) == Settings(lod="auto")
    assert sim_scene.sim_params(obj, scene, None) == PROFILES["dry"], "a simulation's defaults: the dry profile"


def test_quality_presets_and_navigation(scene):
    hair_object()
    preview = scene.hair_preview
    balanced = settings_map.frame_settings(scene)
    preview.quality = "DRAFT"
    draft = settings_map.frame_settings(scene)
    assert (draft.opaque, draft.coverage_aa, draft.shadow_map_size, draft.pcf_radius) == (True, False, 512, 1)
    preview.quality = "FINAL"
    final = settings_map.frame_settings(scene)
    assert (final.sorted_fragments, final.shadow_map_size, final.pcf_radius, final.coverage_aa) == (16, 2048, 3, True)
    assert final.node_budget_bytes == 2 * balanced.node_budget_bytes
    assert final.replace(sorted_fragments=8, shadow_map_size=1024, pcf_radius=2,
                         node_budget_bytes=balanced.node_budget_bytes) == balanced
    moving = settings_map.frame_settings(scene, navigating=True)
    assert (moving.opaque, moving.coverage_aa, moving.hold_volume_grids) == (True, False, True)
    assert moving.shadow_map_size == final.shadow_map_size, "navigation keeps the maps it can reuse"
    preview.navigation_mode = False
    assert settings_map.frame_settings(scene, navigating=True) == final


def test_frame_wide_knobs_combine_over_the_previewed_objects(scene):
    a, b, off = hair_object("A"), hair_object("B", 0.5), hair_object("Off", -0.5)
    off.hair_preview.enabled = False
    off.hair_preview.shadow_map_size, off.hair_preview.ambient_occlusion = "4096", True
    off.hair_preview.blend_mode = "TRANSPARENT"
    a.hair_preview.shadow_map_size, b.hair_preview.shadow_map_size = "2048", "512"
    s = settings_map.frame_settings(scene)
    assert (s.shadows, s.shadow_map_size, s.ambient_occlusion, s.opaque) == (True, 2048, False, None)
    a.hair_preview.shadows = False
    assert settings_map.frame_settings(scene).shadow_map_size == 512, "only shadowed objects ask a map"
    b.hair_preview.shadows = False
    assert settings_map.frame_settings(scene).shadows is False
    b.hair_preview.ambient_occlusion = True
    assert settings_map.frame_settings(scene).ambient_occlusion is True
    a.hair_preview.blend_mode = b.hair_preview.blend_mode = "OPAQUE"
    s = settings_map.frame_settings(scene)
    assert (s.opaque, s.coverage_aa) == (True, False)
    b.hair_preview.blend_mode = "AUTO"
    s = settings_map.frame_settings(scene)
    assert (s.opaque, s.coverage_aa) == (None, True)
    a.hair_preview.blend_mode = "TRANSPARENT"
    assert settings_map.frame_settings(scene).opaque is False
    assert settings_map.frame_settings(scene, objects=[b]).opaque is None


def test_a_blend_mode_stored_under_its_old_name_reads_after_load(scene, tmp_path):
    """Files saved before the rename store the object's blend mode as ``transparency`` (the
    enum's index in the raw ID properties): opening one (headless, as the verbs do) moves it
    to ``blend_mode``; a value already under the new name wins."""
    old, both = hair_object("Old"), hair_object("Both", 0.5)
    old.hair_preview["transparency"] = 2                        # TRANSPARENT, as the old add-on stored it
    both.hair_preview.blend_mode = "OPAQUE"
    both.hair_preview["transparency"] = 2
    path = tmp_path / "old.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)
    hair_export.open_blend(str(path))
    old, both = bpy.data.objects["Old"], bpy.data.objects["Both"]
    assert (old.hair_preview.blend_mode, both.hair_preview.blend_mode) == ("TRANSPARENT", "OPAQUE")
    assert "transparency" not in old.hair_preview and "transparency" not in both.hair_preview
    assert settings_map.frame_settings(bpy.context.scene, objects=[old]).opaque is False
    assert properties.migrate_renamed(bpy.data.objects) == 0, "a second pass moves nothing"


def test_object_look_reads_every_knob(scene):
    obj = hair_object()
    p = obj.hair_preview
    p.base_color, p.primary_tint, p.secondary_tint = (0.5, 0.25, 0.125), (1.0, 0.5, 0.5), (0.5, 1.0, 1.0)
    p.primary_shift, p.primary_exponent, p.primary_strength = -0.25, 64.0, 0.5
    p.secondary_shift, p.secondary_exponent, p.secondary_strength = 0.125, 8.0, 0.0
    p.min_width_px, p.lod, p.lod_raster_px, p.lod_volume_px = 1.5, "VOLUME", 800.0, 100.0
    p.volume_resolution, p.shadows = "128", False
    p.lod_strands_per_px, p.lod_min_share = 12.0, 0.125
    assert settings_map.object_look(obj) == ObjectLook(
        base_color=(0.5, 0.25, 0.125), primary_tint=(1.0, 0.5, 0.5), secondary_tint=(0.5, 1.0, 1.0),
        primary_shift=-0.25, primary_exponent=64.0, primary_strength=0.5, secondary_shift=0.125,
        secondary_exponent=8.0, secondary_strength=0.0, min_width_px=1.5, lod="volume", lod_raster_px=800.0,
        lod_strands_per_px=12.0, lod_min_share=0.125,
        lod_volume_px=100.0, volume_resolution=128, shadows=False)
    p.lod_volume_px = 900.0
    with pytest.raises(HairError, match=r"object 'Hair': ObjectLook.lod_volume_px must be >= 0 and below"):
        settings_map.object_look(obj)


# ---- headless renders ------------------------------------------------------------------------

def _save_scene(scene, path):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.0, -1.2, 0.0), (math.radians(90.0), 0.0, 0.0)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(40.0), math.radians(20.0), math.radians(30.0))
    bpy.context.view_layer.update()
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)


def test_a_blend_renders_headless_in_its_own_settings(scene, tmp_path):
    hair, off = hair_object("Hair"), hair_object("Off", dx=0.25, colour=True)
    base = (0.1, 0.6, 0.2)
    p = hair.hair_preview
    p.base_color, p.primary_strength, p.secondary_strength, p.lod = base, 0.0, 0.0, "RASTER"
    off.hair_preview.enabled = False
    blend, exr, report = tmp_path / "look.blend", tmp_path / "f.exr", tmp_path / "r.json"
    _save_scene(scene, blend)
    res = run_cli("render", blend, "--out", exr, "--report", report, "--width", 96, "--height", 64)
    assert res.returncode == 0, res.stderr
    channels = read_exr(str(exr))
    rendered = np.stack([channels[c] for c in "RGBA"], axis=-1)
    r = json.loads(report.read_text())
    assert [o["name"] for o in r["objects"]] == ["Hair"] and r["objects"][0]["lod"] == "raster"

    depsgraph = bpy.context.evaluated_depsgraph_get()
    strands = hair_export.object_strands(hair, depsgraph)
    view = camera_view(scene, scene.camera, 96, 64, depsgraph)
    lights = scene_lights(scene, depsgraph, np.mean(strands.bbox(), axis=0))
    look = ObjectLook(base_color=base, primary_strength=0.0, secondary_strength=0.0, lod="raster")
    direct = render_frame([HairObject("Hair", strands, look=look)], view, lights, Settings(lod="auto"))
    assert np.array_equal(rendered, direct.color)
    lit = rendered[..., 3] > 0.2
    assert lit.sum() > 50
    # deferred fragment-list nodes hold the colour as sqrt in 11 bits: the ratio of (0.1, 0.6) to 2.2e-3
    assert np.allclose(rendered[..., 1][lit] / rendered[..., 0][lit], base[1] / base[0], rtol=3e-3), \
        "no highlight: every pixel is the base colour times (white) light"
    shiny = render_frame([HairObject("Hair", strands, look=ObjectLook(base_color=base, lod="raster"))],
                         view, lights, Settings(lod="auto"))
    assert not np.allclose(shiny.color[..., 1][lit] / shiny.color[..., 0][lit], base[1] / base[0], rtol=1e-2)

    hair.hair_preview.enabled = False
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    res = run_cli("render", blend, "--out", exr)
    assert res.returncode == 2 and "no hair object has its preview on" in res.stderr


# ---- the panel -------------------------------------------------------------------------------

class RecordingLayout:
    """Enough of a UILayout to draw a panel headless: each call must be a UILayout function
    with its own keywords; each drawn property must be one the data has."""

    def __init__(self, drawn):
        self.drawn = drawn
        self.use_property_split = self.use_property_decorate = False
        self.active = self.enabled = True

    def __getattr__(self, name):
        function = bpy.types.UILayout.bl_rna.functions.get(name)
        assert function is not None, f"UILayout has no {name}()"
        known = {p.identifier for p in function.parameters}

        def call(*args, **kwargs):
            assert set(kwargs) <= known, (name, set(kwargs) - known)
            if name in ("prop", "prop_search"):
                data, prop = args[:2]
                assert prop in data.bl_rna.properties, prop
                if name == "prop_search":
                    assert args[3] in args[2].bl_rna.properties, args[3]
                self.drawn.append(prop)
            return RecordingLayout(self.drawn)
        return call


def draw(cls, context, header=False) -> list:
    drawn = []
    fake = type("PanelSelf", (), {"layout": RecordingLayout(drawn), "draw_settings": cls.__dict__.get("draw_settings")})()
    (cls.draw_header if header else cls.draw)(fake, context)
    return drawn


def test_panel_is_a_sidebar_tab_that_draws_every_setting(monkeypatch):
    hair = build_demo_scene(2000, 8)
    scene = bpy.context.scene
    context = SimpleNamespace(scene=scene, active_object=hair)
    main = bpy.types.HAIRPREVIEW_PT_main
    assert (main.bl_space_type, main.bl_region_type, main.bl_category) == ("VIEW_3D", "UI", "Hair Preview")
    subs = panel.classes[1:]
    assert [c.bl_label for c in subs] == ["Shading", "Shadows & AO", "Level of Detail", "Blending", "Simulation"]
    assert all(c.bl_parent_id == "HAIRPREVIEW_PT_main" and c.is_registered for c in subs)
    assert all(c.poll(context) for c in subs)
    on_mesh = SimpleNamespace(scene=scene, active_object=scene.objects["Scalp"])
    assert not any(c.poll(on_mesh) for c in subs)

    calls = []
    monkeypatch.setattr(panel, "draw_status", lambda layout, ctx: calls.append(("status", ctx)))
    monkeypatch.setattr(panel, "draw_stats", lambda layout, ctx: calls.append(("stats", ctx)))
    on_hair = draw(main, context)
    drawn = draw(main, context, header=True) + on_hair
    for cls in subs:
        drawn += draw(cls, context) + (draw(cls, context, header=True) if "draw_header" in cls.__dict__ else [])
    drawn += [p for p in draw(main, on_mesh) if p not in on_hair]       # a mesh: its collider switch
    every = [p.identifier for g in GROUPS for p in settings_of(g)]
    assert sorted(drawn) == sorted(every), "each setting drawn once"
    assert calls == [("status", context), ("status", on_mesh)], "statistics are off by default"
    scene.hair_preview.show_stats = True
    draw(main, context)
    assert calls[2:] == [("status", context), ("stats", context)]


def test_register_and_unregister_leave_nothing_behind():
    hair_preview.unregister()
    try:
        assert not hasattr(bpy.types.Scene, "hair_preview") and not hasattr(bpy.types.Object, "hair_preview")
        assert not any(c.is_registered for c in panel.classes + GROUPS)
    finally:
        hair_preview.register()
    assert all(c.is_registered for c in panel.classes + GROUPS)
    assert bpy.types.Scene.bl_rna.properties["hair_preview"].fixed_type.identifier == "HairPreviewSceneSettings"
