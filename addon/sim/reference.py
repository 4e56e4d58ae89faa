"""The numpy reference of one simulation step (TressFX 3+, Han and Harada 2012; Lacroix 2013),
vectorized over strands: the GPU kernels (gpu_shaders/sim/) run the same stages in the same
order on float32, so the two agree to rounding (tests/test_sim.py says how closely).

A step of ``dt`` seconds, per substep:
1. the roots move to the scalp's pose (pinned), and velocity shock propagation carries a
   share of the head's rigid motion to the rest of each strand (all of it when the root's
   acceleration or speed passes its threshold: a teleporting head, whose jump the substeps
   spread over the frame, does not stretch the hair);
2. Verlet integration with damping (the share kept per substep follows from the per-1/60 s
   damping: params.velocity_kept), gravity and wind (the wind's part across the segment);
3.-5. the shape and length constraints, iterated together (constraints.shape_and_lengths:
   XPBD global and local shape, SHAKE or XPBD lengths), then (when ``inextensible``) one
   follow-the-leader pass from the root that puts each vertex at its rest length from its
   parent, with the dynamic FTL velocity correction (Mueller, Kim and Chentanez 2012), on what
   the iterations left;
6. collisions with two-radius capsules and collider meshes' distance fields, with friction,
   before and after the follow-the-leader pass (collisions.py; a vertex inside a collider in
   the rest pose may stay as deep as it was there -- ``SimHair.collision_slack``);
7. speed limit: faster vertices lose the excess (kinetic energy stays bounded).
The loops below run over the vertex index along the strands, each line over all strands."""
from __future__ import annotations

import numpy as np

from .collisions import collide
from .constraints import shape_and_lengths
from .frames import safe_normalize, transported
from .hair import SimHair, Targets
from .params import SimParams, velocity_kept

F32 = np.float32


def wind_noise(seed: int, strand: np.ndarray, step: int) -> np.ndarray:
    """Three values in [-1, 1) per strand from an integer hash (PCG, the same in GLSL)."""
    out = np.empty(strand.shape + (3,), np.float32)
    with np.errstate(over="ignore"):
        for axis in range(3):
            h = (strand.astype(np.uint32) * np.uint32(747796405) + np.uint32(seed * 3 + axis)
                 + np.uint32(step) * np.uint32(2891336453))
            h = ((h >> ((h >> np.uint32(28)) + np.uint32(4))) ^ h) * np.uint32(277803737)
            h = (h >> np.uint32(22)) ^ h
            out[..., axis] = (h >> np.uint32(8)).astype(np.float32) * F32(1.0 / (1 << 23)) - F32(1.0)
    return out


def head_root_frames(hair: SimHair, index: np.ndarray, bucket: int, targets: Targets) -> np.ndarray:
    """The head-carried frame of each strand's root segment: the rest root frame turned by the
    head's rotation, then onto the target's first segment (which the scalp may bend)."""
    rest = hair.rest_root_frames[bucket]
    turned = np.einsum("ij,sjk->sik", targets.rotation.astype(np.float32), rest).astype(np.float32)
    p = targets.points[index[:, :2]]
    return transported(turned, p[:, 1] - p[:, 0])


def step(hair: SimHair, params: SimParams, dt: float, start: Targets, end: Targets, step_index: int = 0,
         stats: dict | None = None) -> None:
    """Advance ``hair`` (positions, previous) by ``dt`` seconds from the pose ``start`` to
    ``end`` in ``params.substeps`` substeps; ``params`` already clamped (SimParams.clamped)."""
    n_sub = max(int(params.substeps), 1)
    h = F32(dt / n_sub)
    for k in range(n_sub):
        f0, f1 = k / n_sub, (k + 1) / n_sub
        before, after = start.lerp(end, f0), start.lerp(end, f1)
        substep(hair, params, h, before, after, step_index * n_sub + k, stats)


def substep(hair: SimHair, params: SimParams, h: np.float32, before: Targets, after: Targets, index: int,
            stats: dict | None) -> None:
    upm = F32(params.units_per_metre)
    gravity = np.asarray(params.gravity_direction, np.float32)
    gravity = safe_normalize(gravity, F32([0, 0, -1])) * F32(params.gravity) * upm
    wind_dir = safe_normalize(np.asarray(params.wind_direction, np.float32), F32([1, 0, 0]))
    max_move = F32(params.max_speed) * upm * h
    slowed = 0
    for b, idx in enumerate(hair.buckets):
        p, q = hair.positions[idx], hair.previous[idx]          # (S, n, 3)
        target = after.points[idx]
        g_before, g_after = head_root_frames(hair, idx, b, before), head_root_frames(hair, idx, b, after)
        root_before, root_after = before.points[idx[:, 0]], after.points[idx[:, 0]]
        p, q = shock_propagation(p, q, params, h, g_before, g_after, root_before, root_after,
                                 hair.root_velocity[idx[:, 0]])
        hair.root_velocity[idx[:, 0]] = (root_after - root_before) / h
        p, q = integrate(p, q, params, h, gravity, wind_dir, idx[:, 0], index)
        p[:, 0], q[:, 0] = root_after, root_before
        start = q.copy()
        start[:, 0] = root_after        # the root where its pin puts it (a jumping head's too)
        p, q = shape_and_lengths(p, q, start, target, g_after, hair.rest_local[b], hair.rest_lengths[b], params, h)
        slack = hair.collision_slack[idx] if hair.collision_slack is not None else None
        p = collide(p, q, before, after, slack, params)
        if params.inextensible:
            p, q = follow_the_leader(p, q, hair.rest_lengths[b], params)
            p = collide(p, q, before, after, slack, params)
        p, q, n_slow = limit_speed(p, q, max_move)
        slowed += n_slow
        hair.positions[idx], hair.previous[idx] = p, q
    if stats is not None:
        stats["slowed_vertices"] = stats.get("slowed_vertices", 0) + slowed


def shock_propagation(p, q, params: SimParams, h, g_before, g_after, root_before, root_after, root_velocity):
    """Carry a share of the head's rigid motion (the root frame's turn and the root's move)
    to every vertex and its previous position (so no velocity is added)."""
    turn = g_after @ np.swapaxes(g_before, 1, 2)                   # (S, 3, 3)
    velocity = (root_after - root_before) / h
    acceleration = np.linalg.norm(velocity - root_velocity, axis=1) / h
    speed = np.linalg.norm(velocity, axis=1)
    jump = (acceleration > F32(params.vsp_threshold * params.units_per_metre)) | \
        (speed > F32(params.vsp_speed * params.units_per_metre))
    share = np.where(jump, F32(1.0), F32(params.vsp_coefficient))[:, None, None]

    def carried(x):
        return np.einsum("sij,snj->sni", turn, x - root_before[:, None]) + root_after[:, None]
    return (p + share * (carried(p) - p)).astype(np.float32), (q + share * (carried(q) - q)).astype(np.float32)


def integrate(p, q, params: SimParams, h, gravity, wind_dir, strands, index: int):
    """Verlet with damping: x' = x + k (x - x_prev) + a h^2, k = velocity_kept(damping, h), a =
    gravity + the wind's part across the segment into the vertex."""
    acceleration = np.broadcast_to(gravity, p.shape).astype(np.float32)
    if params.wind_strength > 0.0:
        gust = wind_dir + F32(params.wind_turbulence) * wind_noise(params.wind_seed, strands, index)
        wind = gust * F32(params.wind_strength * params.units_per_metre)            # (S, 3)
        tangent = safe_normalize(p[:, 1:] - p[:, :-1], F32([0, 0, 1]))
        across = wind[:, None] - np.einsum("sni,si->sn", tangent, wind)[..., None] * tangent
        acceleration = acceleration.copy()
        acceleration[:, 1:] += across
    keep = F32(velocity_kept(params.damping, float(h)))
    moved = p + keep * (p - q) + acceleration * (h * h)
    return moved.astype(np.float32), p


def follow_the_leader(p, q, rest_lengths, params: SimParams):
    """Each vertex moved onto its rest length from its parent along their current direction
    (the parent's own direction where they coincide), root to tip, so the next segment starts
    where the last vertex went; the parent's previous position takes ``ftl_damping`` of the
    child's move (DFTL: the correction is not kept as velocity of the pair)."""
    p, q = p.copy(), q.copy()
    direction = safe_normalize(p[:, 1] - p[:, 0], F32([0, 0, 1]))
    s = F32(params.ftl_damping)
    for j in range(p.shape[1] - 1):
        direction = safe_normalize(p[:, j + 1] - p[:, j], direction)
        placed = p[:, j] + direction * rest_lengths[:, j, None]
        if j > 0:
            q[:, j] += s * (placed - p[:, j + 1])
        p[:, j + 1] = placed
    return p, q


def limit_speed(p, q, max_move):
    v = p - q
    speed = np.sqrt(np.einsum("snk,snk->sn", v, v))
    fast = speed > max_move
    count = int(fast.sum())
    if count:
        scale = np.where(fast, max_move / np.maximum(speed, F32(1e-30)), F32(1.0))[..., None]
        q = (p - v * scale).astype(np.float32)
    return p, q, count
