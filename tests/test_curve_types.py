"""Curve types and resolution as Blender has them (issue 28): read into the hair's curve form,
our Catmull-Rom evaluation held to Blender's own evaluated positions, and ``--evaluated-curves``
exports writing those points (control points by default)."""
import bpy
import numpy as np
import pytest

from helpers import run_cli
from hair_preview.addon.blender import evaluated_curves, hair_export, hair_io, live_updates
from hair_preview.addon.blender.evaluated_curves import _resample_tree
from hair_preview.addon.curve_eval import evaluated
from hair_preview.addon.formats import hair_format
from hair_preview.addon.strands import StrandSet

pytestmark = pytest.mark.usefixtures("addon")


def _curves(counts=(4, 4, 6), seed=0):
    rng = np.random.default_rng(seed)
    points = np.cumsum(rng.normal(scale=0.05, size=(sum(counts), 3)), axis=0)
    obj = hair_io.add_curves_object(StrandSet.from_counts(points, list(counts)), "Hair")
    return obj


def _set_resolution(obj, values) -> None:
    attr = obj.data.attributes.get("resolution") or obj.data.attributes.new("resolution", "INT", "CURVE")
    attr.data.foreach_set("value", np.asarray(values, np.int32))


def _set_types(obj, kind: str, indices=None) -> None:
    """Blender's own type change (handles and caches with it); Blender 4.2 has none: skipped."""
    if not hasattr(obj.data, "set_types"):
        pytest.skip("this Blender has no Curves.set_types (4.2, 4.3: tests/test_real_blender.py converts by nodes)")
    obj.data.set_types(type=kind, indices=list(range(len(obj.data.curves))) if indices is None else indices)


def _set_handles(obj, points: np.ndarray) -> None:
    """Free Bézier handles a third of the way to each neighbour (Python's set_types makes none)."""
    tangent = np.gradient(points, axis=0) / 3.0
    for name, sign in (("handle_left", -1.0), ("handle_right", 1.0)):
        attr = obj.data.attributes.get(name) or obj.data.attributes.new(name, "FLOAT_VECTOR", "POINT")
        attr.data.foreach_set("vector", (points + sign * tangent).astype(np.float32).ravel())


def _blender_points(obj) -> np.ndarray:
    """Blender's evaluated points: its own Resample Curve (Evaluated) on the object."""
    obj.modifiers.new("eval", "NODES").node_group = _resample_tree()
    try:
        data = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        out = np.empty(len(data.points) * 3, np.float32)
        data.attributes["position"].data.foreach_get("vector", out)
    finally:
        obj.modifiers.remove(obj.modifiers["eval"])
    return out.reshape(-1, 3)


def test_the_curve_form_is_read_from_the_curves(empty_scene):
    obj = _curves()
    assert hair_io.object_to_strands(obj).meta["curve"] == {"type": "catmull_rom", "resolution": 12}
    _set_resolution(obj, [3, 7, 5])
    assert hair_io.object_to_strands(obj).meta["curve"] == {"type": "catmull_rom", "resolution": 7}
    _set_types(obj, "POLY")
    assert hair_io.object_to_strands(obj).meta["curve"] == {"type": "poly", "resolution": 7}
    _set_types(obj, "CATMULL_ROM", [0])
    assert hair_io.object_to_strands(obj).meta["curve"]["type"] == "mixed"


@pytest.mark.parametrize("resolution", [12, 5])
def test_our_catmull_rom_is_blenders(empty_scene, resolution):
    obj = _curves()
    _set_resolution(obj, [resolution] * 3)
    ours = evaluated(hair_io.object_to_strands(obj), resolution)
    np.testing.assert_allclose(ours.points, _blender_points(obj), atol=2e-6)
    assert list(ours.points_per_strand) == [3 * resolution + 1, 3 * resolution + 1, 5 * resolution + 1]


def test_export_writes_control_points_unless_asked_and_bezier_by_blender(empty_scene, tmp_path):
    obj = _curves()
    control = hair_io.object_to_strands(obj)
    hair_export.export_hair(str(tmp_path / "control.hair"), [obj])
    np.testing.assert_array_equal(hair_format.read(str(tmp_path / "control.hair")).strands.points, control.points)
    hair_export.export_hair(str(tmp_path / "smooth.hair"), [obj], evaluated_curves=True)
    np.testing.assert_allclose(hair_format.read(str(tmp_path / "smooth.hair")).strands.points,
                               _blender_points(obj), atol=2e-6)
    _set_types(obj, "BEZIER")                                      # Blender evaluates it
    _set_handles(obj, control.points)
    expected = _blender_points(obj)
    assert np.ptp(expected, axis=0).min() > 0.01, "a real curve, not collapsed handles"
    hair_export.export_hair(str(tmp_path / "bezier.hair"), [obj], evaluated_curves=True)
    np.testing.assert_allclose(hair_format.read(str(tmp_path / "bezier.hair")).strands.points, expected, atol=1e-6)
    assert [m.name for m in obj.modifiers] == [], "the temporary modifier is gone"


@pytest.mark.parametrize("resolution", [12, 4])
def test_bezier_is_drawn_as_blender_evaluates_it(empty_scene, resolution):
    obj = _curves()
    obj.location = (0.3, -0.2, 0.1)
    obj.scale = (2.0, 1.0, 1.0)
    control = hair_io.object_to_strands(obj)
    _set_types(obj, "BEZIER")
    _set_resolution(obj, [resolution] * 3)
    _set_handles(obj, hair_io.curve_positions(obj.data)[0])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    drawn = hair_export.object_strands(obj, depsgraph, drawn=True)
    matrix = np.array(obj.matrix_world)
    expected = _blender_points(obj) @ matrix[:3, :3].T + matrix[:3, 3]
    assert list(drawn.points_per_strand) == [3 * resolution + 1, 3 * resolution + 1, 5 * resolution + 1]
    np.testing.assert_allclose(drawn.points, expected, atol=2e-6)
    assert "curve" not in drawn.meta, "drawn as the polyline it now is"
    np.testing.assert_array_equal(
        hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get()).points_per_strand,
        control.points_per_strand, err_msg="exports keep the control points")


def _set_curve_ints(obj, name: str, kind: str, values) -> None:
    attr = obj.data.attributes.get(name) or obj.data.attributes.new(name, kind, "CURVE")
    attr.data.foreach_set("value", np.asarray(values, np.int32))


@pytest.mark.parametrize("order, knots, weighted", [(4, 0, False), (4, 1, True), (2, 1, False), (3, 0, True),
                                                    (5, 1, False), (4, 2, False), (3, 3, True), (2, 2, False)])
def test_nurbs_is_drawn_as_blender_evaluates_it(empty_scene, order, knots, weighted):
    obj = _curves(counts=(4, 5, 7))
    _set_types(obj, "NURBS")
    _set_resolution(obj, [6, 3, 6])
    _set_curve_ints(obj, "nurbs_order", "INT8", [order] * 3)
    _set_curve_ints(obj, "knots_mode", "INT8", [knots] * 3)
    if weighted:
        attr = obj.data.attributes.get("nurbs_weight") or obj.data.attributes.new("nurbs_weight", "FLOAT", "POINT")
        attr.data.foreach_set("value", np.random.default_rng(3).uniform(0.3, 2.0, len(obj.data.points)))
    expected = _blender_points(obj)
    drawn = hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get(), drawn=True)
    assert drawn.point_count == len(expected)
    np.testing.assert_allclose(drawn.points, expected, atol=2e-6)


def test_a_nurbs_strand_shorter_than_its_order_keeps_its_points(empty_scene):
    obj = _curves(counts=(3, 6, 4))
    _set_types(obj, "NURBS")
    _set_curve_ints(obj, "nurbs_order", "INT8", [4, 4, 4])
    expected = _blender_points(obj)
    drawn = hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get(), drawn=True)
    assert drawn.points_per_strand[0] == 3
    np.testing.assert_allclose(drawn.points, expected, atol=2e-6)


def test_the_overlay_draws_bezier_at_its_evaluated_points(empty_scene):
    obj = _curves()
    _set_types(obj, "BEZIER")
    _set_resolution(obj, [6] * 3)
    _set_handles(obj, hair_io.curve_positions(obj.data)[0])
    expected = _blender_points(obj)
    live_updates.TRACKER.records.clear()
    record = live_updates.TRACKER.strands(obj, bpy.context.evaluated_depsgraph_get())
    assert record.error is None
    np.testing.assert_allclose(record.strands.points, expected, atol=2e-6)


def test_drawn_catmull_rom_and_simulated_bezier_keep_their_control_points(empty_scene):
    obj = _curves()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    drawn = hair_export.object_strands(obj, depsgraph, drawn=True)
    assert drawn.meta["curve"]["type"] == "catmull_rom", "evaluated on the GPU"
    np.testing.assert_array_equal(drawn.points, hair_io.object_to_strands(obj).points)
    _set_types(obj, "BEZIER")
    _set_handles(obj, hair_io.curve_positions(obj.data)[0])
    source = obj.evaluated_get(depsgraph)
    strands = hair_io.object_to_strands(obj)
    assert evaluated_curves.drawn_strands(source, strands, simulated=True) is strands


def test_export_verb_takes_evaluated_curves(empty_scene, tmp_path):
    obj = _curves()
    expected = _blender_points(obj)
    blend = tmp_path / "curves.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    res = run_cli("export", blend, tmp_path / "out.hair", "--evaluated-curves")
    assert res.returncode == 0, res.stderr
    np.testing.assert_allclose(hair_format.read(str(tmp_path / "out.hair")).strands.points, expected, atol=2e-6)
