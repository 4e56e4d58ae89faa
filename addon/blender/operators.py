"""File > Import / Export operators. Errors go to self.report, never a traceback."""
import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..strands import HairError
from . import hair_export
from .hair_io import hair_objects

UP_ITEMS = (("Z", "Z Up", "Blender's convention"), ("Y", "Y Up", "Y-up engines and assets"))


class HAIRPREVIEW_OT_import_hair(bpy.types.Operator, ImportHelper):
    """Import a Cem Yuksel .hair file as a Curves object"""
    bl_idname = "import_scene.cem_yuksel_hair"
    bl_label = "Import Cem Yuksel Hair"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".hair"
    filter_glob: bpy.props.StringProperty(default="*.hair", options={"HIDDEN"})
    scale: bpy.props.FloatProperty(name="Scale", default=1.0, min=1e-6)
    up_axis: bpy.props.EnumProperty(name="Up Axis", items=UP_ITEMS, default="Z")

    def execute(self, context):
        return _import(self, context, up=self.up_axis)


class HAIRPREVIEW_OT_import_tressfx(bpy.types.Operator, ImportHelper):
    """Import a TressFX .tfx or .tfxproj asset (Y up) as Curves objects, one per group"""
    bl_idname = "import_scene.tressfx"
    bl_label = "Import TressFX"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".tfx"
    filter_glob: bpy.props.StringProperty(default="*.tfx;*.tfxproj", options={"HIDDEN"})
    scale: bpy.props.FloatProperty(name="Scale", default=0.01, min=1e-6,
                                   description="TressFX assets are in centimetres")
    allow_outside: bpy.props.BoolProperty(
        name="Allow Files Outside the Project", default=False,
        description="Read .tfx files a .tfxproj names outside its own folder (off: refused, "
                    "since project files travel between studios)")

    def execute(self, context):
        return _import(self, context, up="Y", allow_outside=self.allow_outside)


def _import(op, context, up, allow_outside=False):
    try:
        objects = hair_export.import_hair_file(op.filepath, op.scale, up, context.collection, allow_outside)
    except HairError as exc:
        op.report({"ERROR"}, str(exc))
        return {"CANCELLED"}
    for obj in context.selected_objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    context.view_layer.objects.active = objects[0]
    op.report({"INFO"}, f"imported {len(objects)} hair object(s)")
    return {"FINISHED"}


class HAIRPREVIEW_OT_export_hair(bpy.types.Operator, ExportHelper):
    """Export hair curves and particle hair to a Cem Yuksel .hair file"""
    bl_idname = "export_scene.cem_yuksel_hair"
    bl_label = "Export Cem Yuksel Hair"
    filename_ext = ".hair"
    filter_glob: bpy.props.StringProperty(default="*.hair", options={"HIDDEN"})
    selected_only: bpy.props.BoolProperty(name="Selected Only", default=False)
    evaluated: bpy.props.BoolProperty(name="Evaluated", default=True,
                                      description="Apply modifiers and animation (the evaluated depsgraph)")
    up_axis: bpy.props.EnumProperty(name="Up Axis", items=UP_ITEMS, default="Z")
    extended: bpy.props.BoolProperty(name="Extended (vkhr)", default=True,
                                     description="Write the bounding box; off writes classic bits 0-4 only")
    tangents: bpy.props.BoolProperty(name="Include Tangents", default=False,
                                     description="vkhr tangents (bit 5); some readers take bit 5 as UVs")

    def execute(self, context):
        objects = hair_objects(context.scene, self.selected_only, context.view_layer)
        try:
            if self.tangents and not self.extended:
                raise HairError("tangents need the extended format")
            result = hair_export.export_hair(self.filepath, objects, self.evaluated, self.up_axis,
                                             self.extended, self.tangents, context.window_manager)
        except HairError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"exported {result['strands']} strands, {result['points']} points")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(HAIRPREVIEW_OT_import_hair.bl_idname, text="Cem Yuksel Hair (.hair)")
    self.layout.operator(HAIRPREVIEW_OT_import_tressfx.bl_idname, text="TressFX (.tfx, .tfxproj)")


def menu_export(self, context):
    self.layout.operator(HAIRPREVIEW_OT_export_hair.bl_idname, text="Cem Yuksel Hair (.hair)")


classes = (HAIRPREVIEW_OT_import_hair, HAIRPREVIEW_OT_import_tressfx, HAIRPREVIEW_OT_export_hair)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
