"""The one mapping from a .blend's Hair Preview settings (properties.py) to the renderer's:
``frame_settings`` (scene -> Settings) and ``object_look`` (object -> ObjectLook). The viewport
overlay and the render command both go through it, so a .blend renders headless as its
viewport shows it.

The renderer draws every object into one shadow atlas, one set of fragment lists and with one
AO setting, so the per-object knobs for those combine over the frame's objects: shadows when
any object casts them, the largest shadow map a shadowed object asks, AO when any object asks,
and the most transparent mode asked (Transparent, then Automatic, then Opaque), drawn with the
scene's order-independent transparency technique (linked lists or ShortCut). The quality
preset then scales the map and sets its own knobs over that; navigation over both.
"""
from __future__ import annotations

from dataclasses import fields

from ..render import techniques
from ..render.object_look import ObjectLook
from ..render.settings import Settings, SettingsError
from ..strands import HairError
from .hair_io import hair_objects
from .hair_material import material_look

QUALITY = {                      # what each preset sets over the objects' combination
    "DRAFT": {"opaque": True, "coverage_aa": False, "pcf_radius": 1},
    "BALANCED": {},
    "FINAL": {"sorted_fragments": 16, "pcf_radius": 3, "node_budget_bytes": 256 << 20},
}
SHADOW_MAP_SCALE = {"DRAFT": 0.5, "BALANCED": 1.0, "FINAL": 2.0}
# While the view moves: no lists, no coverage AA, grids kept at their size (the shadow maps
# do not depend on the view and hold by themselves).
NAVIGATION = {"opaque": True, "coverage_aa": False, "hold_volume_grids": True}
# An object's blend mode.
BLEND_MODES = {"OPAQUE": {"opaque": True, "coverage_aa": False}, "AUTO": {}, "TRANSPARENT": {"opaque": False}}
BLEND_MODE_ORDER = ("OPAQUE", "AUTO", "TRANSPARENT")    # the frame takes the latest asked
LOD_MODES = {"AUTO": "auto", "RASTER": "raster", "THINNED": "thinned", "VOLUME": "volume"}
# ObjectLook fields read from the property of the same name, through a converter where the
# property is an enum or a vector. Blender hair always carries its radius: no strand diameter.
LOOK_CONVERTERS = {"lod": LOD_MODES.__getitem__, "volume_resolution": int,
                   "base_color": tuple, "primary_tint": tuple, "secondary_tint": tuple}
LOOK_PROPERTIES = tuple(f.name for f in fields(ObjectLook) if f.name != "strand_diameter")


def previewed(objects) -> list:
    """The hair objects whose preview is on."""
    return [o for o in objects if o.hair_preview.enabled]


def frame_settings(scene, navigating: bool = False, objects=None, share_scale: float = 1.0,
                   full_strands: bool = False) -> Settings:
    """The frame's Settings from the scene's quality preset and its previewed hair objects
    (``objects``: those the caller draws; None: the scene's). ``navigating``: the view is
    moving, which draws the navigation mode when the scene has it on, its strands scaled by
    ``share_scale`` (the overlay's navigation budget). ``full_strands``: every strand where
    strands are drawn (the overlay's last refinement once the view rests)."""
    preview = scene.hair_preview
    asked = [o.hair_preview for o in (previewed(hair_objects(scene)) if objects is None else objects)]
    shadowed = [a for a in asked if a.shadows]
    size = max((int(a.shadow_map_size) for a in shadowed), default=Settings.shadow_map_size)
    blend_mode = max((a.blend_mode for a in asked), key=BLEND_MODE_ORDER.index, default="AUTO")
    knobs = {"lod": "auto", "shadows": bool(shadowed) or not asked,
             "shadow_map_size": int(size * SHADOW_MAP_SCALE[preview.quality]),
             "ambient_occlusion": any(a.ambient_occlusion for a in asked),
             "oit_technique": techniques.from_blender(preview.oit_technique),
             **{knob: getattr(preview, knob) for _technique, knob in techniques.knobs()},
             "meshes_cast_shadows": preview.meshes_cast_shadows,
             "hair_shadow_on_meshes": preview.hair_shadow_on_meshes,
             **BLEND_MODES[blend_mode], **QUALITY[preview.quality]}
    if navigating and preview.navigation_mode:
        knobs.update(NAVIGATION, lod_share_scale=min(max(float(share_scale), 0.0), 1.0))
    return Settings(**knobs, lod_full_strands=bool(full_strands))


def object_look(obj) -> ObjectLook:
    """One hair object's look from its ``hair_preview`` settings, its colours and highlights
    from its material where ``color_source`` says so and the material sets them (hair_material.py);
    the strands' own colour attribute still wins over the base colour in the shaders."""
    settings = obj.hair_preview
    values = {name: LOOK_CONVERTERS.get(name, _same)(getattr(settings, name)) for name in LOOK_PROPERTIES}
    if settings.color_source == "MATERIAL":
        values.update(material_look(obj))
    try:
        return ObjectLook(**values)
    except SettingsError as exc:
        raise HairError(f"object {obj.name!r}: {exc.message}") from None


def _same(value):
    return value
