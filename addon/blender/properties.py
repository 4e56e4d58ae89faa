"""Per-object Hair Preview settings, stored on the object."""
import bpy


class HairPreviewObjectSettings(bpy.types.PropertyGroup):
    color_attribute: bpy.props.StringProperty(
        name="Colour Attribute",
        description="Attribute read as strand colour (point or curve domain); empty takes the first colour attribute",
        default="")
    lod: bpy.props.EnumProperty(
        name="Level of Detail",
        description="Which renderer path draws this hair object",
        items=(("AUTO", "Automatic", "By projected size on screen, with a blended band and hysteresis"),
               ("RASTER", "Strands", "Always the rasterized strands"),
               ("VOLUME", "Volume", "Always the raymarched strand volume")),
        default="AUTO")


classes = (HairPreviewObjectSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.hair_preview = bpy.props.PointerProperty(type=HairPreviewObjectSettings)


def unregister():
    del bpy.types.Object.hair_preview
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
