"""The 3D View Sidebar tab "Hair Preview": the overlay's status line, the scene's settings, then
the active hair object's in sub-panels (Shading, Shadows & AO, Level of Detail, Blending,
Simulation), or an active mesh's collider switch. What each knob does is its property's tooltip
(properties.py)."""
import bpy

from ..render import techniques
from ..strands import HairError
from .hair_io import hair_particle_systems
from .hair_material import material_look
from .sim_operators import HAIRPREVIEW_OT_bake_simulation, HAIRPREVIEW_OT_free_simulation_bake
from .sim_runtime import status as simulation_status
from .sim_scene import OVERRIDES
from .live_updates import object_key
from .viewport import draw_stats, draw_status, last_report, object_tier

CATEGORY = "Hair Preview"


def active_hair_object(context):
    """The active object when it carries hair (a Curves object or particle hair), else None."""
    obj = getattr(context, "active_object", None)
    if obj is not None and (obj.type == "CURVES" or hair_particle_systems(obj)):
        return obj
    return None


def material_fields(obj, settings) -> set:
    """The look's fields the object's material sets (their rows are greyed); none where its own
    colours are asked, or where the material cannot be read (the overlay's status says why)."""
    if settings.color_source != "MATERIAL":
        return set()
    try:
        return set(material_look(obj))
    except HairError:
        return set()


class _Sidebar:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = CATEGORY


class HAIRPREVIEW_PT_main(_Sidebar, bpy.types.Panel):
    bl_label = "Hair Preview"

    def draw_header(self, context):
        self.layout.prop(context.scene.hair_preview, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        scene = context.scene.hair_preview
        draw_status(layout, context)
        col = layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        col.active = scene.enabled
        col.prop(scene, "quality")
        col.prop(scene, "oit_technique")
        for technique, knob in techniques.knobs():
            row = col.row()
            row.active = scene.oit_technique == technique.blender_id
            row.prop(scene, knob)
        col.prop(scene, "navigation_mode")
        row = col.row()
        row.active = scene.navigation_mode
        row.prop(scene, "navigation_budget_ms")
        col.prop(scene, "meshes_cast_shadows")
        col.prop(scene, "hair_shadow_on_meshes")
        col.prop(scene, "viewport_meshes")
        col.prop(scene, "show_stats")
        if scene.show_stats:
            draw_stats(layout, context)
        obj = active_hair_object(context)
        active = getattr(context, "active_object", None)
        if obj is not None:
            layout.prop(obj.hair_preview, "enabled", text=f"Preview {obj.name}")
        elif active is not None and active.type == "MESH":
            settings = active.hair_preview
            layout.prop(settings, "collider")
            shape = layout.row()
            shape.active = settings.collider
            shape.prop(settings, "collider_shape")
            resolution = layout.row()
            resolution.active = settings.collider and settings.collider_shape == "FIELD"
            resolution.prop(settings, "collider_resolution")


def object_entry(report, obj):
    """The object's entry in a frame report (None: the frame did not draw it)."""
    key = object_key(obj)
    return next((o for o in (report or {}).get("objects", ()) if o["name"] == key), None)


class _ObjectPanel(_Sidebar):
    """A sub-panel of the active hair object's settings, greyed while its preview is off."""
    bl_parent_id = "HAIRPREVIEW_PT_main"

    @classmethod
    def poll(cls, context):
        return active_hair_object(context) is not None

    def draw(self, context):
        obj = active_hair_object(context)
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.active = obj.hair_preview.enabled
        self.draw_settings(layout, obj, obj.hair_preview)


class HAIRPREVIEW_PT_shading(_ObjectPanel, bpy.types.Panel):
    bl_label = "Shading"

    def draw_settings(self, layout, obj, settings):
        if obj.type == "CURVES":
            layout.prop_search(settings, "color_attribute", obj.data, "attributes")
        layout.prop(settings, "color_source")
        from_material = material_fields(obj, settings)
        row = layout.row()
        row.active = "base_color" not in from_material
        row.prop(settings, "base_color")
        layout.prop(settings, "min_width_px")
        for lobe in ("primary", "secondary"):
            col = layout.column(heading=lobe.title(), align=True)
            for knob in ("tint", "shift", "exponent", "strength"):
                row = col.row()
                row.active = f"{lobe}_{knob}" not in from_material
                row.prop(settings, f"{lobe}_{knob}")


class HAIRPREVIEW_PT_shadows(_ObjectPanel, bpy.types.Panel):
    bl_label = "Shadows & AO"

    def draw_settings(self, layout, obj, settings):
        layout.prop(settings, "shadows")
        row = layout.row()
        row.active = settings.shadows
        row.prop(settings, "shadow_map_size")
        layout.prop(settings, "ambient_occlusion")


class HAIRPREVIEW_PT_lod(_ObjectPanel, bpy.types.Panel):
    bl_label = "Level of Detail"

    def draw(self, context):
        _ObjectPanel.draw(self, context)
        entry = object_entry(last_report(context), active_hair_object(context))
        self.layout.label(text=f"Last frame: {object_tier(entry)}, {entry['projected_px']:.0f} px"
                          if entry else "Last frame: not drawn")

    def draw_settings(self, layout, obj, settings):
        layout.prop(settings, "lod")
        col = layout.column(align=True)
        col.active = settings.lod == "AUTO"
        col.prop(settings, "lod_raster_px")
        col.prop(settings, "lod_volume_px")
        col = layout.column(align=True)
        col.active = settings.lod in ("AUTO", "THINNED")
        col.prop(settings, "lod_strands_per_px")
        col.prop(settings, "lod_min_share")
        layout.prop(settings, "volume_resolution")


class HAIRPREVIEW_PT_blend_mode(_ObjectPanel, bpy.types.Panel):
    bl_label = "Blending"

    def draw_settings(self, layout, obj, settings):
        layout.prop(settings, "blend_mode")


class HAIRPREVIEW_PT_simulation(_ObjectPanel, bpy.types.Panel):
    bl_label = "Simulation"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        obj = active_hair_object(context)
        return obj is not None and obj.type == "CURVES"

    def draw_header(self, context):
        self.layout.prop(active_hair_object(context).hair_preview.simulation, "enabled", text="")

    def draw_settings(self, layout, obj, settings):
        sim = settings.simulation
        layout.active = settings.enabled and sim.enabled
        layout.label(text=simulation_status(obj, bpy.context.scene))
        layout.prop(sim, "solver")
        col = layout.column(heading="Profiles", align=True)
        for name in ("weight_dry", "weight_wet", "weight_stiff"):
            col.prop(sim, name)
        col = layout.column(align=True)
        for name in OVERRIDES:
            row = col.row(heading=sim.bl_rna.properties[name].name)
            row.prop(sim, "use_" + name, text="")
            value = row.row()
            value.active = getattr(sim, "use_" + name)
            value.prop(sim, name, text="")
        col = layout.column(heading="Wind", align=True)
        col.prop(sim, "wind_object")
        direction = col.row()
        direction.active = sim.wind_object is None
        direction.prop(sim, "wind_direction")
        for name in ("wind_strength", "wind_turbulence", "wind_seed"):
            col.prop(sim, name)
        layout.prop(sim, "collisions")
        row = layout.row(heading="Start Frame")
        row.prop(sim, "use_start_frame", text="")
        start = row.row()
        start.active = sim.use_start_frame
        start.prop(sim, "start_frame", text="")
        layout.prop(sim, "cache_folder")
        row = layout.row(align=True)
        row.operator(HAIRPREVIEW_OT_bake_simulation.bl_idname, text="Bake")
        row.operator(HAIRPREVIEW_OT_free_simulation_bake.bl_idname, text="Free Bake")


classes = (HAIRPREVIEW_PT_main, HAIRPREVIEW_PT_shading, HAIRPREVIEW_PT_shadows, HAIRPREVIEW_PT_lod,
           HAIRPREVIEW_PT_blend_mode, HAIRPREVIEW_PT_simulation)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
