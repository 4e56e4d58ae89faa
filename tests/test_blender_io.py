"""Blender hair in and out, inside the real bpy module."""
import os
import shutil

import bpy
import numpy as np
import pytest

from hair_preview.addon.blender import hair_io
from hair_preview.addon.formats import hair_format
from helpers import random_strands


pytestmark = pytest.mark.usefixtures("addon")


def _curves_object(strands, name="Hair"):
    return hair_io.add_curves_object(strands, name)


def test_curves_to_strands_applies_world_transform_radius_and_colour(empty_scene):
    s = random_strands(40, seed=11)
    obj = _curves_object(s)
    obj.location = (1.0, -2.0, 0.5)
    obj.rotation_euler = (0.3, 0.0, 1.1)
    obj.scale = (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    out = hair_io.object_to_strands(obj)
    m = np.array(obj.matrix_world)
    assert np.allclose(out.points, s.points @ m[:3, :3].T + m[:3, 3], atol=1e-5)
    assert np.allclose(out.thickness, s.thickness * 2.0, rtol=1e-6)
    assert np.array_equal(out.color, s.color)
    assert np.allclose(out.transparency, s.transparency, atol=1e-6)
    assert np.array_equal(out.offsets, s.offsets)


def test_colour_attribute_curve_domain_byte_colour_and_named_setting(empty_scene):
    s = random_strands(10, seed=2, attributes=False)
    obj = _curves_object(s)
    curves = obj.data
    per_curve = np.random.default_rng(0).random((10, 4)).astype(np.float32)
    # made first and on the point domain, yet second by name: "tint" is the default on every Blender
    byte = curves.attributes.new("veil", "BYTE_COLOR", "POINT")
    byte.data.foreach_set("color", np.full(s.point_count * 4, 0.5, np.float32))
    attr = curves.attributes.new("tint", "FLOAT_COLOR", "CURVE")
    attr.data.foreach_set("color", per_curve.ravel())
    out = hair_io.object_to_strands(obj)
    assert np.array_equal(out.color, np.repeat(per_curve[:, :3], s.points_per_strand, axis=0))
    obj.hair_preview.color_attribute = "veil"
    assert np.allclose(hair_io.object_to_strands(obj).color, 0.5, atol=0.01)
    obj.hair_preview.color_attribute = "missing"
    with pytest.raises(hair_io.HairError, match="colour attribute 'missing' not found"):
        hair_io.object_to_strands(obj)


def test_evaluated_depsgraph_applies_geometry_nodes_and_animation(empty_scene):
    s = random_strands(8, seed=4, attributes=False)
    obj = _curves_object(s)
    tree = bpy.data.node_groups.new("Lift", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes = tree.nodes
    inp, outp = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    setpos = nodes.new("GeometryNodeSetPosition")
    setpos.inputs["Offset"].default_value = (0.0, 0.0, 1.0)
    tree.links.new(inp.outputs[0], setpos.inputs["Geometry"])
    tree.links.new(setpos.outputs["Geometry"], outp.inputs[0])
    obj.modifiers.new("Lift", "NODES").node_group = tree
    obj.location = (0, 0, 0)
    obj.keyframe_insert("location", frame=1)
    obj.location = (3.0, 0, 0)
    obj.keyframe_insert("location", frame=11)
    empty_scene.frame_set(11)
    out = hair_io.object_to_strands(obj)
    assert np.allclose(out.points, s.points + [3.0, 0.0, 1.0], atol=1e-5)
    raw = hair_io.object_to_strands(obj, evaluated=False)
    assert np.allclose(raw.points, s.points + [3.0, 0.0, 0.0], atol=1e-5)


@pytest.mark.parametrize("children", [False, True])
def test_particle_hair_is_read(empty_scene, children):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, location=(4.0, 0.0, 0.0))
    mesh = bpy.context.active_object
    settings = mesh.modifiers.new("hair", "PARTICLE_SYSTEM").particle_system.settings
    settings.type = "HAIR"
    settings.count = 30
    settings.hair_length = 0.5
    if children:
        settings.child_type = "INTERPOLATED"
        settings.child_percent = 4
    depsgraph = bpy.context.evaluated_depsgraph_get()
    psys = mesh.evaluated_get(depsgraph).particle_systems[0]
    expected = len(psys.child_particles) if children else len(psys.particles)
    out = hair_io.object_to_strands(mesh)
    assert out.strand_count == expected > 0
    dist = np.linalg.norm(out.points - [4.0, 0.0, 0.0], axis=1)
    assert dist.min() > 0.9 and dist.max() < 1.6
    assert (out.thickness >= 0).all() and (out.thickness[out.offsets[:-1]] > 0).all()
    assert [o.type for o in bpy.data.objects] == ["MESH"], "temporary curves left behind"


def test_import_export_operators_round_trip_bit_exact(empty_scene, tmp_path):
    s = random_strands(60, seed=8)
    src, dst = tmp_path / "in.hair", tmp_path / "out.hair"
    hair_format.write(str(src), s)
    assert bpy.ops.import_scene.cem_yuksel_hair(filepath=str(src)) == {"FINISHED"}
    assert bpy.ops.export_scene.cem_yuksel_hair(filepath=str(dst)) == {"FINISHED"}
    back = hair_format.read(str(dst)).strands
    for key in ("points", "offsets", "thickness", "color"):
        assert np.array_equal(getattr(back, key), getattr(s, key)), key
    # transparency travels as Blender's opacity = 1 - transparency: exact to float32 rounding
    assert np.allclose(back.transparency, s.transparency, rtol=0, atol=6e-8)
    assert bpy.ops.export_scene.cem_yuksel_hair(filepath=str(dst), up_axis="Y", extended=False) == {"FINISHED"}
    yup = hair_format.read(str(dst))
    assert yup.format == "hair"
    assert np.allclose(yup.strands.points, s.points[:, [0, 2, 1]] * [1, 1, -1], atol=1e-6)


def test_tressfx_import_makes_one_object_per_group(empty_scene, tressfx_dir):
    path = os.path.join(tressfx_dir, "ponytail", "ponytail.tfxproj")
    assert bpy.ops.import_scene.tressfx(filepath=path) == {"FINISHED"}
    objs = [o for o in bpy.data.objects if o.type == "CURVES"]
    assert sorted(o.name for o in objs) == ["back", "front-and-top", "side", "tail"]
    assert sum(len(o.data.curves) for o in objs) == 4714 * 5
    side = hair_io.object_to_strands(bpy.data.objects["side"])
    assert side.points[:, 2].max() > side.points[:, 1].max(), "Y-up asset was not turned Z-up"
    assert side.points[:, 2].max() == pytest.approx(1.24, abs=0.02)


def test_tressfx_import_refuses_a_project_reaching_outside_unless_allowed(empty_scene, tressfx_dir, tmp_path):
    (tmp_path / "outside").mkdir()
    (tmp_path / "project").mkdir()
    shutil.copy(os.path.join(tressfx_dir, "ponytail", "tail.tfx"), tmp_path / "outside" / "guides.tfx")
    proj = tmp_path / "project" / "p.tfxproj"
    proj.write_text("../outside/guides.tfx 1 0.4 5.0\n")
    with pytest.raises(RuntimeError, match="outside the project's folder"):   # the operator's ERROR report
        bpy.ops.import_scene.tressfx(filepath=str(proj))
    assert not [o for o in bpy.data.objects if o.type == "CURVES"]
    assert bpy.ops.import_scene.tressfx(filepath=str(proj), allow_outside=True) == {"FINISHED"}
    assert sum(len(o.data.curves) for o in bpy.data.objects if o.type == "CURVES") == 255 * 2


def test_export_errors_are_reported_not_raised(empty_scene, tmp_path):
    dst = tmp_path / "none.hair"
    with pytest.raises(RuntimeError, match="no hair objects"):
        bpy.ops.export_scene.cem_yuksel_hair(filepath=str(dst))
    assert not dst.exists()
    with pytest.raises(RuntimeError, match="not a .hair file"):
        bad = tmp_path / "bad.hair"
        bad.write_bytes(b"NOPE" * 64)
        bpy.ops.import_scene.cem_yuksel_hair(filepath=str(bad))


def test_object_lod_override_reaches_the_strands(empty_scene):
    obj = _curves_object(random_strands(5, seed=9))
    assert "lod" not in hair_io.object_to_strands(obj).meta
    obj.hair_preview.lod = "VOLUME"
    assert hair_io.object_to_strands(obj).meta["lod"] == "volume"


@pytest.mark.parametrize("n", [0, 1, 2, 3, 1000, 100_003])
def test_rgb_in_place_packs_exactly_into_the_same_buffer(n):
    rgba = np.random.default_rng(n).random(4 * n).astype(np.float32)
    expected = rgba.reshape(n, 4)[:, :3].copy()
    rgb = hair_io.rgb_in_place(rgba)
    assert rgb.shape == (n, 3) and rgb.flags.c_contiguous and np.array_equal(rgb, expected)
    assert n == 0 or np.shares_memory(rgb, rgba)


def test_read_arrays_are_exact_after_in_place_conversion(empty_scene):
    s = random_strands(5000, seed=12)
    obj = _curves_object(s)
    obj.scale = (3.0, 3.0, 3.0)
    bpy.context.view_layer.update()
    out = hair_io.object_to_strands(obj)
    radius = (0.5 * s.thickness).astype(np.float32)
    assert np.array_equal(out.thickness, (np.float32(2.0) * radius) * np.float32(3.0))
    assert np.array_equal(out.transparency, np.float32(1.0) - (1.0 - s.transparency).astype(np.float32))
    assert np.array_equal(out.color, s.color)
