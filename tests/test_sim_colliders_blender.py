"""Collider meshes for the mesh collisions inside Blender (addon/blender/sim_colliders.py): a
flagged mesh's field is built from its evaluated mesh in its own space, moves with its object
through the world-to-local matrix without a rebuild, follows an armature's deformation with a
rebuild, and only then; two-radius capsules are fitted to the evaluated vertices in world space."""
import math

import bpy
import numpy as np
import pytest

from hair_preview.addon.blender import sim_colliders
from hair_preview.addon.sim import capsules, sdf
from hair_preview.addon.strands import HairError

pytestmark = pytest.mark.usefixtures("addon")

RADIUS = 0.1


def rigged_ball(scene):
    """A flagged UV sphere (radius RADIUS at the origin) every vertex of which one bone carries."""
    bpy.ops.mesh.primitive_uv_sphere_add(radius=RADIUS, location=(0.0, 0.0, 0.0))
    ball = bpy.context.active_object
    ball.hair_preview.collider = True
    armature = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    bone = armature.data.edit_bones.new("Bone")
    bone.head, bone.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 0.1)
    bpy.ops.object.mode_set(mode="OBJECT")
    ball.vertex_groups.new(name="Bone").add(list(range(len(ball.data.vertices))), 1.0, "REPLACE")
    ball.modifiers.new("Armature", "ARMATURE").object = armature
    return ball, armature.pose.bones["Bone"]


def world_distance(field, points):
    return sdf.sample_transformed(field.field, field.world_to_local, np.asarray(points, np.float32))[0]


def centre_of(obj):
    vertices, _, matrix = sim_colliders.evaluated_triangles(obj, bpy.context.evaluated_depsgraph_get())
    world = vertices @ matrix[:3, :3].T + matrix[:3, 3]
    return (world.min(axis=0) + world.max(axis=0)) / 2


def test_a_rigged_collider_field_follows_the_bone_and_is_rebuilt_only_when_it_deforms(empty_scene):
    ball, bone = rigged_ball(empty_scene)
    cache = sim_colliders.FieldCache()

    def fields():
        bpy.context.view_layer.update()
        return cache.scene_fields(empty_scene, bpy.context.evaluated_depsgraph_get())
    first, = fields()
    assert first.name == ball.name_full and cache.builds == 1
    assert first.field.resolution == (48, 48, 48)
    ring = RADIUS * np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1], [-0.6, 0.8, 0]])
    sag = RADIUS * (1 - math.cos(math.pi / 16))                        # 32 segments, 16 rings
    assert np.abs(world_distance(first, ring)).max() < sag + 1e-4
    assert world_distance(first, [[0, 0, 0]])[0] == pytest.approx(-RADIUS, abs=sag + first.field.voxel)
    again, = fields()
    assert cache.builds == 1 and again.field is first.field

    ball.location = (0.5, 0.0, 0.0)                                      # moved, not deformed
    moved, = fields()
    assert cache.builds == 1 and moved.field is first.field
    assert np.abs(world_distance(moved, ring + [0.5, 0, 0])).max() < sag + 1e-4

    bone.location = (0.0, 0.06, 0.0)                                     # bone space: y along the bone (world z)
    shift = centre_of(ball) - np.array([0.5, 0.0, 0.0])
    assert np.linalg.norm(shift) == pytest.approx(0.06, abs=1e-4)
    posed, = fields()
    assert cache.builds == 2 and posed.field is not first.field
    assert np.abs(world_distance(posed, ring + [0.5, 0, 0] + shift)).max() < sag + 1e-4
    assert world_distance(posed, [[0.5, 0.0, RADIUS + 0.06]])[0] == pytest.approx(0.0, abs=sag + 1e-4)
    assert world_distance(posed, [[0.5, 0.0, -RADIUS]])[0] > 0.05       # the old bottom is outside now
    fields()
    assert cache.builds == 2

    ball.hair_preview.collider = False
    assert fields() == []


def test_meshes_without_faces_have_no_field_and_a_bad_resolution_names_the_collider(empty_scene):
    mesh = bpy.data.meshes.new("Points")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [])
    points = bpy.data.objects.new("Points", mesh)
    empty_scene.collection.objects.link(points)
    points.hair_preview.collider = True
    bpy.ops.mesh.primitive_cube_add(size=0.2)
    bpy.context.active_object.hair_preview.collider = True
    depsgraph = bpy.context.evaluated_depsgraph_get()
    cache = sim_colliders.FieldCache()
    assert [f.name for f in cache.scene_fields(empty_scene, depsgraph, resolution=16)] == ["Cube"]
    with pytest.raises(HairError, match="collider 'Cube'.*8..256"):
        cache.scene_fields(empty_scene, depsgraph, resolution=4)


def test_capsule_rows_fit_the_evaluated_mesh_in_world_space(empty_scene):
    bpy.ops.mesh.primitive_cone_add(radius1=0.1, radius2=0.03, depth=0.5, location=(1.0, 0.0, 0.0),
                                    rotation=(0.0, math.radians(90.0), 0.0))
    cone = bpy.context.active_object
    cone.scale = (1.0, 1.0, 1.2)                                         # 0.6 m along its local z: world x
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.2, location=(0.0, 2.0, 0.0))
    ball = bpy.context.active_object
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rows = sim_colliders.capsule_rows([cone, ball], depsgraph)
    assert rows.shape == (2, 8) and rows.dtype == np.float32
    for obj, row in zip((cone, ball), rows):
        vertices, _, matrix = sim_colliders.evaluated_triangles(obj, depsgraph)
        world = vertices @ matrix[:3, :3].T + matrix[:3, 3]
        d, _ = capsules.capsule_distance(world, row[:3], row[4:7], row[3], row[7])
        assert d.max() < 1e-5 and d.min() > -0.25                        # encloses, not loosely
    cone_row, ball_row = rows
    wide, narrow = (cone_row[:4], cone_row[4:]) if cone_row[3] > cone_row[7] else (cone_row[4:], cone_row[:4])
    assert wide[0] < narrow[0] and wide[3] > 2 * narrow[3]                # the broad end at -x
    assert np.allclose([cone_row[1], cone_row[2], cone_row[5], cone_row[6]], 0.0, atol=1e-4)
    assert np.allclose(ball_row[:3], ball_row[4:7], atol=0.02) and ball_row[3] == pytest.approx(0.2, abs=0.02)
