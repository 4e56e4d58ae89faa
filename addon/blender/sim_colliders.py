"""Collider meshes for the strand solver's mesh collisions: per mesh flagged as a hair collider
(sim_scene.collider_objects) a signed distance field of its evaluated mesh (modifiers, shape
keys, armatures) in the object's own space with its world-to-local matrix of the frame (the
object's Collider Shape "Mesh", at its Collider Resolution), or a two-radius capsule fitted to
its evaluated vertices in world space ("Capsule").

A field is rebuilt only when the evaluated geometry changed: other triangles, another
resolution, or a vertex that moved by more than REBUILD_SHARE of a voxel since the build (not
a hash of the vertices: an armature at its rest pose gives back its mesh off by float32
rounding, object -> armature -> object, and a move that small cannot change the field). An
object that only moves keeps its field and gets its new matrix (sdf.sample_transformed); one
that deforms (an armature, a shape key, an edit) gets a new field. The evaluated mesh is read
with foreach_get into numpy, no per-vertex Python."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim.capsules import fit_capsule
from ..sim.collisions import FieldPose
from ..sim.params import SimError
from ..sim.sdf import SignedDistanceField, sdf_from_triangles
from ..strands import HairError
from .sim_scene import collider_objects

DEFAULT_RESOLUTION = 48        # nodes along the mesh's longest side (a head: ~4 mm voxels)
PADDING_VOXELS = 3             # grid beyond the mesh on every side, in its own voxels
REBUILD_SHARE = 0.01           # of a voxel: a vertex moved farther than this rebuilds the field


def evaluated_triangles(obj, depsgraph) -> tuple:
    """(vertices (V, 3) float32 in object space, triangles (T, 3) int32, matrix_world (4, 4)
    float64) of the object's evaluated mesh."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        vertices = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", vertices)
        triangles = np.empty(len(mesh.loop_triangles) * 3, np.int32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
    finally:
        evaluated.to_mesh_clear()
    return vertices.reshape(-1, 3), triangles.reshape(-1, 3), np.array(evaluated.matrix_world, np.float64)


@dataclass(frozen=True)
class _Built:
    """A cached field and what it was built from."""
    field: SignedDistanceField
    vertices: np.ndarray
    triangles: np.ndarray
    resolution: int

    def still_fits(self, vertices: np.ndarray, triangles: np.ndarray, resolution: int) -> bool:
        if resolution != self.resolution or vertices.shape != self.vertices.shape \
                or not np.array_equal(triangles, self.triangles):
            return False
        return float(np.abs(vertices - self.vertices).max(initial=0.0)) <= REBUILD_SHARE * self.field.voxel


def padding_for(vertices: np.ndarray, resolution: int) -> float:
    """PADDING_VOXELS voxels of the field's own grid: with p voxels of padding on a side L long,
    the voxel is (L + 2 p voxel) / (resolution - 1)."""
    longest = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
    return PADDING_VOXELS * longest / max(resolution - 1 - 2 * PADDING_VOXELS, 1)


class FieldCache:
    """The fields of the collider meshes, by object, each rebuilt only when its evaluated
    geometry changes; ``builds`` counts the rebuilds (what a frame cost)."""

    def __init__(self):
        self._built: dict = {}
        self.builds = 0

    def fields(self, objects, depsgraph, resolution=None) -> list:
        """A collisions.FieldPose per mesh in ``objects`` with triangles and an invertible matrix,
        in their order, at ``resolution`` (None: each object's Collider Resolution); the objects
        no longer listed are forgotten."""
        out, built = [], {}
        for obj in objects:
            vertices, triangles, matrix = evaluated_triangles(obj, depsgraph)
            if not len(triangles) or abs(np.linalg.det(matrix[:3, :3])) < 1e-18:
                continue
            size = int(resolution or getattr(obj.hair_preview, "collider_resolution", DEFAULT_RESOLUTION))
            known = self._built.get(obj.name_full)
            if known is None or not known.still_fits(vertices, triangles, size):
                try:
                    field = sdf_from_triangles(vertices, triangles, size, padding_for(vertices, size))
                except SimError as exc:
                    raise HairError(f"collider {obj.name!r}: {exc}") from None
                known = _Built(field, vertices, triangles, size)
                self.builds += 1
            built[obj.name_full] = known
            out.append(FieldPose(known.field, np.linalg.inv(matrix), obj.name_full))
        self._built = built
        return out

    def scene_fields(self, scene, depsgraph, resolution=None) -> list:
        """fields() of the scene's flagged collider meshes whose shape is a field."""
        return self.fields(field_objects(collider_objects(scene)), depsgraph, resolution)

    def colliders(self, objects, depsgraph) -> tuple:
        """(capsule rows (C, 8), field poses) of the collider ``objects``, by their shapes."""
        capsules = [o for o in objects if getattr(o.hair_preview, "collider_shape", "FIELD") == "CAPSULE"]
        return capsule_rows(capsules, depsgraph), tuple(self.fields(field_objects(objects), depsgraph))


def field_objects(objects) -> list:
    """The collider objects that collide as a distance field (the default shape)."""
    return [o for o in objects if getattr(o.hair_preview, "collider_shape", "FIELD") == "FIELD"]


def capsule_rows(objects, depsgraph) -> np.ndarray:
    """(C, 8) float32 rows ax ay az r0 bx by bz r1 (capsules.collide_capsules), world space: a
    two-radius capsule fitted to each object's evaluated vertices (one per object with any)."""
    rows = []
    for obj in objects:
        vertices, _, matrix = evaluated_triangles(obj, depsgraph)
        if not len(vertices):
            continue
        a, r0, b, r1 = fit_capsule(vertices.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3])
        rows.append([*a, r0, *b, r1])
    return np.array(rows, np.float32).reshape(-1, 8)
