"""Blender hair ⇄ StrandSet, moved with foreach_get/foreach_set and numpy.

Curves objects are read through the evaluated depsgraph (geometry nodes and
animation applied) and transformed to world space. ``radius`` becomes
thickness = 2 × radius (the .hair convention is a diameter); an ``opacity``
attribute becomes transparency = 1 − opacity. Legacy particle hair is turned
into a temporary Curves object by Blender's own converter (children
included), read the same way, and removed.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..strands import HairError, StrandSet
from . import compat

COLOR_TYPES = ("FLOAT_COLOR", "BYTE_COLOR")
DEFAULT_RADIUS = 0.01  # what Blender assumes for hair curves without a radius attribute
SURFACE_UV = "surface_uv_coordinate"  # Blender's per-curve root UV on the surface mesh
CURVE_TYPES = ("catmull_rom", "poly", "bezier", "nurbs")   # Blender's curve_type values, in order
DEFAULT_RESOLUTION = 12   # Blender's evaluated segments per control segment without a resolution attribute


def _attribute_values(curves, attr, width: int) -> np.ndarray:
    """An attribute's first ``width`` components per point as float32, (P,)
    for width 1 and (P, width) otherwise: an array of its own that the caller
    may change in place."""
    count = len(attr.data)
    field = {"FLOAT_COLOR": "color", "BYTE_COLOR": "color", "FLOAT_VECTOR": "vector",
             "FLOAT": "value"}.get(attr.data_type)
    if field is None:
        raise HairError(f"attribute {attr.name!r} is {attr.data_type}; expected a float or colour attribute")
    per = {"color": 4, "vector": 3, "value": 1}[field]
    values = np.empty(count * per, dtype=np.float32)
    attr.data.foreach_get(field, values)
    if (per, width) == (4, 3):
        values = rgb_in_place(values)
    else:
        values = values.reshape(count, per)[:, :width]
        if width == 1:
            values = values[:, 0]
    if attr.domain == "CURVE":
        sizes = np.diff(_offsets(curves))
        values = np.repeat(values, sizes, axis=0)
    elif attr.domain != "POINT":
        raise HairError(f"attribute {attr.name!r} is on the {attr.domain} domain; use POINT or CURVE")
    return values


def rgb_in_place(rgba: np.ndarray) -> np.ndarray:
    """The RGB of a flat float32 RGBA buffer as a (P, 3) view of its head,
    packed in place: no second buffer, and about a sixth of the time of
    numpy's strided ``[:, :3]`` copy.

    Row i moves as one 16-byte item from byte 16i to byte 12i, rows in
    order; its alpha lands on row i + 1's red, which row i + 1 then writes.
    Every write lands at or before the bytes still to be read, and numpy
    copies a 1-D array whose strides point the same way in order (it makes a
    temporary only for other overlaps), so the packing is exact.
    """
    n = len(rgba) // 4
    packed = np.ndarray((n,), "V16", buffer=rgba, strides=(12,))
    np.copyto(packed, rgba.view("V16"))
    return rgba[: 3 * n].reshape(n, 3)


def _offsets(curves) -> np.ndarray:
    offsets = np.empty(len(curves.curves) + 1, dtype=np.int32)
    curves.curve_offset_data.foreach_get("value", offsets)
    return offsets


def curve_positions(curves) -> tuple:
    """(positions (P, 3) float32 in the curves' own space, offsets (S + 1)): one foreach_get each."""
    positions = np.empty(len(curves.points) * 3, dtype=np.float32)
    curves.attributes["position"].data.foreach_get("vector", positions)
    return positions.reshape(-1, 3), _offsets(curves)


def point_floats(curves, name: str):
    """A point-domain float or vector attribute (NURBS weights, Bézier handles) as (P,) or
    (P, 3) float32 in the curves' space, or None where the curves have none."""
    attr = curves.attributes.get(name)
    width = {"FLOAT": 1, "FLOAT_VECTOR": 3}.get(getattr(attr, "data_type", None))
    if width is None or attr.domain != "POINT":
        return None
    values = np.empty(len(attr.data) * width, dtype=np.float32)
    attr.data.foreach_get("value" if width == 1 else "vector", values)
    return values if width == 1 else values.reshape(-1, 3)


def color_attribute(curves, name: str = ""):
    """The named colour attribute, else the first colour attribute by name (Blender 4.2
    lists attributes by domain, 5.x in creation order), else None."""
    attrs = curves.attributes
    if name:
        if name not in attrs:
            raise HairError(f"colour attribute {name!r} not found on {curves.name!r}")
        return attrs[name]
    colours = [a for a in attrs if a.data_type in COLOR_TYPES and not a.name.startswith(".")]
    return min(colours, key=lambda a: a.name, default=None)


def curves_to_strands(curves, matrix=None, color_name: str = "", name: str = "", positions=None,
                      surface_uv: bool = False) -> StrandSet:
    """A Curves datablock (already evaluated) to a StrandSet in world space; ``positions``
    (P, 3) float32 in the curves' space replace the curves' own (a simulated frame), every
    other attribute is the curves'. ``surface_uv``: each curve's surface UV (Blender's
    ``surface_uv_coordinate``, where it has one) as the UV of its points (what a TressFX
    export writes as strand UVs; the preview has no use for it).

    Each array is read by one foreach_get into a buffer of its own and then
    changed in place (radius to diameter, opacity to transparency, RGBA to
    RGB): short of a world transform, nothing is copied after Blender fills it.
    """
    m = None if matrix is None else np.array(matrix, dtype=np.float64)
    scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) if m is not None and m.any() else 1.0
    n_points = len(curves.points)
    if positions is None:
        positions, _ = curve_positions(curves)
    elif positions.shape != (n_points, 3):
        raise HairError(f"{len(positions)} simulated points for curves of {n_points} points")
    arrays = {}
    radius = curves.attributes.get("radius")
    thickness = (_attribute_values(curves, radius, 1) if radius is not None
                 else np.full(n_points, DEFAULT_RADIUS, np.float32))
    thickness *= 2.0
    if scale != 1.0:
        thickness *= np.float32(scale)
    arrays["thickness"] = thickness
    colour = color_attribute(curves, color_name)
    if colour is not None:
        arrays["color"] = _attribute_values(curves, colour, 3)
    opacity = curves.attributes.get("opacity")
    if opacity is not None:
        transparency = _attribute_values(curves, opacity, 1)
        arrays["transparency"] = np.subtract(1.0, transparency, out=transparency)
    uv = curves.attributes.get(SURFACE_UV) if surface_uv else None
    if uv is not None and uv.domain == "CURVE" and uv.data_type == "FLOAT2":
        per_curve = np.empty(len(uv.data) * 2, np.float32)
        uv.data.foreach_get("vector", per_curve)
        arrays["uv"] = np.repeat(per_curve.reshape(-1, 2), np.diff(_offsets(curves)), axis=0)
    strands = StrandSet(points=positions, offsets=_offsets(curves),
                        name=name or curves.name, **arrays)
    strands.meta["curve"] = curve_form(curves)
    return strands if m is None else strands.transformed(m)


def curve_values(curves, name: str, default: int) -> np.ndarray:
    """A curve-domain integer attribute (curve_type, resolution, nurbs_order, knots_mode,
    cyclic) per curve, ``default`` where the curves have none."""
    attr = curves.attributes.get(name)
    if attr is None or attr.domain != "CURVE":
        return np.full(len(curves.curves), default, np.int32)
    values = np.empty(len(attr.data), np.int32)
    attr.data.foreach_get("value", values)
    return values


def curve_form(curves) -> dict:
    """How Blender draws these curves: {"type": one of CURVE_TYPES, or "mixed"; "resolution":
    the largest}. Hair Curves are Catmull-Rom of resolution 12 unless their attributes say
    otherwise (render/curve_subdivision.py draws them so)."""
    kinds = np.unique(curve_values(curves, "curve_type", 0))
    kind = CURVE_TYPES[int(kinds[0])] if len(kinds) == 1 and 0 <= kinds[0] < len(CURVE_TYPES) else "mixed"
    resolution = curve_values(curves, "resolution", DEFAULT_RESOLUTION).max(initial=1)
    return {"type": kind, "resolution": int(max(resolution, 1))}


def object_color_name(obj) -> str:
    settings = getattr(obj, "hair_preview", None)
    return getattr(settings, "color_attribute", "") if settings is not None else ""


def object_to_strands(obj, depsgraph=None, evaluated: bool = True, positions=None,
                      surface_uv: bool = False) -> StrandSet:
    """A Curves object, or a mesh with hair particle systems, to a world-space StrandSet
    (its level-of-detail override, if any, in ``meta['lod']``); ``positions``: a Curves
    object's points in object space instead of its curves' own, ``surface_uv``: with the
    curves' surface UVs (see curves_to_strands)."""
    strands = _object_strands(obj, depsgraph or bpy.context.evaluated_depsgraph_get(), evaluated, positions,
                              surface_uv)
    lod = getattr(getattr(obj, "hair_preview", None), "lod", "AUTO")
    if lod != "AUTO":
        strands.meta["lod"] = lod.lower()
    return strands


def _object_strands(obj, depsgraph, evaluated: bool, positions, surface_uv: bool) -> StrandSet:
    if obj.type == "CURVES":
        source = obj.evaluated_get(depsgraph) if evaluated else obj
        try:
            return curves_to_strands(source.data, source.matrix_world, object_color_name(obj), obj.name,
                                     positions, surface_uv).validate()
        except HairError as exc:
            raise HairError(f"object {obj.name!r}: {exc.message}") from None
    if hair_particle_systems(obj):
        return particle_hair_to_strands(obj, depsgraph)
    raise HairError(f"object {obj.name!r} ({obj.type}) holds no hair curves or hair particles")


def hair_particle_systems(obj) -> list:
    return [m for m in getattr(obj, "modifiers", ())
            if m.type == "PARTICLE_SYSTEM" and m.particle_system.settings.type == "HAIR"]


def particle_hair_to_strands(obj, depsgraph) -> StrandSet:
    """Every hair particle system of ``obj`` (evaluated, children included)."""
    from ..strands import concatenate
    sets = []
    view_layer = bpy.context.view_layer
    for index, modifier in enumerate(hair_particle_systems(obj)):
        obj.particle_systems.active_index = list(obj.particle_systems).index(modifier.particle_system)
        before = set(bpy.data.objects)
        with bpy.context.temp_override(object=obj, active_object=obj, selected_objects=[obj],
                                       selected_editable_objects=[obj], view_layer=view_layer):
            bpy.ops.curves.convert_from_particle_system()
        created = [o for o in bpy.data.objects if o not in before]
        try:
            for tmp in created:
                settings = modifier.particle_system.settings
                strands = curves_to_strands(tmp.data, tmp.matrix_world, name=f"{obj.name}/{modifier.name}")
                strands.thickness = _particle_thickness(strands, settings)
                sets.append(strands)
        finally:
            for tmp in created:
                data = tmp.data
                bpy.data.objects.remove(tmp)
                if data is not None and data.users == 0:
                    bpy.data.hair_curves.remove(data)
    if not sets:
        raise HairError(f"object {obj.name!r}: its hair particle systems produced no strands")
    return concatenate(sets, name=obj.name).validate()


def _particle_thickness(strands: StrandSet, settings) -> np.ndarray:
    """Particle hair has no radius attribute: interpolate root→tip radius."""
    counts = strands.points_per_strand
    local = np.arange(strands.point_count) - np.repeat(strands.offsets[:-1], counts)
    t = local / np.maximum(np.repeat(counts - 1, counts), 1)
    scale = settings.radius_scale
    radius = scale * (settings.root_radius + (settings.tip_radius - settings.root_radius) * t)
    return (2.0 * radius).astype(np.float32)


def strands_to_curves(strands: StrandSet, name: str, color_name: str = "Color"):
    """A new Curves datablock holding ``strands`` (positions as given)."""
    strands.validate()
    curves = bpy.data.hair_curves.new(name)
    if not compat.has_curves_add(curves):
        raise HairError("this Blender has no Curves.add_curves (needs Blender 4.1+)")
    curves.add_curves(strands.points_per_strand.astype(np.int32).tolist())
    curves.attributes["position"].data.foreach_set("vector", strands.points.ravel())
    if strands.thickness is not None:
        radius = curves.attributes.get("radius") or curves.attributes.new("radius", "FLOAT", "POINT")
        radius.data.foreach_set("value", (0.5 * strands.thickness).astype(np.float32))
    if strands.color is not None:
        colour = curves.attributes.new(color_name, "FLOAT_COLOR", "POINT")
        rgba = np.concatenate([strands.color, np.ones((strands.point_count, 1), np.float32)], axis=1)
        colour.data.foreach_set("color", rgba.ravel())
    if strands.uv is not None:
        uv = curves.attributes.new(SURFACE_UV, "FLOAT2", "CURVE")
        uv.data.foreach_set("vector", strands.uv[strands.offsets[:-1]].ravel())
    if strands.transparency is not None and bool(np.any(strands.transparency != 0.0)):
        opacity = curves.attributes.new("opacity", "FLOAT", "POINT")
        opacity.data.foreach_set("value", (1.0 - strands.transparency).astype(np.float32))
    return curves


def add_curves_object(strands: StrandSet, name: str, collection=None):
    obj = bpy.data.objects.new(name, strands_to_curves(strands, name))
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def hair_objects(scene, selected_only: bool = False, view_layer=None) -> list:
    """Objects that carry hair: Curves objects and meshes with hair particles."""
    objs = [o for o in scene.objects if o.type == "CURVES" or hair_particle_systems(o)]
    if selected_only:
        layer = view_layer or bpy.context.view_layer
        objs = [o for o in objs if o.select_get(view_layer=layer)]
    return [o for o in objs if not o.hide_render]
