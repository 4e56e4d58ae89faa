"""The viewport overlay's bookkeeping, headless in the bpy module (viewport.py, live_updates.py,
offscreen.py): which objects it draws, the versions depsgraph updates give them, GPU state
forgotten with deleted objects, the handlers registration leaves, the one-line reasons when
nothing can draw, the pacing between navigation and full quality, and the parts of both paths
that run without a window -- the attached path into a host framebuffer of an EGL context, the
offscreen path's render thread, and the host composite's display encoding.

A background bpy cannot draw through the gpu module; the real windows are
tests/window/overlay_check.py's."""
import contextlib
import ctypes
import sys

import bpy
import moderngl
import numpy as np
import pytest

import hair_preview
from hair_preview.addon.blender import attached, hair_io, live_updates, offscreen, viewport, viewport_meshes
from hair_preview.addon.gpu import gl_context, gl_state
from hair_preview.addon.render import HostTarget, Light, Renderer, Settings, View
from hair_preview.addon.render.passes.lod_composite import depth_projection
from hair_preview.addon.strands import StrandSet
from test_render_frame import sphere_hair

SIZE = 48
OPAQUE = Settings(opaque=True, coverage_aa=False, shadow_map_size=128)
TRACKER = live_updates.TRACKER


pytestmark = pytest.mark.usefixtures("addon")


@pytest.fixture
def scene(empty_scene):
    TRACKER.clear()
    yield empty_scene
    TRACKER.clear()


def add_hair(name="Hair", strands=60, seed=3, offset=(0.0, 0.0, 0.0)):
    hair = sphere_hair(strands, points=6, seed=seed)
    moved = StrandSet(points=hair.points + np.float32(offset), offsets=hair.offsets, thickness=hair.thickness)
    obj = hair_io.add_curves_object(moved, name)
    obj.hair_preview.lod = "RASTER"      # strands at the tests' small sizes (auto would raymarch)
    return obj


def settle():
    """Evaluate the depsgraph: Blender posts the updates to the handlers."""
    bpy.context.evaluated_depsgraph_get().update()


def move_points(obj, offset):
    curves = obj.data
    positions = np.empty(len(curves.points) * 3, np.float32)
    curves.attributes["position"].data.foreach_get("vector", positions)
    positions.reshape(-1, 3)[:] += np.float32(offset)
    curves.attributes["position"].data.foreach_set("vector", positions)
    curves.update_tag()
    settle()


def record_of(obj):
    return TRACKER.strands(obj, bpy.context.evaluated_depsgraph_get())


def inputs_for(scene, size=SIZE):
    view = View.look_at((0.0, -0.6, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0, size, size, 0.05, 5.0)
    return viewport.FrameInputs(scene, bpy.context.view_layer, None, bpy.context.evaluated_depsgraph_get(),
                                view.view_matrix, view.projection, (0, 0, size, size))


class HeadlessPath:
    """A session path with a real Renderer in the test's EGL context, drawing into the
    renderer's own target (the gpu module cannot draw in a background bpy)."""

    name = "headless"

    def __init__(self, gpu):
        self.renderer = Renderer(gpu)
        self.reports = []
        self.forgotten = []

    def describe(self):
        return "headless"

    def draw(self, hair, view, lights, settings, display, key, viewport_rect, region=0, meshes=(), background=False):
        settings = settings.replace(shadow_map_size=128, meshes_in_image=False)   # the host draws them
        report = self.renderer.render(hair, view, lights, settings, meshes=meshes).report
        self.reports.append(report)
        return report

    def forget(self, key):
        self.forgotten.append(key)
        self.renderer.forget(key)

    def release(self, gl=True):
        self.renderer.release()


# ---- which objects draw ----------------------------------------------------------------------

def test_visible_hair_objects_follow_blender_visibility_and_the_preview_switch(scene):
    shown, hidden, disabled, off = (add_hair(n) for n in ("Shown", "Hidden", "Disabled", "Off"))
    hidden.hide_set(True)
    disabled.hide_viewport = True
    off.hair_preview.enabled = False
    excluded = bpy.data.collections.new("Excluded")
    scene.collection.children.link(excluded)
    outside = add_hair("Outside")
    scene.collection.objects.unlink(outside)
    excluded.objects.link(outside)
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True
    bpy.ops.mesh.primitive_cube_add()
    names = [o.name for o in viewport.visible_hair_objects(scene, bpy.context.view_layer)]
    assert names == ["Shown"]
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = False
    hidden.hide_set(False)
    names = {o.name for o in viewport.visible_hair_objects(scene, bpy.context.view_layer)}
    assert names == {"Shown", "Hidden", "Outside"}


def test_particle_hair_draws_only_while_its_system_shows_in_the_viewport(scene):
    bpy.ops.mesh.primitive_plane_add()
    emitter = bpy.context.active_object
    modifier = emitter.modifiers.new("fur", "PARTICLE_SYSTEM")
    modifier.particle_system.settings.type = "HAIR"
    assert viewport.visible_hair_objects(scene, bpy.context.view_layer) == [emitter]
    modifier.show_viewport = False
    assert viewport.visible_hair_objects(scene, bpy.context.view_layer) == []


# ---- versions from depsgraph updates ---------------------------------------------------------

def test_moving_points_bumps_positions_version_and_topology_bumps_version(scene):
    obj = add_hair()
    first = record_of(obj)
    assert (first.version, first.positions_version, first.conversions) == (1, 0, 1)
    assert record_of(obj).conversions == 1, "no update, no conversion"
    move_points(obj, (0.01, 0.0, 0.0))
    assert (record_of(obj).version, record_of(obj).positions_version) == (1, 1)
    obj.location.z += 0.1            # a transform moves the world-space points too
    settle()
    assert (record_of(obj).version, record_of(obj).positions_version) == (1, 2)
    curves = obj.data
    curves.add_curves([4])
    positions = np.empty(len(curves.points) * 3, np.float32)
    curves.attributes["position"].data.foreach_get("vector", positions)
    positions[-12:] = np.linspace(0.0, 0.1, 12)
    curves.attributes["position"].data.foreach_set("vector", positions)
    curves.update_tag()
    settle()
    record = record_of(obj)
    assert (record.version, record.positions_version) == (2, 0)
    assert record.strands.strand_count == 61 and record.conversions == 4


def test_an_attribute_change_bumps_version_and_a_no_op_update_bumps_nothing(scene):
    obj = add_hair()
    record_of(obj)
    radius = obj.data.attributes["radius"]
    values = np.empty(len(radius.data), np.float32)
    radius.data.foreach_get("value", values)
    radius.data.foreach_set("value", values * 2.0)
    obj.data.update_tag()
    settle()
    assert (record_of(obj).version, record_of(obj).positions_version) == (2, 0)
    obj.data.update_tag()            # tagged, nothing changed: converted, no version moves
    settle()
    record = record_of(obj)
    assert (record.version, record.positions_version, record.conversions) == (2, 0, 3)


def test_a_conversion_error_is_remembered_until_the_object_changes(scene):
    obj = add_hair()
    positions = np.empty(len(obj.data.points) * 3, np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", positions)
    positions[0] = np.nan
    obj.data.attributes["position"].data.foreach_set("vector", positions)
    obj.data.update_tag()
    settle()
    record = record_of(obj)
    assert record.error and "Hair" in record.error and record.strands is None
    assert record_of(obj).conversions == 1
    move_points(obj, (0.0, 0.0, 0.0))   # marked again: converted again (and still broken)
    assert record_of(obj).conversions == 2


def test_playback_moves_an_animated_object_and_leaves_a_still_one(scene):
    moving, still = add_hair("Moving"), add_hair("Still", seed=5)
    moving.location.x = 0.0
    moving.keyframe_insert("location", frame=1)
    moving.location.x = 0.2
    moving.keyframe_insert("location", frame=10)
    scene.frame_set(1)
    for obj in (moving, still):
        record_of(obj)
    scene.frame_set(5)               # frame_change_post: what the new frame moved
    assert (record_of(moving).version, record_of(moving).positions_version) == (1, 1)
    assert record_of(still).conversions == 1


def test_a_geometry_nodes_change_moves_the_points(scene):
    obj = add_hair()
    group = bpy.data.node_groups.new("Shift", "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inputs, outputs = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    transform = group.nodes.new("GeometryNodeTransform")
    group.links.new(inputs.outputs[0], transform.inputs["Geometry"])
    group.links.new(transform.outputs[0], outputs.inputs[0])
    obj.modifiers.new("shift", "NODES").node_group = group
    settle()
    first = record_of(obj)
    versions, top = (first.version, first.positions_version), float(first.strands.bbox()[1][2])
    transform.inputs["Translation"].default_value = (0.0, 0.0, 0.05)
    settle()
    record = record_of(obj)
    assert (record.version, record.positions_version) == (versions[0], versions[1] + 1)
    assert record.strands.bbox()[1][2] == pytest.approx(top + 0.05, abs=1e-5)


def test_undo_marks_every_object(scene):
    obj = add_hair()
    record_of(obj)
    live_updates._on_undo()
    assert record_of(obj).conversions == 2


# ---- the session: drawing, forgetting, failing -----------------------------------------------

def test_a_deleted_object_releases_its_gpu_state(scene, gpu):
    keep, gone = add_hair("Keep"), add_hair("Gone", seed=4, offset=(0.05, 0.0, 0.0))
    path = HeadlessPath(gpu)
    session = viewport.Session(opener=lambda: path)
    try:
        session.draw(inputs_for(scene))
        assert {o["name"]: o["gpu_state"] for o in session.report["objects"]} == {"Keep": "built", "Gone": "built"}
        assert set(path.renderer._states) == {"Keep", "Gone"}
        bpy.data.objects.remove(gone)
        settle()
        assert "Gone" not in TRACKER.records
        session.draw(inputs_for(scene))
        assert path.forgotten == ["Gone"] and set(path.renderer._states) == {"Keep"}
        assert [o["gpu_state"] for o in session.report["objects"]] == ["reused"]
        add_hair("Gone", seed=4)
        session.draw(inputs_for(scene))
        assert {o["name"]: o["gpu_state"] for o in session.report["objects"]}["Gone"] == "built"
    finally:
        session.release()


def test_the_viewport_gives_the_meshes_near_the_hair_only_when_asked_and_rereads_them_on_a_change(scene, gpu):
    add_hair()
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.09, location=(0.0, 0.0, 0.0))
    head = bpy.context.active_object
    head.name = "Head"
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(50.0, 0.0, 0.0))
    bpy.context.active_object.name = "Far"
    settle()
    path = HeadlessPath(gpu)
    session = viewport.Session(opener=lambda: path)
    try:
        session.draw(inputs_for(scene))
        assert session.report["meshes"] == []                           # off by default
        scene.hair_preview.viewport_meshes = True
        session.draw(inputs_for(scene))
        assert [(m["name"], m["gpu_state"]) for m in session.report["meshes"]] == [("Head", "built")]
        assert {p["name"]: p["ran"] for p in session.report["passes"]}["mesh_surfaces"]
        session.draw(inputs_for(scene))
        assert session.report["meshes"][0]["gpu_state"] == "reused"            # its version held
        before = viewport_meshes.MESHES.version
        head.location.x += 0.01
        settle()
        assert viewport_meshes.MESHES.version > before                  # a moved mesh is read again
        session.draw(inputs_for(scene))
        assert session.report["meshes"][0]["gpu_state"] == "rebuilt"
    finally:
        session.release()


def test_the_session_reports_path_quality_and_status(scene, gpu):
    add_hair()
    path = HeadlessPath(gpu)
    session = viewport.Session(opener=lambda: path)
    try:
        session.draw(inputs_for(scene))
        report = session.report
        assert (report["path"], report["quality"]) == ("headless", "full quality")
        assert report["strands"] == 60 and report["colour"] == "AgX approximated by Standard (sRGB)"
        assert session.status.startswith("headless · tier ") and "colour: AgX approximated" in session.status
        lines = viewport.stats_lines(report)
        assert lines[1].startswith("60 strands, 300 segments") and "Hair: strands, 57 px, built" in lines
        moved = inputs_for(scene)
        moved.view_matrix = moved.view_matrix.copy()
        moved.view_matrix[0, 3] += 0.01
        session.draw(moved)
        assert session.report["quality"] == "navigation" and session.report["mode"] == "opaque"
        scene.hair_preview.enabled = False
        session.draw(moved)
        assert session.status == "off: Hair Preview is off in this scene"
    finally:
        session.release()


def test_two_views_of_one_window_pace_apart(scene, gpu):
    add_hair()
    path = HeadlessPath(gpu)
    session = viewport.Session(opener=lambda: path)
    front, side = inputs_for(scene), inputs_for(scene, size=SIZE + 8)
    side.region = 2
    session.draw(front)
    TRACKER.changed_at = float("-inf")     # adding the hair was an edit: rested now
    try:
        for _ in range(2):
            for inputs in (front, side):
                session.draw(inputs)
                assert session.report["quality"] == "full quality"
    finally:
        session.release()


def test_nothing_visible_says_so_without_opening_a_path(scene):
    opened = []
    session = viewport.Session(opener=lambda: opened.append(1))
    session.draw(inputs_for(scene))
    assert session.status == "nothing to draw: no visible hair object has its preview on" and not opened


def test_without_moderngl_the_status_says_so_and_nothing_raises(scene, monkeypatch):
    add_hair()
    monkeypatch.setitem(sys.modules, "moderngl", None)
    opened = []
    session = viewport.Session(opener=lambda: opened.append(1))
    for _ in range(2):
        session.draw(inputs_for(scene))
    assert session.status.startswith("off: moderngl is not installed (") and not opened


def test_a_failed_context_is_said_once_and_retried_when_the_settings_change(scene, monkeypatch, capsys):
    add_hair()
    calls = []

    def no_egl(require=430):
        calls.append(require)
        raise RuntimeError("no headless OpenGL 3.3+ context through EGL: EGL_NOT_INITIALIZED")
    monkeypatch.setattr(gl_context, "create_headless_context", no_egl)
    monkeypatch.setenv(viewport.OFFSCREEN_ENV, "1")
    session = viewport.Session()
    for _ in range(3):
        session.draw(inputs_for(scene))
    assert session.status == ("off: opening the preview failed: no headless OpenGL 3.3+ context through EGL: "
                              "EGL_NOT_INITIALIZED (retried when the settings change or a file loads)")
    assert len(calls) == 1 and capsys.readouterr().err.count("Hair Preview:") == 1
    scene.hair_preview.quality = "DRAFT"
    session.draw(inputs_for(scene))
    assert len(calls) == 2


def test_gl_below_3_3_is_the_reason_given(scene, monkeypatch):
    add_hair()

    class OldContext:
        version_code = 210
    monkeypatch.setattr(moderngl, "create_standalone_context", lambda **kw: OldContext())
    monkeypatch.setenv(viewport.OFFSCREEN_ENV, "1")
    session = viewport.Session()
    session.draw(inputs_for(scene))
    assert "OpenGL 2.1 is below 3.3" in session.status and session.status.startswith("off: opening the preview")


def test_attach_failing_falls_back_to_offscreen_and_both_reasons_are_given(scene, monkeypatch):
    add_hair()
    monkeypatch.setattr(viewport, "backend_type", lambda: "OPENGL")
    monkeypatch.delenv(viewport.OFFSCREEN_ENV, raising=False)

    def refuse(**kw):
        raise ValueError("Requested OpenGL version 330, got version 210")
    monkeypatch.setattr(moderngl, "create_context", refuse)
    monkeypatch.setattr(attached.gl_state, "preserved", contextlib.nullcontext)   # no GL context is current
    monkeypatch.setattr(attached, "DefaultLoader", lambda: None)                   # nor a window to find

    def no_egl(require=430):
        raise RuntimeError("no EGL display")
    monkeypatch.setattr(gl_context, "create_headless_context", no_egl)
    session = viewport.Session()
    session.draw(inputs_for(scene))
    assert ("attaching to Blender's OpenGL failed (Requested OpenGL version 330, got version 210) and so did a "
            "standalone EGL context (no EGL display)") in session.status


def test_opengl_before_4_2_takes_the_offscreen_path_unless_told_to_attach(scene, monkeypatch):
    """Blender 3.x cannot build the refined frame beside its OpenGL draw: offscreen, so the UI
    never waits for it; HAIR_PREVIEW_OFFSCREEN=0 attaches there all the same."""
    monkeypatch.setattr(viewport, "backend_type", lambda: "OPENGL")
    monkeypatch.setattr(viewport.compat, "builds_beside_opengl", lambda: False)
    monkeypatch.setattr(offscreen.OffscreenPath, "__init__", lambda self, reason: setattr(self, "reason", reason))
    monkeypatch.setattr(attached.AttachedPath, "__init__", lambda self: None)
    monkeypatch.delenv(viewport.OFFSCREEN_ENV, raising=False)
    path = viewport.open_path()
    assert isinstance(path, offscreen.OffscreenPath) and "cannot build refined frames beside" in path.reason
    monkeypatch.setenv(viewport.OFFSCREEN_ENV, "0")
    assert isinstance(viewport.open_path(), attached.AttachedPath)
    monkeypatch.delenv(viewport.OFFSCREEN_ENV, raising=False)

    tries = []

    def no_egl(self, reason):
        tries.append(reason)
        raise RuntimeError("no EGL display")
    monkeypatch.setattr(offscreen.OffscreenPath, "__init__", no_egl)
    assert isinstance(viewport.open_path(), attached.AttachedPath) and len(tries) == 1, \
        "attached when EGL fails, EGL tried once"
    monkeypatch.setattr(attached.AttachedPath, "__init__", lambda self: no_egl(self, ""))
    with pytest.raises(viewport.PreviewUnavailable, match=r"EGL context failed \(no EGL display\) and so did "):
        viewport.open_path()
    monkeypatch.setattr(viewport.compat, "builds_beside_opengl", lambda: True)
    monkeypatch.setattr(attached.AttachedPath, "__init__", lambda self: None)
    assert isinstance(viewport.open_path(), attached.AttachedPath), "4.2 on: attached"


# ---- pacing ----------------------------------------------------------------------------------

def test_the_pacer_draws_navigation_while_moving_and_full_after_resting():
    pacer = viewport.Pacer(rest=0.3)
    never = float("-inf")
    assert not pacer.navigating("a", (1,), False, never, 10.0), "the first frame is full"
    assert not pacer.navigating("a", (1,), False, never, 10.1)
    assert pacer.navigating("b", (1,), False, never, 10.2), "the view moved"
    assert pacer.navigating("b", (1,), False, never, 10.4) and pacer.owes_full
    assert not pacer.navigating("b", (1,), False, never, 10.6) and not pacer.owes_full
    assert pacer.navigating("b", (2,), False, never, 11.0), "the hair moved"
    assert pacer.navigating("b", (2,), True, never, 12.0), "playback"
    assert pacer.navigating("b", (2,), False, 12.5, 12.6), "an edit or a light changed"
    assert pacer.remaining(12.6, 12.5) == pytest.approx(0.2)


def test_a_rested_view_refines_to_the_calibrated_share_then_every_strand():
    pacer = viewport.Pacer(rest=0.3)
    never = float("-inf")
    assert pacer.settled_stage(never) == "refine" and pacer.settled_stage(never) == "full"
    pacer.navigating("a", (1,), False, never, 10.0)
    pacer.navigating("b", (1,), False, never, 10.1)
    assert pacer.settled_stage(never) == "refine", "a move owes a refined frame again"
    assert pacer.settled_stage(12.0) == "refine", "and so does an edit"
    assert pacer.settled_stage(12.0) == "full"


def test_the_navigation_budget_scales_the_share_by_the_cost_per_segment():
    from hair_preview.addon.blender.pacing import MIN_SCALE, NavigationBudget
    budget = NavigationBudget(30.0)
    assert budget.scale() == 1.0, "nothing measured yet"
    budget.note(120.0, 40000, 1.0)                 # 3 us a segment: 10000 segments fit 30 ms
    assert budget.scale() == pytest.approx(0.25)
    budget.note(30.0, 10000, 0.25)                 # the budget met: the scale holds
    assert budget.scale() == pytest.approx(0.25)
    budget.note(1e6, 100, 0.25)
    assert budget.scale() == MIN_SCALE
    budget.note(0.0, 0, 1.0)                       # a frame that drew nothing says nothing
    assert budget.scale() == MIN_SCALE


def test_a_thinned_object_refines_then_draws_every_strand(scene, gpu):
    obj = add_hair(strands=400)
    obj.hair_preview.lod, obj.hair_preview.lod_strands_per_px = "AUTO", 0.25    # thinned at this size
    obj.hair_preview.lod_volume_px, obj.hair_preview.lod_raster_px = 0.0, 1.0
    path = HeadlessPath(gpu)
    session = viewport.Session(opener=lambda: path)
    try:
        session.draw(inputs_for(scene))
        TRACKER.changed_at = float("-inf")     # adding the hair was an edit: rested now
        session.draw(inputs_for(scene))
        entry = session.report["objects"][0]
        assert session.report["quality"] == "refined (calibrated share)" and entry["tier"] == "thinned"
        pacer, = session.pacers.values()
        assert pacer.owes_final and bpy.app.timers.is_registered(viewport._settle)
        session.draw(inputs_for(scene))
        entry = session.report["objects"][0]
        assert session.report["quality"] == "full quality" and (entry["tier"], entry["share"]) == ("strands", 1.0)
        assert not pacer.owes_final and session.report["drawn_segments"] == session.report["segments"]
    finally:
        session.release()


def test_the_stats_and_the_lod_panel_name_each_objects_tier_and_share(scene):
    from hair_preview.addon.blender import panel
    thinned = {"name": "Hair", "lod": "raster", "tier": "thinned", "share": 0.125, "shadow_share": 1.0}
    assert viewport.object_tier(thinned) == "thinned 12% (shadows 100%)"
    assert viewport.object_tier(dict(thinned, lod="blend")) == "thinned 12% (shadows 100%)+volume band"
    assert viewport.object_tier({"lod": "volume", "tier": "volume"}) == "volume"
    obj = add_hair("Hair")
    assert panel.object_entry({"objects": [thinned]}, obj) is thinned
    assert panel.object_entry(None, obj) is None and panel.object_entry({"objects": []}, obj) is None


# ---- registration ----------------------------------------------------------------------------

def ours():
    found = []
    for name, handler in live_updates.HANDLERS + (("load_pre", viewport._release_on_load),):
        found += [name for h in getattr(bpy.app.handlers, name) if h is handler]
    return found


def test_register_and_unregister_leave_no_handlers_behind():
    assert viewport._HANDLE is not None and len(ours()) == len(live_updates.HANDLERS) + 1
    hair_preview.unregister()
    try:
        assert viewport._HANDLE is None and ours() == []
        assert not bpy.app.timers.is_registered(viewport._settle)
        assert viewport.status() == "off: the overlay is not registered"
    finally:
        hair_preview.register()
    assert viewport._HANDLE is not None and len(ours()) == len(live_updates.HANDLERS) + 1


def test_file_load_releases_every_session_and_record(scene, gpu):
    add_hair()
    path = HeadlessPath(gpu)
    released = []
    path.release = lambda gl=True: released.append(gl)
    session = viewport.session_for(None, opener=lambda: path)
    session.draw(inputs_for(scene))
    assert TRACKER.records
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert released == [True] and viewport._SESSIONS == {} and TRACKER.records == {}
    path.renderer.release()


# ---- the two paths' headless parts -----------------------------------------------------------

def _current_egl() -> int:
    get = ctypes.CDLL("libEGL.so.1").eglGetCurrentContext
    get.restype = ctypes.c_void_p
    return get() or 0


def test_the_render_thread_keeps_its_context_off_the_calling_thread(gpu):
    gpu.make_current()
    before = _current_egl()
    thread = offscreen.RenderThread()
    try:
        assert _current_egl() == before, "the thread's EGL context must not become current here"
        hair = sphere_hair(200, seed=5)
        view = View.frame_bbox(*hair.bbox(), SIZE, SIZE)
        frame = thread.call(lambda r: r.render(hair, view, [Light.sun((0.3, 0.6, -1.0))], OPAQUE, read=offscreen.READ))
        assert frame.color.shape == (SIZE, SIZE, 4) and frame.depth.shape == (SIZE, SIZE)
        assert frame.color[..., 3].max() > 0.5 and frame.color.flags.c_contiguous
        assert thread.info["tier"] in ("4.3", "3.3") and _current_egl() == before
    finally:
        thread.release()
    assert not thread._thread.is_alive()


def _host(ctx, size):
    color = ctx.texture(size, 4, dtype="f4")
    depth = ctx.depth_renderbuffer(size)
    fbo = ctx.framebuffer([color], depth)
    fbo.use()
    fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
    return fbo, (color, depth)


def test_the_attached_path_draws_into_the_bound_framebuffer_and_leaves_the_gl_state(gpu):
    gpu.make_current()
    fbo, parts = _host(gpu.ctx, (SIZE, SIZE))
    path = attached.AttachedPath()
    hair = viewport._render_api().HairObject("Hair", sphere_hair(200, seed=6), 1, 0)
    view = View.frame_bbox(*hair.strands.bbox(), SIZE, SIZE)
    display = viewport.Display("srgb", 0.0, 1.0, "Standard (sRGB)")
    try:
        fbo.use()
        before = gl_state.capture()
        report = path.draw([hair], view, [Light.sun((0.3, 0.6, -1.0))], OPAQUE, display, None, (0, 0, SIZE, SIZE))
        assert not gl_state.differences(before, gl_state.capture())
        assert report["target"] == "host framebuffer" and path.describe().startswith("attached (Blender's OpenGL ")
        image = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(SIZE, SIZE, 4)
        assert image[..., 3].max() > 0.5
        assert path.gl_context == attached.CurrentContext.capture() and path.gl_context.api == "egl"
    finally:
        path.release()
        for res in (fbo, *parts):
            res.release()
    assert path.renderer is None


def _srgb(c):
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


@pytest.mark.parametrize("exposure, gamma, framebuffer_srgb", [(0.0, 1.0, False), (1.0, 2.2, False),
                                                                (-0.5, 1.0, True)])
def test_the_host_composite_encodes_colour_as_the_standard_view_transform(gpu, exposure, gamma, framebuffer_srgb):
    """Over a black host, the hair is the renderer's own linear frame through Standard:
    exposure, the sRGB OETF, gamma, premultiplied again (and written as the linear value an
    sRGB framebuffer encodes from, when it does)."""
    hair = sphere_hair(300, seed=7)
    view = View.frame_bbox(*hair.bbox(), SIZE, SIZE)
    settings = Settings(shadow_map_size=128)
    renderer = Renderer(gpu)
    fbo, parts = _host(gpu.ctx, (SIZE, SIZE))
    try:
        linear = renderer.render(hair, view, [Light.sun((0.3, 0.6, -1.0))], settings, read=("color",)).color
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        renderer.render(hair, view, [Light.sun((0.3, 0.6, -1.0))], settings,
                        target=HostTarget(fbo, None, "srgb", exposure, gamma, framebuffer_srgb))
        host = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(SIZE, SIZE, 4)[::-1]
    finally:
        renderer.release()
        for res in (fbo, *parts):
            res.release()
    alpha = linear[..., 3:4]
    covered = alpha[..., 0] > 0.05
    shown = np.power(_srgb(linear[..., :3] / np.maximum(alpha, 1e-8) * 2.0 ** exposure), 1.0 / gamma)
    if framebuffer_srgb:
        shown = np.where(shown <= 0.04045, shown / 12.92, np.power((shown + 0.055) / 1.055, 2.4))
    expected = shown * alpha
    assert covered.sum() > 50
    np.testing.assert_allclose(host[covered][:, :3], expected[covered], atol=2e-3)
    np.testing.assert_allclose(host[covered][:, 3], alpha[covered][:, 0], atol=1e-5)


def test_an_orthographic_view_moves_its_eye_behind_the_near_plane():
    """Blender's orthographic eye sits at the pivot: hair in front of it would have a negative
    depth. The moved view keeps every point's clip position and gives every visible point a
    depth above zero."""
    from hair_preview.addon.render.view import orthographic_matrix
    from hair_preview import addon
    eye = np.eye(4)
    projection = orthographic_matrix(0.4, 0.3, -50.0, 50.0)
    view, bias = viewport.region_view(addon.render, eye, projection, 64, 48)
    points = np.array([[0.1, 0.0, 0.3, 1.0], [0.0, 0.1, -0.3, 1.0], [0.0, 0.0, 49.0, 1.0]])
    np.testing.assert_allclose(points @ (view.projection @ view.view_matrix).T, points @ (projection @ eye).T,
                               atol=1e-9)
    assert ((points @ view.view_matrix.T)[:, 2] < 0.0).all() and view.is_orthographic
    assert bias * (50.0 + 1.0) == pytest.approx(viewport.DEPTH_BIAS * 0.6)
    perspective = View.look_at((0, -1, 0), (0, 0, 0), (0, 0, 1), 40.0, 64, 48).projection
    assert viewport.region_view(addon.render, eye, perspective, 64, 48)[1] == viewport.DEPTH_BIAS


def test_depth_projection_matches_the_window_depth_the_host_tests_against():
    view = View.look_at((0.0, -1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 40.0, 32, 32, 0.1, 10.0)
    p = depth_projection(view.projection)
    depth = 2.5
    z = p[0] * -depth + p[1]
    w = p[2] * -depth + p[3]
    clip = view.projection @ np.array([0.0, 0.0, -depth, 1.0])
    assert (z / w) * 0.5 + 0.5 == pytest.approx(clip[2] / clip[3] * 0.5 + 0.5)


def test_display_of_names_the_transform_it_approximates(scene):
    view = scene.view_settings
    view.view_transform = "Standard"
    view.exposure, view.gamma = 0.5, 1.2
    shown = viewport.display_of(scene)
    assert (shown.display, shown.exposure, shown.gamma, shown.note) == ("srgb", 0.5, pytest.approx(1.2),
                                                                        "Standard (sRGB)")
    assert shown.uniform[:3] == (pytest.approx(2 ** 0.5), pytest.approx(1 / 1.2), 1.0)
    view.view_transform = "AgX"
    assert viewport.display_of(scene).note.endswith("approximated by Standard (sRGB)")
    view.view_transform = "Raw"
    assert viewport.display_of(scene).display == "linear"


def test_a_context_made_current_for_a_moment_puts_the_previous_one_back(gpu):
    """As the attached path's release outside a draw: Blender's window context made current,
    then the one that was current (here two EGL contexts stand for the two)."""
    gpu.make_current()
    window = attached.CurrentContext.capture()
    other = gl_context.create_headless_context()     # current on creation, as Blender's own
    try:
        elsewhere = attached.CurrentContext.capture()
        assert elsewhere != window and elsewhere.api == "egl"
        with window.made_current():
            assert attached.CurrentContext.capture() == window
        assert attached.CurrentContext.capture() == elsewhere
    finally:
        other.release()
        gpu.make_current()


def test_the_passepartout_is_the_camera_frame_in_camera_view_only(scene):
    from types import SimpleNamespace
    from hair_preview.addon.blender.scene_view import camera_view
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    camera.location = (0.0, -3.0, 0.5)
    camera.rotation_euler = (1.4, 0.0, 0.1)
    scene.render.resolution_x, scene.render.resolution_y = 160, 90
    camera.data.show_passepartout, camera.data.passepartout_alpha = True, 0.6
    depsgraph = bpy.context.evaluated_depsgraph_get()
    view = camera_view(scene, camera, 160, 90, depsgraph)
    in_camera = SimpleNamespace(view_perspective="CAMERA")
    box = viewport.passepartout_of(scene, in_camera, depsgraph, view.view_matrix, view.projection, 160, 90)
    np.testing.assert_allclose(box[:4], (0.0, 0.0, 160.0, 90.0), atol=1e-3)   # the camera's own view: all of it
    assert box[4] == pytest.approx(0.6)
    wider = view.projection.copy()
    wider[0, 0] *= 0.5
    wider[1, 1] *= 0.5                                                          # zoomed out: a centred frame
    box = viewport.passepartout_of(scene, in_camera, depsgraph, view.view_matrix, wider, 160, 90)
    np.testing.assert_allclose(box[:4], (40.0, 22.5, 120.0, 67.5), atol=1e-3)
    assert viewport.passepartout_of(scene, SimpleNamespace(view_perspective="PERSP"), depsgraph,
                                    view.view_matrix, view.projection, 160, 90) == ()
    camera.data.show_passepartout = False
    assert viewport.passepartout_of(scene, in_camera, depsgraph, view.view_matrix, view.projection, 160, 90) == ()
    assert viewport.camera_frame_rect([(0.0, -6.0, 0.5)] * 4, view.view_matrix, view.projection, 160, 90) == ()
