"""A hair object's material read into the renderer's HairMaterial (render/hair_material.py), so
the preview takes its colours from what Cycles and EEVEE render instead of a second set of
panel colours.

Which material: a Curves object's slots in order, a particle-hair mesh's the slots its hair
particle systems name (its other slots colour the scalp). The first of those whose output's
Surface leads (through Mix/Add Shader and reroutes) to a Principled Hair BSDF gives that node's
inputs; else the first one's plain colour: a Principled BSDF's Base Color, else the material's
viewport display colour (``diffuse_color``). Inputs are read by identifier, then by name (the
Huang lobes are ``R lobe``/``TT lobe``/``TRT lobe`` by identifier, Reflection/Transmission/
Secondary Reflection by name in 4.0 to 5.3; Blender 3.4's node has neither and no ``model``).
A linked input previews at its unlinked value: the preview has one look per object, not a
shader graph. No per-point data is touched."""
from __future__ import annotations

from typing import Optional

from ..render.hair_material import HairMaterial, preview_look
from ..strands import HairError
from . import compat
from .hair_io import hair_particle_systems

HAIR_BSDF = "ShaderNodeBsdfHairPrincipled"
SURFACE_BSDF = "ShaderNodeBsdfPrincipled"
# shader nodes whose shader inputs lead on toward the BSDFs
PASS_THROUGH = ("ShaderNodeMixShader", "ShaderNodeAddShader", "NodeReroute")
MAX_UPSTREAM_NODES = 64           # a bound on the walk: node trees may be hand-made loops
# Blender's factory Principled BSDF (5.0+ adds one to every new material) and display colour
FACTORY_GREY = (0.8, 0.8, 0.8)
# HairMaterial field -> the node input, by identifier and then by name
SOCKETS = {
    "color": ("Color",), "melanin": ("Melanin",), "melanin_redness": ("Melanin Redness",),
    "tint": ("Tint",), "absorption": ("Absorption Coefficient",), "roughness": ("Roughness",),
    "radial_roughness": ("Radial Roughness",), "coat": ("Coat",), "ior": ("IOR",),
    "offset": ("Offset",), "random_color": ("Random Color",), "random_roughness": ("Random Roughness",),
    "aspect_ratio": ("Aspect Ratio",), "reflection": ("R lobe", "Reflection"),
    "transmission": ("TT lobe", "Transmission"), "secondary_reflection": ("TRT lobe", "Secondary Reflection"),
}


def _upstream(socket) -> list:
    return [link.from_node for link in socket.links if not getattr(link, "is_muted", False)]


def surface_bsdfs(material) -> tuple:
    """(the first Principled Hair BSDF, the first Principled BSDF) feeding the Cycles output's
    Surface, breadth first; None where there is none."""
    tree = material.node_tree if compat.uses_nodes(material) else None
    output = tree.get_output_node("CYCLES") if tree is not None else None
    surface = output.inputs.get("Surface") if output is not None else None
    queue, seen, found = (_upstream(surface) if surface is not None else []), set(), {}
    while queue and len(seen) < MAX_UPSTREAM_NODES:
        node = queue.pop(0)
        if node.as_pointer() in seen:
            continue
        seen.add(node.as_pointer())
        if node.mute or node.bl_idname in PASS_THROUGH:      # a muted node passes its shader inputs on
            queue.extend(n for s in node.inputs if s.type == "SHADER" or node.bl_idname == "NodeReroute"
                         for n in _upstream(s))
        elif node.bl_idname in (HAIR_BSDF, SURFACE_BSDF):
            found.setdefault(node.bl_idname, node)
        if HAIR_BSDF in found:
            break
    return found.get(HAIR_BSDF), found.get(SURFACE_BSDF)


def _input(node, keys):
    by_identifier = {s.identifier: s for s in node.inputs}
    by_name = {s.name: s for s in node.inputs}
    for key in keys:
        socket = by_identifier.get(key) or by_name.get(key)
        if socket is not None and hasattr(socket, "default_value"):
            value = socket.default_value
            return float(value) if isinstance(value, (int, float)) else tuple(value)[:3]
    return None


def read_hair_bsdf(node, name: str = "") -> HairMaterial:
    """A Principled Hair BSDF's inputs; an input this Blender's node lacks keeps the default."""
    values = {field: value for field, keys in SOCKETS.items() if (value := _input(node, keys)) is not None}
    return HairMaterial(model=getattr(node, "model", "CHIANG"), parametrization=node.parametrization,
                        name=name, **values)


def plain_colour(material, surface_bsdf) -> tuple:
    """A material's surface colour: the Principled BSDF's Base Color, unless it is still the
    factory grey while the display colour was set (a script or an artist that set
    ``diffuse_color`` on a new 5.x material, whose factory BSDF it never touched)."""
    display = tuple(material.diffuse_color)[:3]
    if surface_bsdf is None:
        return display
    base = _input(surface_bsdf, ("Base Color",))
    factory = all(abs(c - g) < 1e-6 for c, g in zip(base, FACTORY_GREY))
    changed = any(abs(c - g) > 1e-6 for c, g in zip(display, FACTORY_GREY))
    return display if factory and changed else base


def hair_materials(obj) -> list:
    """The materials that colour ``obj``'s hair, in slot order (see the module's docstring)."""
    slots = list(getattr(obj, "material_slots", ()))
    if obj.type != "CURVES":
        wanted = {m.particle_system.settings.material for m in hair_particle_systems(obj)}
        slots = [s for i, s in enumerate(slots) if i + 1 in wanted]
    return [s.material for s in slots if s.material is not None]


def hair_material(obj) -> Optional[HairMaterial]:
    """``obj``'s hair material as the renderer's HairMaterial, or None where it has none."""
    materials = hair_materials(obj)
    try:
        for material in materials:
            hair_bsdf, _surface = surface_bsdfs(material)
            if hair_bsdf is not None:
                return read_hair_bsdf(hair_bsdf, material.name)
        if materials:
            first = materials[0]
            return HairMaterial.plain(plain_colour(first, surface_bsdfs(first)[1]), first.name)
    except HairError as exc:
        raise HairError(f"object {obj.name!r}: {exc.message}") from None
    return None


def material_look(obj) -> dict:
    """The ObjectLook fields ``obj``'s material sets (empty: no material)."""
    material = hair_material(obj)
    return {} if material is None else preview_look(material)
