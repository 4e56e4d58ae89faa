"""Hair curves as Blender evaluates them, for ``export --evaluated-curves`` (and the File menu
exports' *Evaluated Curves*): Catmull-Rom curves (Blender's hair default) by the same spline
in numpy (curve_eval.py, held to Blender's own in tests/test_curve_types.py), poly curves as
they are, and Bézier, NURBS or mixed curves by Blender itself: a Resample Curve (Evaluated)
node after the object's own modifiers for as long as it takes to read the hair. Exports
write control points unless asked."""
from __future__ import annotations

import bpy

from ..curve_eval import evaluated
from ..strands import StrandSet

TREE = ".hair_preview_evaluated_curves"
MODIFIER = "Hair Preview evaluated curves"


def _resample_tree():
    tree = bpy.data.node_groups.get(TREE)
    if tree is not None:
        return tree
    tree = bpy.data.node_groups.new(TREE, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    resample = tree.nodes.new("GeometryNodeResampleCurve")
    if hasattr(resample, "mode"):
        resample.mode = "EVALUATED"                      # Blender 4.x: a node property
    else:
        resample.inputs["Mode"].default_value = "Evaluated"   # 5.x: a menu socket
    tree.links.new(given.outputs[0], resample.inputs[0])
    tree.links.new(resample.outputs[0], out.inputs[0])
    return tree


def _by_blender(obj, read) -> StrandSet:
    """``read(evaluated object)`` of ``obj`` with a Resample Curve (Evaluated) modifier after its
    own, removed again. (On a copy of the object Blender evaluates Bézier curves to zeros.)"""
    modifier = obj.modifiers.new(MODIFIER, "NODES")
    try:
        modifier.node_group = _resample_tree()
        return read(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()))
    finally:
        obj.modifiers.remove(modifier)


def evaluated_strands(obj, strands: StrandSet, read) -> StrandSet:
    """``strands`` (``obj``'s hair) at Blender's evaluated points; ``read(evaluated object)``
    reads a Curves object as the caller does (hair_io.curves_to_strands with its options)."""
    curve = strands.meta.get("curve")
    if obj.type != "CURVES" or not curve or curve["type"] == "poly":
        return strands
    if curve["type"] == "catmull_rom":
        return evaluated(strands, curve["resolution"])
    return _by_blender(obj, read)
