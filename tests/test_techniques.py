"""The OIT technique registry (addon/render/techniques) and the frame graph's decide functions,
called directly on hand-made plans: which passes run, which are left out and why.

A do-nothing technique registered here (nothing else edited) shows up in Settings validation,
the CLI's choices, the Blender-free quality sweep, the renderer's mode choice and the frame
graph's plan."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hair_preview.addon.gpu.gl_context import TIER_33, TIER_43
from hair_preview.addon.render import techniques
from hair_preview.addon.render.frame_graph import (FramePlan, PassSpec, default_passes, left_out, run_passes,
                                                   technique_decide)
from hair_preview.addon.render.lod import LodChoice
from hair_preview.addon.render.strand_mode import frame_mode
from hair_preview.addon.render.settings import Settings, SettingsError

SHIPPED = ("lists", "shortcut", "opaque")
PASSES_OF = {"lists": ("strand_fragment_lists", "fragment_list_resolve"),
             "shortcut": ("shortcut_nearest_depths", "shortcut_shaded_accumulation", "shortcut_resolve"),
             "opaque": ("opaque_strands",)}


class NoopPass:
    """A pass that draws nothing."""
    runs = []

    def __init__(self, gpu, tier):
        self.tier = tier           # it owns no GPU resources

    def kept(self, frame, obj=None):
        return None

    def run(self, frame, obj=None):
        NoopPass.runs.append(frame)

    def release(self):
        """Nothing to release: it made nothing."""


# A module-like object: the interface is all a technique is.
NOTHING = SimpleNamespace(TECHNIQUE=techniques.Technique(
    name="nothing", mode="nothing", label="Nothing", description="draws no strands (a test's technique)",
    drawn_by="nothing draws the strands", chosen=lambda why, settings: f"{why}: nothing drawn",
    passes=(PassSpec("nothing_at_all", lambda plan: (True, "does nothing"), lambda g, t, p: NoopPass(g, t)),),
    runs_on=lambda tier: tier.compute, missing="compute shaders (a test's need)",
    storage_bytes=lambda settings, w, h: 0, reports=(),
    sweep=lambda settings, quick: [("nothing_knob", "nothing", {"oit_technique": "nothing"})]))


@pytest.fixture
def nothing():
    techniques.register(NOTHING.TECHNIQUE)
    try:
        yield NOTHING.TECHNIQUE
    finally:
        techniques.unregister("nothing")


# ---- hand-made plans ------------------------------------------------------------------------

def _object(name="hair", lod="raster", transparency=None, shadows=True):
    strands = SimpleNamespace(transparency=transparency, strand_count=10)
    state = SimpleNamespace(memo=lambda key, token, make: make())
    return SimpleNamespace(name=name, strands=strands, state=state, token=None,
                           lod=LodChoice(name, lod, 100.0, 1.0, f"{lod} by test"),
                           look=SimpleNamespace(shadows=shadows))


def plan(mode="fragment_lists", reason="because", settings=None, tier=TIER_43, raster=None, volume=(),
         lights=(), shadow_lights=(), host=False) -> FramePlan:
    raster = [_object()] if raster is None else list(raster)
    lights = list(lights)
    return FramePlan(view=None, lights=lights, shaded_lights=lights, shadow_lights=list(shadow_lights),
                     settings=settings or Settings(), tier=tier, context_tier=tier, mode=mode, mode_reason=reason,
                     raster=raster, volume=list(volume), objects=raster + list(volume), host=host)


def decisions(p: FramePlan, passes=None, only=None) -> dict:
    """name -> (ran, reason) of every pass of the default graph (``only``: those named; per-object
    passes: for the first such object)."""
    out = {}
    for spec in passes or default_passes():
        if only is not None and spec.name not in only:
            continue
        if spec.over == "frame":
            out[spec.name] = spec.decide(p)
        else:
            objects = p.raster if spec.over == "raster" else p.volume
            out[spec.name] = spec.decide(p, objects[0] if objects else None)
    return out


# ---- the registry ---------------------------------------------------------------------------

def test_the_shipped_techniques_are_registered_in_order():
    assert techniques.names() == SHIPPED
    assert techniques.fallback().name == "opaque"
    assert [t.blender_id for t in techniques.REGISTRY.values()] == ["LISTS", "SHORTCUT", None]
    assert [i[0] for i in techniques.blender_items()] == ["LISTS", "SHORTCUT"]
    assert techniques.from_blender("SHORTCUT") == "shortcut"
    for name, passes in PASSES_OF.items():
        assert tuple(s.name for s in techniques.get(name).passes) == passes


def test_the_default_graph_keeps_its_pass_order():
    assert [s.name for s in default_passes()] == [
        "light_depth_maps", "mesh_light_depth", "mesh_surfaces", "ambient_occlusion", "opaque_strands",
        "strand_fragment_lists", "fragment_list_resolve",
        "shortcut_nearest_depths", "shortcut_shaded_accumulation", "shortcut_resolve", "voxelize",
        "volume_raymarch", "lod_composite"]
    assert default_passes() is default_passes()


def test_storage_for_a_view():
    s = Settings(node_budget_bytes=1 << 20, shortcut_layers=4)
    assert techniques.get("opaque").storage_bytes(s, 64, 32) == 0
    assert techniques.get("lists").storage_bytes(s, 64, 32) == 64 * 32 * 4 + (1 << 20)
    assert techniques.get("shortcut").storage_bytes(s, 64, 64) == 64 * 64 * (4 * (4 + 2) + 56)


def test_registering_checks_names_and_modes(nothing):
    with pytest.raises(ValueError, match="taken"):
        techniques.register(techniques.Technique(name="again", mode="nothing", label="", description="",
                                                 drawn_by="", chosen=lambda w, s: ""))
    with pytest.raises(ValueError, match="other than 'none'"):
        techniques.register(techniques.Technique(name="none", mode="x", label="", description="",
                                                 drawn_by="", chosen=lambda w, s: ""))


def test_a_registered_technique_appears_everywhere_nothing_else_edited(nothing):
    # Settings validation
    assert Settings(oit_technique="nothing").oit_technique == "nothing"
    with pytest.raises(SettingsError, match="lists, shortcut, opaque or nothing"):
        Settings(oit_technique="weighted")
    # the CLI's choices, the new flag and the old one
    from hair_preview.addon import cli
    for flag in ("--oit-technique", "--transparency"):
        args = cli.build_parser().parse_args(["render", "x.hair", "--out", "f.exr", flag, "nothing"])
        assert args.oit_technique == "nothing"
    assert "nothing" in list(cli.OIT_CHOICES)
    # the quality report's sweep
    from hair_preview.addon.jobs.quality_report import knob_sweep
    configs = knob_sweep(Settings(), quick=True)
    assert [c.label for c in configs if c.knob == "oit_technique"] == ["shortcut", "opaque", "nothing"]
    assert any(c.knob == "nothing_knob" for c in configs)
    # the renderer's mode choice, with its tiers
    notes = []
    assert frame_mode([_object()], TIER_43, Settings(oit_technique="nothing"), notes) == ("nothing",
                                                                                    "coverage AA: nothing drawn")
    mode, reason = frame_mode([_object()], TIER_33, Settings(oit_technique="nothing"), notes)
    assert mode == "opaque" and "has no compute shaders (a test's need)" in reason and notes == [reason]
    # the frame graph: its pass is in the plan, between the shipped techniques' and the volume's
    names = [s.name for s in default_passes()]
    assert names.index("nothing_at_all") == names.index("shortcut_resolve") + 1
    d = decisions(plan("nothing", "coverage AA: nothing drawn"))
    assert d["nothing_at_all"] == (True, "does nothing")
    for name in sum(PASSES_OF.values(), ()):
        assert d[name] == (False, "left out: nothing draws the strands: coverage AA: nothing drawn"), name
    d = decisions(plan("shortcut", "ShortCut's reason"))
    assert d["nothing_at_all"] == (False, "left out: ShortCut draws the strands: ShortCut's reason")
    # ... and runs through run_passes
    NoopPass.runs.clear()
    timers = SimpleNamespace(measure=lambda name, fn: (fn(), 0.0)[1])
    p = plan("nothing", "r", settings=Settings(keep_outputs=False))
    records = run_passes(default_passes(), p, "FRAME", lambda spec, plan: spec.create(None, plan.tier, plan), timers)
    ran = [r["name"] for r in records if r["ran"]]
    assert "nothing_at_all" in ran and not set(ran) & set(sum(PASSES_OF.values(), ()))
    assert NoopPass.runs == ["FRAME"]


def test_unregistered_it_is_gone(nothing):
    techniques.unregister("nothing")
    assert "nothing_at_all" not in [s.name for s in default_passes()]
    with pytest.raises(SettingsError):
        Settings(oit_technique="nothing")
    techniques.register(nothing)


def test_a_registered_technique_draws_in_a_real_frame(nothing, gpu):
    from hair_preview.addon.render import Renderer
    from test_render_frame import FAST, framed, sphere_hair
    renderer = Renderer(gpu)
    hair = sphere_hair(strands=60, seed=40)
    f = renderer.render(hair, framed(hair, 32), [], Settings(oit_technique="nothing", **FAST), read=("color",))
    p = {r["name"]: r for r in f.report["passes"]}
    assert f.report["mode"] == "nothing" and p["nothing_at_all"]["ran"]
    assert not any(p[n]["ran"] for n in sum(PASSES_OF.values(), ()))
    assert not np.any(f.color)                 # it drew nothing
    renderer.release()


# ---- the decide functions, one by one -------------------------------------------------------

@pytest.mark.parametrize("mode,drawer,reason_word", [("fragment_lists", "lists", "fragment lists"),
                                                     ("shortcut", "shortcut", "ShortCut"),
                                                     ("opaque", "opaque", "opaque strands")])
def test_exactly_the_drawing_techniques_passes_run(mode, drawer, reason_word):
    d = decisions(plan(mode, "the plan's reason"))
    for name, passes in PASSES_OF.items():
        for p in passes:
            ran, reason = d[p]
            assert ran == (name == drawer), p
            if name != drawer:
                assert reason == f"left out: {techniques.get(drawer).drawn_by}: the plan's reason"
                assert reason_word in reason
    if drawer != "shortcut":      # the first pass of lists and opaque reports the plan's reason
        assert d[PASSES_OF[drawer][0]] == (True, "the plan's reason")


def test_the_techniques_own_reasons():
    d = decisions(plan("fragment_lists", settings=Settings(sorted_fragments=12)))
    assert d["fragment_list_resolve"] == (True, "sort the 12 nearest fragments per pixel, blend the rest")
    d = decisions(plan("shortcut", settings=Settings(oit_technique="shortcut", shortcut_layers=3)))
    assert d["shortcut_nearest_depths"][1].startswith("the 3 nearest depths per pixel")
    assert d["shortcut_shaded_accumulation"][1].startswith("a depth-test gate at the 3rd depth")
    assert d["shortcut_resolve"][1].startswith("the 3 near layers")


def test_no_strands_leaves_every_strand_pass_out():
    p = plan("none", "no strands", raster=[])
    d = decisions(p)
    for name in sum(PASSES_OF.values(), ()):
        assert d[name] == (False, "no strands"), name
    assert left_out(p) == "no strands"
    assert d["light_depth_maps"] == (False, "no strands to shadow")
    assert d["ambient_occlusion"] == (False, "ambient occlusion not asked")
    assert d["voxelize"] == (False, "no hair objects") and d["volume_raymarch"] == (False, "no hair objects")
    assert d["lod_composite"] == (False, "left out: one layer, nothing to composite (read as drawn)")


def test_technique_decide_wraps_any_decision():
    tech = techniques.get("lists")
    decide = technique_decide(tech, lambda plan: (True, "mine"))
    assert decide(plan("fragment_lists")) == (True, "mine")
    assert decide(plan("opaque", "why not")) == (False, "left out: opaque strands: why not")
    assert decide(plan("someone_else", "r")) == (False, "left out: mode someone_else: r")
    assert decide.technique == "lists"


def test_light_depth_decisions():
    sun = SimpleNamespace(kind="sun")
    assert decisions(plan())["light_depth_maps"] == (False, "no lights: nothing casts a shadow")
    d = decisions(plan(lights=[sun], settings=Settings(shadows=False)))
    assert d["light_depth_maps"] == (False, "shadows turned off in Settings")
    assert decisions(plan(lights=[sun]))["light_depth_maps"] == (False, "no light casts shadows")
    d = decisions(plan(lights=[sun], shadow_lights=[0], raster=[_object(shadows=False)]))
    assert d["light_depth_maps"] == (False, "no raster object's look casts shadows")
    ran, reason = decisions(plan(lights=[sun], shadow_lights=[0], settings=Settings(shadow_map_size=512)))[
        "light_depth_maps"]
    assert ran and reason == "ADSM depth map for 1 light(s) (sun), 512x512 each"


def test_ambient_occlusion_decisions():
    d = decisions(plan(settings=Settings(ambient_occlusion=True, ao_resolution=64)))
    assert d["ambient_occlusion"] == (True, "local AO from a 64\u00b3 strand density grid")
    d = decisions(plan(settings=Settings(ambient_occlusion=True), tier=TIER_33))
    assert d["ambient_occlusion"][0] and "on the CPU (tier 3.3 has no compute)" in d["ambient_occlusion"][1]
    d = decisions(plan(settings=Settings(ambient_occlusion=True), raster=[]))
    assert d["ambient_occlusion"] == (False, "no strands to occlude")


def test_volume_and_composite_decisions():
    d = decisions(plan())
    assert d["voxelize"] == (False, "every object drew raster (raster by test)")
    blend = _object("far", lod="blend")
    blend.lod = LodChoice("far", "blend", 30.0, 0.25, "band")
    p = plan(raster=[blend], volume=[blend])
    p.objects = [blend]
    d = decisions(p, only=("volume_raymarch", "lod_composite"))
    assert d["volume_raymarch"] == (True, "isosurface march with min/max mip empty-space skipping, in the pixels "
                                          "its strands leave (0.25 raster)")
    assert d["lod_composite"] == (True, "depth-sorted over of the strand and volume layers")
    d = decisions(plan(settings=Settings(volume_empty_space_skipping=False), raster=[blend], volume=[blend]),
                  only=("volume_raymarch",))
    assert d["volume_raymarch"][1].startswith("isosurface march brute force")
    d = decisions(plan(host=True))
    assert d["lod_composite"] == (True, "depth-sorted over of 1 layer(s) onto the host's framebuffer, depth-tested")
