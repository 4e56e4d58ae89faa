"""File > Import / Export operators, one per format (or family of formats), each naming its
``kinds``: its file filter, extension and menu entry come from the format registry
(addon/formats/registry.py), and the file it is given is read as what the registry says it is.
Errors go to self.report, never a traceback."""
import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..formats import registry
from ..formats.tfx_export import TfxOptions
from ..resample import DEFAULT_TOLERANCE, VERTEX_COUNTS
from ..strands import HairError
from . import hair_export
from .hair_io import hair_objects
from .tressfx_export import UNITS_PER_METRE, export_tressfx

EVALUATED_CURVES = ("The points Blender draws the curves through (Catmull-Rom at their resolution, Bezier, "
                    "NURBS) instead of the control points")
UP_ITEMS = (("Z", "Z Up", "Blender's convention"), ("Y", "Y Up", "Y-up engines and assets"))


def bool_property(name: str, description: str, default: bool = False):
    return bpy.props.BoolProperty(name=name, description=description, default=default)


def glob_property(kinds):
    """The file browser's filter for ``kinds`` ("*.tfx;*.tfxproj"), from the registry."""
    return bpy.props.StringProperty(default=registry.glob(kinds), options={"HIDDEN"})


def menu_text(kinds) -> str:
    """"TressFX (.tfx, .tfxproj)": the first kind's name and every kind's extensions."""
    return f"{registry.get(kinds[0]).name} ({', '.join(e for k in kinds for e in registry.get(k).extensions)})"


class ImportHairFile(ImportHelper):
    """What every import operator shares: ``kinds`` (set ``filename_ext`` and
    ``filter_glob: glob_property(kinds)`` beside it) and an ``execute`` that imports the
    file with the operator's ``scale`` and, where it has them, ``up_axis`` and ``allow_outside``."""

    kinds = ()  # the registry kinds this operator imports

    def execute(self, context):
        return _import(self, context, up=getattr(self, "up_axis", "Z"),
                       allow_outside=getattr(self, "allow_outside", False))


class HAIRPREVIEW_OT_import_hair(bpy.types.Operator, ImportHairFile):
    """Import a Cem Yuksel .hair file as a Curves object"""
    bl_idname = "import_scene.cem_yuksel_hair"
    bl_label = "Import Cem Yuksel Hair"
    bl_options = {"REGISTER", "UNDO"}
    kinds = ("hair",)
    filename_ext = registry.get("hair").label
    filter_glob: glob_property(kinds)
    scale: bpy.props.FloatProperty(name="Scale", default=1.0, min=1e-6)
    up_axis: bpy.props.EnumProperty(name="Up Axis", items=UP_ITEMS, default="Z")


class HAIRPREVIEW_OT_import_tressfx(bpy.types.Operator, ImportHairFile):
    """Import a TressFX .tfx or .tfxproj asset (Y up) as Curves objects, one per group"""
    bl_idname = "import_scene.tressfx"
    bl_label = "Import TressFX"
    bl_options = {"REGISTER", "UNDO"}
    kinds = ("tfx", "tfxproj")
    filename_ext = registry.get("tfx").label
    filter_glob: glob_property(kinds)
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
        objects = hair_export.import_hair_file(op.filepath, op.scale, up, context.collection, allow_outside,
                                               expected=op.kinds)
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
    kind = "hair"
    filename_ext = registry.get(kind).label
    filter_glob: glob_property((kind,))
    selected_only: bpy.props.BoolProperty(name="Selected Only", default=False)
    evaluated: bpy.props.BoolProperty(name="Evaluated", default=True,
                                      description="Apply modifiers and animation (the evaluated depsgraph)")
    up_axis: bpy.props.EnumProperty(name="Up Axis", items=UP_ITEMS, default="Z")
    extended: bpy.props.BoolProperty(name="Extended (vkhr)", default=True,
                                     description="Write the bounding box; off writes classic bits 0-4 only")
    tangents: bpy.props.BoolProperty(name="Include Tangents", default=False,
                                     description="vkhr tangents (bit 5); some readers take bit 5 as UVs")
    evaluated_curves: bool_property("Evaluated Curves", EVALUATED_CURVES)

    def execute(self, context):
        objects = hair_objects(context.scene, self.selected_only, context.view_layer)
        try:
            if self.tangents and not self.extended:
                raise HairError("tangents need the extended format")
            result = hair_export.export_hair(self.filepath, objects, self.evaluated, self.up_axis,
                                             self.extended, self.tangents, context.window_manager, kind=self.kind,
                                             evaluated_curves=self.evaluated_curves)
        except HairError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"exported {result['strands']} strands, {result['points']} points")
        return {"FINISHED"}


VERTEX_ITEMS = (("AUTO", "Auto", "The smallest count at or above the median points per strand"),) + tuple(
    (str(n), str(n), f"{n} vertices per strand") for n in VERTEX_COUNTS)


class HAIRPREVIEW_OT_export_tressfx(bpy.types.Operator, ExportHelper):
    """Export hair curves and particle hair to a TressFX 4 .tfx asset, strands resampled to one
    power-of-two vertex count"""
    bl_idname = "export_scene.tressfx"
    bl_label = "Export TressFX"
    kind = "tfx"
    filename_ext = registry.get(kind).label
    filter_glob: glob_property((kind,))
    vertices: bpy.props.EnumProperty(name="Vertices per Strand", items=VERTEX_ITEMS, default="AUTO")
    smooth: bool_property("Smooth", "Resample on the Catmull-Rom spline through the points (Blender's curves)")
    tolerance: bpy.props.FloatProperty(name="Tolerance", default=DEFAULT_TOLERANCE, min=0.0, max=1.0,
                                       description="Deviation, as a share of a strand's length, above which "
                                                   "resampled strands are counted in the report")
    up_axis: bpy.props.EnumProperty(name="Up Axis", items=UP_ITEMS, default="Y")
    scale: bpy.props.FloatProperty(name="Scale", default=UNITS_PER_METRE, min=1e-6,
                                   description="File units per scene unit (TressFX assets are in centimetres)")
    selected_only: bool_property("Selected Only", "Only the selected hair objects")
    evaluated: bool_property("Evaluated", "Apply modifiers and animation (the evaluated depsgraph)", True)
    evaluated_curves: bool_property("Evaluated Curves", EVALUATED_CURVES)
    write_bones: bool_property("Write .tfxbone", "Bind each root to the armature that skins its surface")
    write_project: bool_property("Write .tfxproj", "A project naming the .tfx with its follow hairs")
    follow_hairs: bpy.props.IntProperty(name="Follow Hairs", default=0, min=0, max=64,
                                        description="Follow hairs per guide the project asks for")
    follow_radius: bpy.props.FloatProperty(name="Follow Radius", default=0.0, min=0.0,
                                           description="Their root radius, in file units")
    tip_separation: bpy.props.FloatProperty(name="Tip Separation", default=0.0, min=0.0)

    def execute(self, context):
        objects = hair_objects(context.scene, self.selected_only, context.view_layer)
        options = TfxOptions(None if self.vertices == "AUTO" else int(self.vertices), self.smooth, self.tolerance,
                             self.write_project, self.follow_hairs, self.follow_radius, self.tip_separation)
        try:
            result = export_tressfx(self.filepath, objects, options, self.evaluated, self.up_axis, self.scale,
                                    self.write_bones, evaluated_curves=self.evaluated_curves)
        except HairError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, result["summary"])
        return {"FINISHED"}


IMPORTERS = (HAIRPREVIEW_OT_import_hair, HAIRPREVIEW_OT_import_tressfx)
EXPORTERS = (HAIRPREVIEW_OT_export_hair, HAIRPREVIEW_OT_export_tressfx)


def menu_import(self, context):
    for op in IMPORTERS:
        self.layout.operator(op.bl_idname, text=menu_text(op.kinds))


def menu_export(self, context):
    for op in EXPORTERS:
        self.layout.operator(op.bl_idname, text=menu_text((op.kind,)))


classes = IMPORTERS + EXPORTERS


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
