"""The per-substep table the GPU step reads (sim_step.glsl's sim_substeps, collide.glsl): each
substep's head rotation before and after and its lerp factors, then its capsules before and
after, then its collider mesh fields after with their carries, all from Targets.lerp exactly as
reference.step makes them, so the kernels see the poses the numpy reference steps through."""
from __future__ import annotations

import numpy as np

from .collisions import same_fields
from .hair import Targets
from .params import SimError, SimParams

F32 = np.float32
SUBSTEP_VEC4S = 7       # per substep: rotation before (3 columns), after (3), the lerp factors
CAPSULE_VEC4S = 4       # then per capsule: (a, r0), (b, r1) before the substep, then after
FIELD_VEC4S = 6         # then per field: world-to-local rows 0..2 after, the carry's rows 0..2
MAX_FIELDS = 8          # collider mesh fields one step takes (HP_SIM_MAX_FIELDS)
_NO_POINTS = np.zeros((0, 3), np.float32)


def _how(f: float) -> float:
    """Which pose Targets.lerp gives at ``f``: 0 the start, 1 the end, 2 the lerp."""
    return 0.0 if f <= 0.0 else 1.0 if f >= 1.0 else 2.0


def _capsule_rows(params: SimParams, targets: Targets) -> np.ndarray:
    """The pose's capsules (C, 8) float32 as the collisions read them (none without collisions)."""
    colliders = targets.colliders
    if not params.collisions or colliders is None:
        return np.zeros((0, 8), np.float32)
    return np.asarray(colliders).astype(np.float32).reshape(-1, 8)


def _field_rows(world_to_local) -> np.ndarray:
    """Rows 0..2 of a field's world-to-local 4x4, float32 (sdf.sample_transformed's matrix)."""
    m = np.asarray(world_to_local, np.float32)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise SimError(f"a collider field's world-to-local matrix must be a finite 4x4, got {m.shape}")
    return m[:3]


def columns(m) -> np.ndarray:
    """A 3x3 as its three columns (rows of the result), float32."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T)


def substep_table(params: SimParams, start: Targets, end: Targets, n_sub: int) -> tuple:
    """(vec4 rows (n_sub, SUBSTEP_VEC4S + 4 C + 6 F, 4), C, the fields after the substeps):
    each substep's rotations before and after, its capsules before and after and its
    fields after with their carries, from Targets.lerp exactly as reference.step makes them."""
    s = Targets(_NO_POINTS, start.rotation, start.colliders, tuple(start.fields))
    e = Targets(_NO_POINTS, end.rotation, end.colliders, tuple(end.fields))
    rows, count, fields = [], None, ()
    for k in range(n_sub):
        f0, f1 = k / n_sub, (k + 1) / n_sub
        before, after = s.lerp(e, f0), s.lerp(e, f1)
        capsules, old = _capsule_rows(params, after), _capsule_rows(params, before)
        if count is None:
            count = len(capsules)
        elif len(capsules) != count:
            raise SimError(f"substep {k} has {len(capsules)} colliders, substep 0 {count}")
        old = old if old.shape == capsules.shape else capsules      # collisions.collide: no carry
        fields = tuple(after.fields) if params.collisions else ()
        if len(fields) > MAX_FIELDS:
            raise SimError(f"{len(fields)} collider mesh fields; the GPU solver takes at most {MAX_FIELDS}")
        row = np.zeros((SUBSTEP_VEC4S + CAPSULE_VEC4S * count + FIELD_VEC4S * len(fields), 4), np.float32)
        row[0:3, :3] = columns(before.rotation)
        row[3:6, :3] = columns(after.rotation)
        row[6] = (F32(f0), F32(f1), _how(f0), _how(f1))
        caps = row[SUBSTEP_VEC4S:SUBSTEP_VEC4S + CAPSULE_VEC4S * count].reshape(count, CAPSULE_VEC4S, 4)
        caps[:, 0:2] = old.reshape(count, 2, 4)                     # (a, r0), (b, r1): Targets' rows of 8
        caps[:, 2:4] = capsules.reshape(count, 2, 4)
        still = same_fields(tuple(before.fields), fields)
        for f, pose in enumerate(fields):
            at = SUBSTEP_VEC4S + CAPSULE_VEC4S * count + FIELD_VEC4S * f
            row[at:at + 3] = _field_rows(pose.world_to_local)
            carry = np.eye(4)
            if still:
                carry = np.linalg.solve(np.asarray(pose.world_to_local, np.float64),
                                        np.asarray(before.fields[f].world_to_local, np.float64))
            row[at + 3:at + 6] = carry[:3].astype(np.float32)
        rows.append(row)
    return np.stack(rows), count, fields
