"""Hair curves as Blender evaluates them, for ``export --evaluated-curves`` (and the File menu
exports' *Evaluated Curves*): Catmull-Rom curves (Blender's hair default) by the same spline
in numpy (curve_eval.py, held to Blender's own in tests/test_curve_types.py), poly curves as
they are, and Bézier, NURBS or mixed curves by Blender itself: a Resample Curve (Evaluated)
node after the object's own modifiers for as long as it takes to read the hair. Exports
write control points unless asked. What the overlay and headless frames draw
(``drawn_strands``): Catmull-Rom as control points (the GPU evaluates them), Bézier and open
NURBS evaluated here (a draw handler may not add a modifier), cyclic or custom-knot NURBS and
mixed curves through their control points."""
from __future__ import annotations

import bpy
import numpy as np

from ..curve_eval import bezier_evaluated, evaluated, nurbs_evaluated
from ..strands import StrandSet
from . import compat
from .hair_io import DEFAULT_RESOLUTION, curve_values, point_floats

NURBS_KNOTS = (0, 1, 2, 3)   # knots_mode Normal, Endpoint, Bézier, Endpoint Bézier (not Custom, 4.4 on)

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
        return evaluated(strands, curve_values(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data,
                                               "resolution", DEFAULT_RESOLUTION))
    return _by_blender(obj, read)


def _world(vectors: np.ndarray, matrix) -> np.ndarray:
    m = np.array(matrix, dtype=np.float64)
    return vectors @ m[:3, :3].T.astype(np.float32) + m[:3, 3].astype(np.float32)


def _any_cyclic(curves) -> bool:
    attr = curves.attributes.get("cyclic")
    if attr is None or attr.domain != "CURVE":
        return False
    values = np.empty(len(attr.data), bool)
    attr.data.foreach_get("value", values)
    return bool(values.any())


def drawn_strands(source, strands: StrandSet, simulated: bool) -> StrandSet:
    """``strands`` (the evaluated Curves object ``source``'s hair, world space) in the form the
    renderer draws: Bézier curves at their evaluated points from the curves' handles, open
    NURBS from their orders, knot modes and weights (not custom knots), unless the points are
    ``simulated`` (the handles and weights belong to the rest pose); every other form as it is
    (render/curve_subdivision.py evaluates Catmull-Rom on the GPU)."""
    curve = strands.meta.get("curve")
    if simulated or source.type != "CURVES" or not curve or curve["type"] not in ("bezier", "nurbs"):
        return strands
    curves = source.data
    resolution = curve_values(curves, "resolution", DEFAULT_RESOLUTION)
    if curve["type"] == "bezier":
        left, right = point_floats(curves, "handle_left"), point_floats(curves, "handle_right")
        if left is None or right is None:
            return strands
        matrix = source.matrix_world
        return bezier_evaluated(strands, _world(left, matrix), _world(right, matrix), resolution)
    knots = curve_values(curves, "knots_mode", 0)
    if _any_cyclic(curves) or not np.isin(knots, NURBS_KNOTS).all():
        return strands
    return nurbs_evaluated(strands, resolution, curve_values(curves, "nurbs_order", 4), knots,
                           point_floats(curves, "nurbs_weight"), per_span=compat.nurbs_resolution_per_span())
