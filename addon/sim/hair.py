"""What the solver works on: the simulated strands' state and rest data (SimHair), the pose
the scalp gives each step (Targets), and the follow hairs carried by their guides (FollowMap).

Strands are grouped by vertex count (``buckets``: one (strands, vertices) index array into the
flat points per count), so each stage runs on whole (S, n, 3) blocks."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..strands import StrandSet
from .collisions import lerp_fields
from .frames import rest_frames_and_vectors, root_frames, transported
from .params import MAX_VERTICES, SimError


@dataclass
class Targets:
    """The rest pose where the scalp puts it: world points (P, 3) float32, the head's rotation
    (3x3; the root frames turn with it), the capsules in world space (C, 8 rows: ax ay az r0 bx
    by bz r1; a sphere has b = a, r1 = r0) and the collider meshes' fields where the meshes are
    (collisions.FieldPose)."""

    points: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3, dtype=np.float32))
    colliders: np.ndarray = field(default_factory=lambda: np.zeros((0, 8), np.float32))
    fields: tuple = ()

    def lerp(self, other: "Targets", f: float) -> "Targets":
        if f <= 0.0:
            return self
        if f >= 1.0:
            return other
        f32 = np.float32(f)
        points = (self.points + f32 * (other.points - self.points)).astype(np.float32)
        rotation = orthonormal(self.rotation + f32 * (other.rotation - self.rotation))
        colliders = (self.colliders + f32 * (other.colliders - self.colliders)).astype(np.float32) \
            if self.colliders.shape == other.colliders.shape else other.colliders
        return replace(self, points=points, rotation=rotation, colliders=colliders,
                       fields=lerp_fields(self.fields, other.fields, f))


def orthonormal(m: np.ndarray) -> np.ndarray:
    """The rotation nearest ``m`` (Gram-Schmidt on its columns; identity if degenerate)."""
    x = m[:, 0] / max(float(np.linalg.norm(m[:, 0])), 1e-20)
    y = m[:, 1] - x * float(x @ m[:, 1])
    ny = float(np.linalg.norm(y))
    if not np.isfinite(ny) or ny < 1e-12:
        return np.eye(3, dtype=np.float32)
    y = y / ny
    return np.stack([x, y, np.cross(x, y)], axis=1).astype(np.float32)


def buckets_of(offsets: np.ndarray) -> list:
    """One (strands, vertices) index array per vertex count, in strand order within each."""
    counts = np.diff(offsets)
    out = []
    for n in np.unique(counts):
        strands = np.flatnonzero(counts == n)
        out.append(offsets[strands][:, None] + np.arange(n)[None, :])
    return out


STATE = ("positions", "previous", "root_velocity")


class SimHair:
    """The simulated strands (guides): positions and previous positions (P, 3) float32 in
    world space, and the rest data the constraints read. Starts at rest where ``targets``
    puts it."""

    def __init__(self, rest: StrandSet, targets: Targets | None = None):
        counts = rest.points_per_strand
        if rest.strand_count == 0:
            raise SimError("no strands to simulate")
        if counts.min() < 2:
            raise SimError(f"strand {int(np.argmin(counts))} has {int(counts.min())} point(s); a simulated strand "
                           f"needs 2 or more")
        if counts.max() > MAX_VERTICES:
            raise SimError(f"strand {int(np.argmax(counts))} has {int(counts.max())} points; the solver takes up "
                           f"to {MAX_VERTICES} per strand (the GPU step's work group)")
        self.offsets = rest.offsets.astype(np.int64)
        self.rest = rest.points.astype(np.float32)
        self.buckets = buckets_of(self.offsets)
        self.rest_root_frames, self.rest_local, self.rest_lengths = [], [], []
        for idx in self.buckets:
            r = self.rest[idx]
            frames0, vectors = rest_frames_and_vectors(r)
            self.rest_root_frames.append(frames0)
            self.rest_local.append(vectors)
            self.rest_lengths.append(np.linalg.norm(r[:, 1:] - r[:, :-1], axis=2).astype(np.float32))
        start = targets.points if targets is not None else self.rest
        self.positions = np.array(start, np.float32)
        self.previous = self.positions.copy()
        self.root_velocity = np.zeros_like(self.positions)
        self.collision_slack = None       # (P, C + F) float32: see collisions.collision_slack

    @property
    def strand_count(self) -> int:
        return len(self.offsets) - 1

    def reset(self, targets: Targets) -> None:
        self.positions[:] = targets.points
        self.previous[:] = targets.points
        for name in STATE[2:]:
            getattr(self, name)[:] = 0.0

    def state(self) -> dict:
        return {name: getattr(self, name).copy() for name in STATE}

    def restore(self, state: dict) -> None:
        for name in STATE:
            getattr(self, name)[:] = state[name]


class FollowMap:
    """Follow hairs carried by their guides (TressFX): each follow vertex keeps its rest
    offset from the guide's vertex in the guide's local frame at that vertex (the frame of
    the segment it starts, the last segment's for the tip), so only guides are simulated."""

    def __init__(self, guide_rest: np.ndarray, follow_rest: np.ndarray, guide_of: np.ndarray):
        """``guide_rest`` (G, n, 3), ``follow_rest`` (F, n, 3), ``guide_of`` (F,) guide indices."""
        self.guide_of = np.asarray(guide_of, np.int64)
        frames = vertex_frames(root_frames(guide_rest[:, 1] - guide_rest[:, 0]), guide_rest)
        offsets = follow_rest - guide_rest[self.guide_of]
        self.offsets = np.einsum("fnji,fnj->fni", frames[self.guide_of], offsets).astype(np.float32)

    def follow(self, guides: np.ndarray, root_frames_now: np.ndarray) -> np.ndarray:
        """Follow points (F, n, 3) for guides (G, n, 3) whose root frames are ``root_frames_now``."""
        frames = vertex_frames(root_frames_now, guides)
        return (guides[self.guide_of] + np.einsum("fnij,fnj->fni", frames[self.guide_of],
                                                  self.offsets)).astype(np.float32)


def vertex_frames(frame0: np.ndarray, strands: np.ndarray) -> np.ndarray:
    """(S, n, 3, 3): each vertex's frame -- the frame of the segment it starts, carried from
    ``frame0`` along the strand; the tip takes its last segment's."""
    n = strands.shape[1]
    out = np.empty(strands.shape[:2] + (3, 3), np.float32)
    frame = frame0
    for j in range(n - 1):
        frame = transported(frame, strands[:, j + 1] - strands[:, j])
        out[:, j] = frame
    out[:, n - 1] = frame
    return out
