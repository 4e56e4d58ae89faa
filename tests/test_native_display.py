"""Blender's own strand drawing under the preview (native_display.py): a previewed Curves object
is drawn as Bounds by Blender, and gets its own display type back exactly when the preview or
the overlay goes off, the add-on unregisters, a file is saved (the file holds it) or an undo
step brings back our Bounds. Syncs are called here directly: the bpy module runs no timers."""
import bpy
import pytest

import hair_preview
from hair_preview.addon.blender import hair_io, native_display
from helpers import random_strands

pytestmark = pytest.mark.usefixtures("addon")


@pytest.fixture
def scene(empty_scene):
    return empty_scene


def hair_object(name="Hair", display_type="SOLID"):
    obj = hair_io.add_curves_object(random_strands(20, seed=3), name)
    obj.display_type = display_type
    return obj


def sync():
    native_display.sync(bpy.context.scene)


@pytest.mark.parametrize("original", ["SOLID", "WIRE", "TEXTURED"])
def test_preview_on_hides_and_preview_off_restores_exactly(scene, original):
    obj, off = hair_object(display_type=original), hair_object("Off", display_type="WIRE")
    off.hair_preview.enabled = False
    sync()
    assert (obj.display_type, off.display_type) == ("BOUNDS", "WIRE")
    sync()
    assert obj.display_type == "BOUNDS", "a second sync changes nothing"
    obj.hair_preview.enabled = False
    sync()
    assert obj.display_type == original
    obj.hair_preview.enabled = True
    sync()
    assert obj.display_type == "BOUNDS"


def test_the_scene_overlay_off_restores_every_object(scene):
    solid, wire = hair_object("Solid"), hair_object("Wire", display_type="WIRE")
    sync()
    scene.hair_preview.enabled = False
    sync()
    assert (solid.display_type, wire.display_type) == ("SOLID", "WIRE")
    scene.hair_preview.enabled = True
    sync()
    assert (solid.display_type, wire.display_type) == ("BOUNDS", "BOUNDS")


def test_a_display_type_set_while_hidden_is_the_one_restored(scene):
    obj = hair_object()
    sync()
    obj.display_type = "WIRE"
    sync()
    assert obj.display_type == "BOUNDS"
    obj.hair_preview.enabled = False
    sync()
    assert obj.display_type == "WIRE"


def test_an_object_unlinked_from_the_scene_is_restored(scene):
    obj = hair_object(display_type="WIRE")
    obj.use_fake_user = True
    sync()
    scene.collection.objects.unlink(obj)
    sync()
    assert obj.display_type == "WIRE"


def test_particle_hair_keeps_its_emitter_and_its_strands_drawn(scene):
    bpy.ops.mesh.primitive_plane_add()
    emitter = bpy.context.active_object
    settings = emitter.modifiers.new("fur", "PARTICLE_SYSTEM").particle_system.settings
    settings.type = "HAIR"
    sync()
    assert (emitter.display_type, settings.display_method) == ("TEXTURED", "RENDER")


def test_undo_to_a_step_holding_our_bounds_restores_the_original_later(scene):
    hair_object(display_type="WIRE")
    sync()
    bpy.ops.ed.undo_push(message="hidden")
    bpy.data.objects["Hair"].hair_preview.enabled = False
    sync()
    assert bpy.data.objects["Hair"].display_type == "WIRE"
    bpy.ops.ed.undo_push(message="preview off")
    bpy.ops.ed.undo()
    obj = bpy.data.objects["Hair"]
    assert (obj.hair_preview.enabled, obj.display_type) == (True, "BOUNDS")
    sync()
    obj.hair_preview.enabled = False
    sync()
    assert obj.display_type == "WIRE", "the undone step's Bounds is ours, not the object's own"


def test_unregister_restores_and_stops_syncing(scene):
    obj = hair_object(display_type="WIRE")
    sync()
    assert bpy.app.timers.is_registered(native_display._tick)
    hair_preview.unregister()
    try:
        assert obj.display_type == "WIRE"
        assert not bpy.app.timers.is_registered(native_display._tick)
        assert native_display._on_save_pre not in bpy.app.handlers.save_pre
    finally:
        hair_preview.register()
    sync()
    assert obj.display_type == "BOUNDS"


def test_a_saved_file_holds_the_objects_own_display_type(scene, tmp_path):
    hair_object(display_type="WIRE")
    hair_object("Solid")
    sync()
    path = tmp_path / "hidden.blend"
    seen = {}

    def during_save(*_args):
        seen.update({o.name: o.display_type for o in bpy.data.objects})

    bpy.app.handlers.save_pre.append(during_save)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
    finally:
        bpy.app.handlers.save_pre.remove(during_save)
    assert seen == {"Hair": "WIRE", "Solid": "SOLID"}
    assert [bpy.data.objects[n].display_type for n in ("Hair", "Solid")] == ["BOUNDS", "BOUNDS"]
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert [bpy.data.objects[n].display_type for n in ("Hair", "Solid")] == ["WIRE", "SOLID"]
    sync()
    bpy.data.objects["Hair"].hair_preview.enabled = False
    sync()
    assert bpy.data.objects["Hair"].display_type == "WIRE", "after a load, the loaded file's own"
