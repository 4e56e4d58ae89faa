"""The Simulation panel's operators: Bake and Free Bake for the active hair object. Errors go to
self.report, never a traceback; the overlay reads the object again afterwards."""
import bpy

from ..strands import HairError
from . import sim_bake
from .live_updates import TRACKER, object_key, redraw_3d_views
from .sim_scene import simulation_settings, start_frame


def _active_simulated(context):
    obj = getattr(context, "active_object", None)
    return obj if obj is not None and simulation_settings(obj) is not None else None


def _changed(obj) -> None:
    TRACKER.mark(object_key(obj))
    redraw_3d_views()


class HAIRPREVIEW_OT_bake_simulation(bpy.types.Operator):
    """Bake the active hair object's simulation: one point-cache file per frame, from its start to the scene's end"""
    bl_idname = "hair_preview.bake_simulation"
    bl_label = "Bake Simulation"

    @classmethod
    def poll(cls, context):
        return _active_simulated(context) is not None

    def execute(self, context):
        obj = _active_simulated(context)
        wm = context.window_manager
        wm.progress_begin(0, max(context.scene.frame_end - start_frame(obj, context.scene) + 1, 1))
        try:
            result = sim_bake.bake(obj, context.scene, wm.progress_update)
        except HairError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        _changed(obj)
        self.report({"INFO"}, f"baked {result['frames']} frames to {result['folder']}")
        return {"FINISHED"}


class HAIRPREVIEW_OT_free_simulation_bake(bpy.types.Operator):
    """Remove the active hair object's baked frames: the live simulation shows again"""
    bl_idname = "hair_preview.free_simulation_bake"
    bl_label = "Free Bake"

    @classmethod
    def poll(cls, context):
        return _active_simulated(context) is not None

    def execute(self, context):
        obj = _active_simulated(context)
        try:
            count = sim_bake.free_bake(obj)
        except HairError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        _changed(obj)
        self.report({"INFO"}, f"removed {count} baked frames")
        return {"FINISHED"}


classes = (HAIRPREVIEW_OT_bake_simulation, HAIRPREVIEW_OT_free_simulation_bake)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
