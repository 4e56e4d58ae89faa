"""Collisions in the solver's step (addon/sim/collisions.py): hair draped on a head mesh's
signed distance field stays out of it while the head shakes, friction holds a limp strand on a
slope that a frictionless one slides down, two-radius capsules keep hair off both ends."""
import math
from dataclasses import replace

import numpy as np
import pytest

from collider_meshes import box_mesh, head_mesh
from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.sim.capsules import capsule_distance
from hair_preview.addon.sim.motion import parse_motion
from hair_preview.addon.sim.params import Collider, SimParams
from hair_preview.addon.sim.sdf import sample_transformed, sdf_from_triangles
from hair_preview.addon.sim.simulation import HeadPose, SimGroup, Simulation
from hair_preview.addon.strands import StrandSet

pytestmark = pytest.mark.blender_free


def inside_share(sim, field, frame_matrix) -> float:
    """The share of non-root vertices the field reads inside (world distance < 0)."""
    points = sim.groups[0].hair.positions.reshape(-1, 12, 3)[:, 1:].reshape(-1, 3)
    distance, _ = sample_transformed(field, np.linalg.inv(frame_matrix), points)
    return float((distance < 0.0).mean())


def test_hair_draped_on_a_shaking_head_mesh_stays_out_of_it():
    """A head (skull, nose, neck: not a sphere) as a 48^3 field moving with the head; the
    groom's strands that start outside it (rooted on the skull); 2 s of the 'shake' motion at
    60 fps. Without the field a share of the hair is inside; with it < 0.1 %."""
    vertices, triangles = head_mesh(24, 48)
    field = sdf_from_triangles(vertices, triangles, resolution=48, padding=0.03)
    groom = scalp_groom(160, 12, "straight", seed=4, scalp_radius=0.1, length=0.25)
    rest = groom.points.reshape(-1, 12, 3)
    outside = (sample_transformed(field, np.eye(4), rest[:, 1:])[0] > 0.002).all(axis=1)
    groom = StrandSet.from_counts(np.ascontiguousarray(rest[outside]).reshape(-1, 3), 12)
    assert groom.strand_count > 80
    motion = parse_motion("shake", (0, 0, 1), (0, 0, 0))
    fps, frames = 60.0, 120
    shares = {}
    for collide in (False, True):
        params = SimParams(collisions=collide)
        sim = Simulation([SimGroup("hair", groom, params)], fps, lambda f: HeadPose(motion.matrix(f / fps)),
                         backend="numpy", measure=False, fields=(field,))
        for _ in range(frames):
            sim.step()
        shares[collide] = inside_share(sim, field, motion.matrix(frames / fps))
        assert np.isfinite(sim.groups[0].hair.positions).all()
    assert shares[False] > 0.05 and shares[True] < 0.001


def slope(degrees: float):
    """A 1 m x 1 m slab tilted about x, its top face through the origin: (vertices, triangles,
    the face's unit normal, the downhill direction)."""
    t = math.radians(degrees)
    turn = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    normal = turn @ np.array([0.0, 0.0, 1.0])
    vertices, triangles = box_mesh((0.5, 0.5, 0.05), turn, -0.05 * normal)
    return vertices, triangles, normal, turn @ np.array([0.0, -1.0, 0.0])


@pytest.mark.parametrize("friction, slides", [(0.0, True), (0.4, False)])
def test_friction_holds_a_strand_on_a_slope_that_it_slides_down_without(friction, slides):
    """A limp strand (no shape stiffness) laid across a 15 degree slope, its root pinned: without
    friction it swings downhill about the root; friction 0.4 > tan 15 degrees holds it."""
    vertices, triangles, normal, downhill = slope(15.0)
    field = sdf_from_triangles(vertices, triangles, resolution=48, padding=0.05)
    margin = 0.001
    along = np.linspace(0.0, 0.3, 12)[:, None] * np.array([1.0, 0.0, 0.0]) + (margin + 1e-4) * normal
    strand = StrandSet.from_counts(along.astype(np.float32), 12)
    params = SimParams(global_stiffness=0.0, local_stiffness=0.0, friction=friction, collision_margin=margin,
                       damping=0.02)
    sim = Simulation([SimGroup("s", strand, params)], 60.0, lambda f: HeadPose(np.eye(4)), backend="numpy",
                     measure=False, fields=(field,))
    for _ in range(60):
        sim.step()
    tip = sim.groups[0].hair.positions[-1] - along[-1]
    downhill_move = float(tip @ downhill)
    if slides:
        assert downhill_move > 0.05
    else:
        assert downhill_move < 0.003
    distance, _ = sample_transformed(field, np.eye(4), sim.groups[0].hair.positions[1:])
    assert distance.min() > -1e-4                                     # resting on it, not sinking in


def test_a_two_radius_capsule_keeps_hair_off_both_ends():
    """Strands released level above a cone-sphere (5 cm ball at one end, 1 cm at the other) fall
    onto it and drape over it outside it by the margin, the fat end and the thin end alike."""
    roots = np.array([[x, -0.15, 0.03] for x in np.linspace(-0.08, 0.08, 9)])
    points = roots[:, None] + np.linspace(0.0, 0.3, 10)[None, :, None] * np.array([0.0, 1.0, 0.0])
    strands = StrandSet.from_counts(points.reshape(-1, 3).astype(np.float32), 10)
    cone = Collider((-0.06, 0.0, -0.05), 0.05, (0.06, 0.0, -0.05), 0.01)
    params = replace(SimParams(), global_stiffness=0.0, local_stiffness=0.0)
    sim = Simulation([SimGroup("s", strands, params)], 60.0, lambda f: HeadPose(np.eye(4)), (cone,),
                     backend="numpy", measure=False)
    for _ in range(30):
        sim.step()
    p = sim.groups[0].hair.positions.reshape(9, 10, 3)[:, 1:].reshape(-1, 3)
    distance, _ = capsule_distance(p, np.float32(cone.a), np.float32(cone.b), cone.radius, cone.radius_b)
    assert distance.min() > params.collision_margin - 1e-5
    assert (distance < 0.01).sum() > 10                              # draped on it, not blown away
