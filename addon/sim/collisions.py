"""The collision stage of a substep (numpy reference; the GPU step mirrors it): after the
lengths, every vertex but the root out of each two-radius capsule (capsules.round_cone, as
TressFX 4.1's capsules have two radii) and then each collider mesh's signed distance field
(sdf.py), with friction (sdf.contact: position based, the tangential part of the step as the
surface sees it removed up to ``friction`` times the depth).

The step as the surface sees it: x_prev carried along with the collider over the substep -- a
field's by its rigid motion (sdf.moved_with), a capsule's by the move of its axis point nearest
the vertex -- so hair resting on a shaking head is held to the head, not to the world.

A vertex inside a collider in the rest pose (a scalp the capsules only approximate, a root row
on the mesh) may stay as deep as it was there: its ``slack``, the rest pose's penetration per
collider (collision_slack), is added to the distance it reads. Collisions come after the
lengths, as TressFX 4.1 orders them, and (with ``inextensible``) once more after the
follow-the-leader pass that puts the pushed vertices back at their rest lengths: that pass moves
each vertex along the line to where the collision put it, so little re-enters, and what does is
pushed out again (a strand draped on a ball: length error 2e-4 against 1.2e-2 with one pass
before it)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .capsules import round_cone
from .params import SimParams
from .sdf import PUSHES, SignedDistanceField, contact, moved_with, sample_transformed

F32 = np.float32


@dataclass(frozen=True)
class FieldPose:
    """A collider mesh's field (in the mesh's space) and where the mesh is: world-to-local 4x4."""
    field: SignedDistanceField
    world_to_local: np.ndarray
    name: str = ""                      # the mesh's (a Blender object's name_full)


def lerp_fields(before: tuple, after: tuple, f: float) -> tuple:
    """The fields' poses ``f`` of the way from ``before`` to ``after`` (the local-to-world
    matrices lerped): the same fields in both, else ``after``'s (a mesh rebuilt this frame)."""
    if not same_fields(before, after):
        return after
    out = []
    for a, b in zip(before, after):
        m0 = np.linalg.inv(np.asarray(a.world_to_local, np.float64))
        m1 = np.linalg.inv(np.asarray(b.world_to_local, np.float64))
        m = m0 + f * (m1 - m0)
        ok = abs(np.linalg.det(m[:3, :3])) > 1e-18
        out.append(FieldPose(b.field, np.linalg.inv(m) if ok else b.world_to_local, b.name))
    return tuple(out)


def same_fields(before: tuple, after: tuple) -> bool:
    """Whether two poses hold the same fields (then only the meshes' matrices differ)."""
    return len(before) == len(after) and all(a.field is b.field for a, b in zip(before, after))


def collision_slack(points: np.ndarray, capsules: np.ndarray, fields: tuple = (), margin: float = 0.0) -> np.ndarray:
    """(P, C + F) float32: how deep each point is within ``margin`` of each capsule's surface
    (rows (C, 8): ax ay az r0 bx by bz r1) and each field's (0 farther out) in the rest pose."""
    p = np.asarray(points, F32).reshape(-1, 3)
    depth = [F32(margin) - round_cone(p, c[0:3], c[4:7], c[3], c[7])[0]
             for c in np.asarray(capsules, F32).reshape(-1, 8)]
    depth += [F32(margin) - sample_transformed(f.field, f.world_to_local, p)[0] for f in fields]
    if not depth:
        return np.zeros((len(p), 0), F32)
    return np.maximum(np.stack(depth, axis=1), F32(0.0)).astype(F32)


def carried_by_capsule(x, x_prev, before, after) -> np.ndarray:
    """x_prev moved as the capsule's axis point nearest x moved from ``before`` to ``after``
    (rows of 8)."""
    a0, b0, a1, b1 = before[0:3], before[4:7], after[0:3], after[4:7]
    ab = b1 - a1
    denom = F32(ab @ ab)
    t = np.clip(((x - a1) @ ab) / denom, F32(0.0), F32(1.0)) if denom > F32(1e-20) else np.zeros(len(x), F32)
    move = (a1 - a0) + t[:, None] * ((b1 - b0) - (a1 - a0))
    return (x_prev + move).astype(F32)


def collide(p, q, before, after, slack, params: SimParams):
    """``p`` (S, n, 3) after the collisions with ``after``'s capsules and fields (Targets),
    ``q`` the previous positions, ``before`` the colliders' poses at the substep's start;
    ``slack`` (S, n, C + F) or None."""
    capsules = after.colliders if params.collisions else np.zeros((0, 8), F32)
    fields = after.fields if params.collisions else ()
    if not len(capsules) and not fields:
        return p
    margin = F32(params.collision_margin * params.units_per_metre)
    friction = float(params.friction)
    shape = p[:, 1:].shape
    x = p[:, 1:].reshape(-1, 3).astype(F32)
    x_prev = q[:, 1:].reshape(-1, 3).astype(F32)
    deep = None if slack is None else slack[:, 1:].reshape(-1, slack.shape[2])
    moved_caps = before.colliders.shape == capsules.shape
    for i, c in enumerate(capsules):
        distance, normal = round_cone(x, c[0:3], c[4:7], c[3], c[7])
        if deep is not None:
            distance = distance + deep[:, i]
        seen = carried_by_capsule(x, x_prev, before.colliders[i], c) if moved_caps else x_prev
        x = contact(x, seen, distance, normal, margin, friction)
    still = same_fields(before.fields, fields)
    for k, f in enumerate(fields):
        seen = moved_with(x_prev, before.fields[k].world_to_local, f.world_to_local) if still else x_prev
        for _ in range(PUSHES):
            distance, gradient = sample_transformed(f.field, f.world_to_local, x)
            if deep is not None:
                distance = distance + deep[:, len(capsules) + k]
            x = contact(x, seen, distance, gradient, margin, friction)
    out = p.copy()
    out[:, 1:] = x.reshape(shape)
    return out
