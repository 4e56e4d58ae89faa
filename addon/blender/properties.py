"""Hair Preview settings stored in the .blend: ``scene.hair_preview`` (the frame) and
``object.hair_preview`` (each hair object). Defaults are the renderer's own (Settings and
ObjectLook), so a new scene previews as a headless render with no settings does;
settings_map.py turns both into what the renderer takes.

No ``update=`` callbacks: an edit of an add-on property already redraws every window
(rna_property_update sends NC_WINDOW for ID-property-backed properties), and in the bpy
4.2.13 module any Python update callback makes the process segfault at exit (bpy_class_free
after Python is gone, from SpaceType's static destructor), so ``render`` would exit 139."""
import contextlib

import bpy

from ..render.object_look import ObjectLook
from ..render.settings import MAX_SHORTCUT_LAYERS, Settings

LOOK = ObjectLook()
FRAME = Settings()
SHADOW_MAP_SIZES = (256, 512, 1024, 2048, 4096)
VOLUME_RESOLUTIONS = (0, 32, 64, 128, 256, 512)


def _float(name, default, description, **limits):
    return bpy.props.FloatProperty(name=name, default=default, description=description, **limits)


def _colour(name, default, description):
    return bpy.props.FloatVectorProperty(name=name, subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                                         default=default, description=description)


def _bool(name, default, description):
    return bpy.props.BoolProperty(name=name, default=default, description=description)


def _enum(name, items, default, description):
    return bpy.props.EnumProperty(name=name, items=items, default=default, description=description)


class HairPreviewSceneSettings(bpy.types.PropertyGroup):
    enabled: _bool("Hair Preview", True, "Draw the Hair Preview overlay in the 3D views (the render "
                   "command draws either way)")
    quality: _enum("Quality", (
        ("DRAFT", "Draft", "Opaque strands without coverage anti-aliasing, half-size shadow maps, "
                           "a narrow shadow filter: the fastest"),
        ("BALANCED", "Balanced", "Per-pixel linked lists with coverage anti-aliasing, the objects' "
                                 "shadow map sizes: the renderer's defaults"),
        ("FINAL", "Final", "Twice the sorted fragments per pixel and the fragment memory, double-size "
                           "shadow maps, a wider shadow filter: the slowest")),
        "BALANCED", "Speed against quality for the whole frame")
    oit_technique: _enum("Transparency Technique", (
        ("LISTS", "Linked Lists", "Per-pixel linked lists: every fragment kept, the nearest sorted; memory "
                                  "grows with how many strands overlap (drawn in tiles past the node budget)"),
        ("SHORTCUT", "ShortCut (bounded memory)", "TressFX 3's ShortCut: the nearest layers of each pixel "
                                                  "in order, the rest averaged beneath them; fixed memory "
                                                  "(width x height x layers), a small error where many "
                                                  "strands overlap")),
        "LISTS", "How transparent frames (and coverage anti-aliasing) blend the strands; objects set to "
                 "Opaque are drawn opaque either way")
    shortcut_layers: bpy.props.IntProperty(
        name="ShortCut Layers", default=FRAME.shortcut_layers, min=1, max=MAX_SHORTCUT_LAYERS,
        description="ShortCut: nearest fragments per pixel composited in order (the rest are averaged); "
                    "4 bytes a pixel each")
    navigation_mode: _bool("Navigation Mode", True, "While the view moves, draw opaque strands without "
                           "coverage anti-aliasing and keep the shadow maps and volume grids as they are")
    show_stats: _bool("Statistics", False, "Show the last frame's passes, timings and uploads in the "
                      "Hair Preview panel")


class HairPreviewObjectSettings(bpy.types.PropertyGroup):
    enabled: _bool("Preview", True, "Draw this object's hair in the Hair Preview (the overlay and "
                   "headless renders)")
    color_attribute: bpy.props.StringProperty(
        name="Colour Attribute",
        description="Attribute read as strand colour (point or curve domain); empty takes the first colour attribute",
        default="")

    # shading: Kajiya-Kay with TressFX's dual shifted highlights
    base_color: _colour("Base Colour", LOOK.base_color, "Hair colour where the hair has no colour attribute "
                        "(linear)")
    primary_tint: _colour("Primary Highlight", LOOK.primary_tint, "Tint of the primary (tip-ward) highlight, "
                          "times the light's colour: white keeps the light's own")
    primary_shift: _float("Primary Shift", LOOK.primary_shift, "Tangent shift of the primary highlight "
                          "toward the tip", soft_min=-0.5, soft_max=0.5)
    primary_exponent: _float("Primary Exponent", LOOK.primary_exponent, "Sharpness of the primary "
                             "highlight (higher: narrower)", min=0.0, soft_max=500.0)
    primary_strength: _float("Primary Strength", LOOK.primary_strength, "Brightness of the primary "
                             "highlight (0: off)", min=0.0, soft_max=2.0)
    secondary_tint: _colour("Secondary Highlight", LOOK.secondary_tint, "Tint of the secondary "
                            "(root-ward) highlight, times the hair's colour: white keeps the hair's own")
    secondary_shift: _float("Secondary Shift", LOOK.secondary_shift, "Tangent shift of the secondary "
                            "highlight toward the root", soft_min=-0.5, soft_max=0.5)
    secondary_exponent: _float("Secondary Exponent", LOOK.secondary_exponent, "Sharpness of the "
                               "secondary highlight (higher: narrower)", min=0.0, soft_max=500.0)
    secondary_strength: _float("Secondary Strength", LOOK.secondary_strength, "Brightness of the "
                               "secondary highlight (0: off)", min=0.0, soft_max=2.0)
    min_width_px: _float("Strand Width", LOOK.min_width_px, "Strands are drawn at least this many pixels "
                         "wide (coverage anti-aliasing fades the ones thinner in truth)",
                         min=0.0, soft_max=4.0, subtype="PIXEL")

    # shadows and ambient occlusion
    shadows: _bool("Shadows", LOOK.shadows, "Cast and receive approximated deep shadows")
    shadow_map_size: _enum("Shadow Map", [(str(n), f"{n} px", f"{n}x{n} texels per light")
                                          for n in SHADOW_MAP_SIZES],
                           str(FRAME.shadow_map_size), "Deep shadow map size per light; the frame uses "
                           "the largest its objects ask, halved in Draft, doubled in Final")
    ambient_occlusion: _bool("Ambient Occlusion", FRAME.ambient_occlusion, "Local ambient occlusion from "
                             "the strand density (the frame turns it on when any object asks)")

    # level of detail
    lod: _enum("Level of Detail", (
        ("AUTO", "Automatic", "By projected size on screen, with a blended band and hysteresis"),
        ("RASTER", "Strands", "Always the rasterized strands"),
        ("VOLUME", "Volume", "Always the raymarched strand volume")),
        "AUTO", "Which renderer path draws this hair object")
    lod_raster_px: _float("Strands Above", LOOK.lod_raster_px, "Automatic: at or above this projected size "
                          "the strands are drawn", min=1.0, soft_max=4000.0, subtype="PIXEL")
    lod_volume_px: _float("Volume Below", LOOK.lod_volume_px, "Automatic: at or below this projected size "
                          "the volume is raymarched (in between, both are blended)",
                          min=0.0, soft_max=4000.0, subtype="PIXEL")
    volume_resolution: _enum("Volume Grid", [("0", "Automatic", "About one voxel per two pixels of the "
                                              "object on screen, 64 to 256 per side")]
                             + [(str(n), f"{n}\u00b3", f"{n} voxels per side") for n in VOLUME_RESOLUTIONS[1:]],
                             str(LOOK.volume_resolution), "Voxels per side of the far level of detail's grid")

    # transparency
    transparency: _enum("Transparency", (
        ("AUTO", "Automatic", "Per-pixel linked lists when the hair has an opacity attribute below 1 "
                              "or coverage anti-aliasing is on"),
        ("OPAQUE", "Opaque", "Depth-tested opaque strands: no linked lists, no coverage anti-aliasing"),
        ("TRANSPARENT", "Transparent", "Always the per-pixel linked lists")),
        "AUTO", "How strands blend; the frame takes the most transparent mode its objects ask")


classes = (HairPreviewSceneSettings, HairPreviewObjectSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.hair_preview = bpy.props.PointerProperty(type=HairPreviewSceneSettings)
    bpy.types.Object.hair_preview = bpy.props.PointerProperty(type=HairPreviewObjectSettings)


def unregister():
    del bpy.types.Object.hair_preview
    del bpy.types.Scene.hair_preview
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


@contextlib.contextmanager
def registered():
    """The settings classes registered for the block (and unregistered after, if this
    registered them): the CLI verbs in the bpy module run without the add-on's registration,
    and a .blend's stored settings read only while their classes are registered."""
    if hasattr(bpy.types.Object, "hair_preview"):
        yield
        return
    register()
    try:
        yield
    finally:
        unregister()
