"""A .blend's meshes in headless frames (blender/mesh_io.py): the shown, renderable meshes,
evaluated at the frame (armature deformation, modifiers, animation), with their material's
base colour; they hide the hair where they are at that frame; --no-meshes draws today's hair
alone; meshes without a material or with modifiers render."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from helpers import run_cli

pytestmark = pytest.mark.usefixtures("addon")

RED = (0.8, 0.05, 0.05)


def _cube(bpy, name, location, size=0.1):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    obj = bpy.context.active_object
    obj.name = name
    return obj


def _red(bpy):
    material = bpy.data.materials.new("Red")
    from hair_preview.addon.blender.compat import node_tree_of
    node = next(n for n in node_tree_of(material).nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    node.inputs["Base Color"].default_value = (*RED, 1.0)
    return material


def _rigged(bpy, obj, offset, frame_end=10):
    """An armature whose one bone carries ``obj`` (every vertex weighted 1) by ``offset`` from
    frame 1 to ``frame_end``: the mesh moves by deformation, its object stays put."""
    armature = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    bone = armature.data.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 0.1)
    bpy.ops.object.mode_set(mode="OBJECT")
    group = obj.vertex_groups.new(name="Bone")
    group.add(list(range(len(obj.data.vertices))), 1.0, "REPLACE")
    obj.modifiers.new("Armature", "ARMATURE").object = armature
    pose = armature.pose.bones["Bone"]
    pose.location = (0.0, 0.0, 0.0)
    pose.keyframe_insert("location", frame=1)
    pose.location = offset                      # bone space: y along the bone, here world z
    pose.keyframe_insert("location", frame=frame_end)
    return armature


def _meshes_at(bpy, scene, frame):
    from hair_preview.addon.blender.mesh_io import scene_meshes
    scene.frame_set(frame)
    return {m.key: m for m in scene_meshes(scene, bpy.context.evaluated_depsgraph_get())}


def test_the_shown_meshes_are_read_evaluated_at_the_frame_with_their_colours(empty_scene):
    import bpy
    scene = empty_scene
    rigged = _cube(bpy, "Rigged", (0.0, 0.0, 0.0))
    rigged.data.materials.append(_red(bpy))
    _rigged(bpy, rigged, (0.3, 0.0, 0.0))
    smooth = _cube(bpy, "Smooth", (1.0, 0.0, 0.0))
    smooth.modifiers.new("Subdivision", "SUBSURF").levels = 2
    _cube(bpy, "Hidden", (2.0, 0.0, 0.0)).hide_render = True
    _cube(bpy, "Off", (3.0, 0.0, 0.0)).hide_set(True)
    first, last = _meshes_at(bpy, scene, 1), _meshes_at(bpy, scene, 10)
    assert sorted(first) == ["Rigged", "Smooth"]
    lo1, hi1 = first["Rigged"].bbox()
    lo10, hi10 = last["Rigged"].bbox()
    shift = (lo10 + hi10) / 2 - (lo1 + hi1) / 2
    assert abs(np.linalg.norm(shift) - 0.3) < 1e-3                        # the bone carried it
    np.testing.assert_allclose(first["Rigged"].colors, np.tile(RED, (36, 1)), atol=1e-6)
    assert first["Smooth"].triangle_count == 6 * 16 * 2                   # two subdivision levels
    np.testing.assert_allclose(first["Smooth"].colors[0], (0.8, 0.8, 0.8))   # no material: Blender's grey
    normals = np.linalg.norm(first["Smooth"].normals, axis=1)
    np.testing.assert_allclose(normals, 1.0, atol=1e-4)


def _scene_with_hair(bpy, scene):
    from hair_preview.addon.blender.hair_io import add_curves_object
    from test_render_frame import sphere_hair
    hair = add_curves_object(sphere_hair(1500), "Hair")
    hair.hair_preview.enabled = True
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, -0.8, 0.0)
    camera.rotation_euler = (np.pi / 2, 0.0, 0.0)
    scene.camera = camera
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    return hair


def _frame(bpy, scene, frame, **args):
    from hair_preview.addon.blender.scene_frame import scene_frame
    from hair_preview.addon.render import Renderer
    scene.frame_set(frame)
    shown = scene_frame(scene, "", SimpleNamespace(input="test.blend", width=96, height=96, **args))
    renderer = Renderer()
    try:
        return renderer.render(shown.sets, shown.view, shown.lights, shown.settings, read=("color", "fragments"),
                               meshes=shown.meshes), shown
    finally:
        renderer.release()


def test_a_deformed_mesh_hides_the_hair_where_it_is_at_that_frame(empty_scene):
    import bpy
    scene = empty_scene
    _scene_with_hair(bpy, scene)
    blocker = _cube(bpy, "Blocker", (-0.06, -0.3, 0.0), size=0.05)
    blocker.data.materials.append(_red(bpy))
    _rigged(bpy, blocker, (0.12, 0.0, 0.0))

    def red_columns(frame):
        image, shown = _frame(bpy, scene, frame)
        assert [m.key for m in shown.meshes] == ["Blocker"]
        red = (image.color[..., 0] > 3.0 * image.color[..., 1]) & (image.color[..., 3] > 0.99)
        assert red.sum() > 40
        return np.flatnonzero(red.any(axis=0)).mean()

    left, right = red_columns(1), red_columns(10)
    assert right - left > 10                                           # it moved right with its bone
    image, _ = _frame(bpy, scene, 10)
    column = int(round(right))
    rows = np.flatnonzero(image.color[:, column, 0] > 3.0 * image.color[:, column, 1])
    assert (image.aovs["fragments"][rows, column] == 0).all()           # no hair drawn over it


def test_no_meshes_draws_the_hair_alone_and_meshes_need_no_material(empty_scene):
    import bpy
    scene = empty_scene
    _scene_with_hair(bpy, scene)
    plain = _cube(bpy, "Plain", (0.0, -0.3, 0.0), size=0.05)
    plain.modifiers.new("Bevel", "BEVEL").width = 0.005
    plain.modifiers.new("Wave", "WAVE").height = 0.005
    with_meshes, drawn = _frame(bpy, scene, 1)
    assert [m.key for m in drawn.meshes] == ["Plain"], [m.key for m in drawn.meshes]
    alone, shown = _frame(bpy, scene, 1, no_meshes=True)
    assert shown.meshes == [] and np.isfinite(with_meshes.color).all()
    bpy.data.objects.remove(plain)
    today, _ = _frame(bpy, scene, 1)
    np.testing.assert_array_equal(alone.color, today.color)
    assert np.abs(with_meshes.color - today.color).max() > 0.1


def test_the_cli_render_lists_the_meshes_and_no_meshes_leaves_them_out(tmp_path):
    blend = tmp_path / "demo.blend"
    assert run_cli("demo-scene", blend, "--strands", "400", "--points", "6").returncode == 0
    size = ("--width", "64", "--height", "48")
    res = run_cli("render", blend, "--out", tmp_path / "a.exr", "--report", tmp_path / "a.json", *size)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "a.json").read_text())
    assert [m["name"] for m in report["meshes"]] == ["Scalp", "Neck"]
    assert {p["name"]: p["ran"] for p in report["passes"]}["mesh_surfaces"]
    res = run_cli("render", blend, "--out", tmp_path / "b.exr", "--report", tmp_path / "b.json", "--no-meshes", *size)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "b.json").read_text())
    passes = {p["name"]: p for p in report["passes"]}
    assert report["meshes"] == [] and passes["mesh_surfaces"]["reason"] == "no meshes in the frame"
    from hair_preview.addon.jobs.frame_files import read_exr
    a, b = read_exr(str(tmp_path / "a.exr")), read_exr(str(tmp_path / "b.exr"))
    assert sorted(a) == sorted(b)                                         # the same channels
    assert (a["Z"] < b["Z"]).any() and (a["A"] >= b["A"] - 1e-6).all()   # the head covers and is nearer


def test_the_report_of_a_blend_draws_and_lists_its_meshes(tmp_path):
    blend = tmp_path / "demo.blend"
    assert run_cli("demo-scene", blend, "--strands", "300", "--points", "6").returncode == 0
    res = run_cli("report", blend, "--out", tmp_path / "rep", "--quick", "--width", "48", "--height", "32",
                  timeout=900)
    assert res.returncode == 0, res.stderr
    report = json.loads((tmp_path / "rep" / "report.json").read_text())
    assert report["meshes"] == [{"name": "Scalp", "triangles": 2208}, {"name": "Neck", "triangles": 124}]
    assert "Meshes drawn with the hair: Scalp (2208 triangles)" in (tmp_path / "rep" / "index.html").read_text()
    assert all(np.isfinite(row["flip"]) for row in report["rows"])
    res = run_cli("report", blend, "--out", tmp_path / "bare", "--quick", "--width", "48", "--height", "32",
                  "--no-meshes", timeout=900)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "bare" / "report.json").read_text())["meshes"] == []
