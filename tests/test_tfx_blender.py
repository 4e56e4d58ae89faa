"""TressFX out of Blender (issue 26): File > Export > TressFX, ``export OUT.tfx``, strand UVs
from the curves' surface UVs, and the .tfxbone of hair grown on a skinned head."""
import math

import bpy
import numpy as np
import pytest

from collider_meshes import radial_mesh
from helpers import run_cli
from hair_preview.addon.axes import Z_UP_TO_Y_UP
from hair_preview.addon.blender import hair_io
from hair_preview.addon.blender.tressfx_export import export_tressfx
from hair_preview.addon.formats import tressfx
from hair_preview.addon.formats.tfx_export import TfxOptions
from hair_preview.addon.formats.tfxbone import read_tfxbone
from hair_preview.addon.strands import StrandSet

pytestmark = pytest.mark.usefixtures("addon")
RADIUS = 0.1


def _head():
    """A sphere skinned by two bones: "Skull" above, "Jaw" below, blended across the equator;
    a third, non-deforming bone the .tfxbone must leave out."""
    vertices, triangles = radial_mesh(lambda d: np.full(len(d), RADIUS), n_lat=12, n_lon=24)
    mesh = bpy.data.meshes.new("Head")
    mesh.from_pydata(vertices.tolist(), [], triangles.tolist())
    head = bpy.data.objects.new("Head", mesh)
    bpy.context.scene.collection.objects.link(head)
    armature = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    for name, head_at, tail_at in (("Skull", (0, 0, 0), (0, 0, 0.1)), ("Jaw", (0, 0, 0), (0, 0.05, -0.08)),
                                   ("Control", (0, 0.2, 0), (0, 0.3, 0))):
        bone = armature.data.edit_bones.new(name)
        bone.head, bone.tail = head_at, tail_at
    bpy.ops.object.mode_set(mode="OBJECT")
    armature.data.bones["Control"].use_deform = False
    skull_share = np.clip(0.5 + vertices[:, 2] / (0.6 * RADIUS), 0.0, 1.0)
    for name, share in (("Skull", skull_share), ("Jaw", 1.0 - skull_share)):
        group = head.vertex_groups.new(name=name)
        for i, w in enumerate(share.tolist()):
            if w > 0.0:
                group.add([i], w, "REPLACE")
    head.modifiers.new("Armature", "ARMATURE").object = armature
    return head, armature, vertices, triangles


def _hair_on(head, vertices, triangles, per_strand=8):
    """Strands rooted at the centres of every other triangle, growing outward."""
    centres = vertices[triangles[::2]].mean(axis=1)
    out = centres / np.linalg.norm(centres, axis=1, keepdims=True)
    t = np.linspace(0.0, 0.05, per_strand)
    points = centres[:, None] + out[:, None] * t[None, :, None]
    uv = np.repeat(np.stack([np.arange(len(centres)) / len(centres), np.full(len(centres), 0.25)], 1),
                   per_strand, axis=0)
    obj = hair_io.add_curves_object(StrandSet.from_counts(points.reshape(-1, 3), per_strand, uv=uv), "Hair")
    obj.data.surface = head
    return obj, centres


def test_skinned_head_binds_each_root_to_the_bones_that_move_it(empty_scene, tmp_path):
    head, armature, vertices, triangles = _head()
    hair, roots = _hair_on(head, vertices, triangles)
    path = tmp_path / "hair.tfx"
    result = export_tressfx(str(path), [hair], bones=True)
    assert result["bones"] == 2 and result["paths"][-1].endswith("hair.tfxbone")
    binding = read_tfxbone(str(tmp_path / "hair.tfxbone"))
    assert binding.names == ["Skull", "Jaw"], "the deforming bones, in the armature's order"
    assert len(binding.weights) == len(roots)
    np.testing.assert_allclose(binding.weights.sum(axis=1), 1.0, atol=1e-6)
    assert (binding.weights[:, 0] > 0).all()
    armature.pose.bones["Jaw"].rotation_mode = "XYZ"
    armature.pose.bones["Jaw"].rotation_euler = (math.radians(25), 0, 0)
    bpy.context.view_layer.update()
    posed = head.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    moved = np.array([v.co for v in posed.vertices])[triangles[::2]].mean(axis=1)
    matrices = {b.name: np.array(b.matrix) @ np.linalg.inv(np.array(b.bone.matrix_local))
                for b in armature.pose.bones}
    blend = np.zeros((len(roots), 4, 4))
    for k in range(4):
        mats = np.stack([matrices[binding.names[i]] for i in binding.bones[:, k]])
        blend += binding.weights[:, k, None, None] * mats
    predicted = np.einsum("sij,sj->si", blend, np.c_[roots, np.ones(len(roots))])[:, :3]
    jaw = binding.weights[np.arange(len(roots)), 0] * (binding.bones[:, 0] == 1)
    assert np.linalg.norm(moved - roots, axis=1)[jaw > 0.99].min() > 0.01, "the jaw's roots moved"
    np.testing.assert_allclose(predicted, moved, atol=2e-3)


def test_operator_writes_y_up_centimetres_uvs_and_a_project_that_imports_back(empty_scene, tmp_path):
    head, _, vertices, triangles = _head()
    hair, roots = _hair_on(head, vertices, triangles)
    path = tmp_path / "groom.tfx"
    assert bpy.ops.export_scene.tressfx(filepath=str(path), write_project=True) == {"FINISHED"}
    assert not (tmp_path / "groom.tfxbone").exists(), "no bones asked for: none written"
    asset = tressfx.read_tfx(str(path))
    assert (asset.strands.points_per_strand == 8).all()
    expected = np.c_[roots, np.ones(len(roots))] @ (Z_UP_TO_Y_UP.T * [[100], [100], [100], [1]])
    np.testing.assert_allclose(asset.strands.points[::8], expected[:, :3], atol=1e-4)
    np.testing.assert_allclose(asset.strands.uv[::8], hair_io.object_to_strands(hair, surface_uv=True).uv[::8])
    assert bpy.ops.import_scene.tressfx(filepath=str(tmp_path / "groom.tfxproj")) == {"FINISHED"}
    back = hair_io.object_to_strands(bpy.context.view_layer.objects.active)
    np.testing.assert_allclose(back.points, hair_io.object_to_strands(hair).points, atol=1e-6)


def test_bones_asked_without_a_skinned_surface_write_none_and_say_so(empty_scene, tmp_path):
    rng = np.random.default_rng(1)
    obj = hair_io.add_curves_object(StrandSet.from_counts(np.cumsum(rng.normal(size=(60, 3)), 0), 6), "Loose")
    result = export_tressfx(str(tmp_path / "loose.tfx"), [obj], TfxOptions(vertices=4), bones=True)
    assert "no .tfxbone written" in result["summary"] and not (tmp_path / "loose.tfxbone").exists()
    assert result["resampled"] == 10 and result["reduced"] == 10


def test_export_verb_writes_tfx_and_tfxbone_from_a_blend(empty_scene, tmp_path):
    head, _, vertices, triangles = _head()
    _hair_on(head, vertices, triangles)
    blend = tmp_path / "skinned.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "out.tfx"
    res = run_cli("export", blend, out, "--object", "Hair", "--vertices", "16", "--bones", "--smooth")
    assert res.returncode == 0, res.stderr
    assert f"note: {out}: " in res.stderr and "resampled to 16 vertices (smooth)" in res.stderr
    assert (tressfx.read_tfx(str(out)).strands.points_per_strand == 16).all()
    assert read_tfxbone(str(tmp_path / "out.tfxbone")).names == ["Skull", "Jaw"]


def test_particle_hair_on_a_skinned_mesh_is_bound_too(empty_scene, tmp_path):
    head, _, _, _ = _head()
    head.modifiers.new("Fur", "PARTICLE_SYSTEM")
    settings = head.particle_systems[0].settings
    settings.type, settings.count, settings.hair_length = "HAIR", 40, 0.03
    bpy.context.view_layer.update()
    result = export_tressfx(str(tmp_path / "fur.tfx"), [head], bones=True)
    binding = read_tfxbone(str(tmp_path / "fur.tfxbone"))
    assert result["strands"] == len(binding.weights) == 40 and binding.names == ["Skull", "Jaw"]
    np.testing.assert_allclose(binding.weights.sum(axis=1), 1.0, atol=1e-6)
    roots = tressfx.read_tfx(str(tmp_path / "fur.tfx")).strands.points[::result["vertices"]]
    upper = roots[:, 1] > 0.5 * RADIUS * 100          # Y up, centimetres: well above the blend band
    assert upper.any() and (binding.bones[upper, 0] == 0).all(), "roots high on the head follow the skull"
