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
3. global shape constraints: the vertices within the effective range pulled toward the rest
   pose carried by the head;
4. local shape constraints, sequential from the root: each segment pulled toward its rest
   direction in its parent segment's frame (curls stay curls), the frame carried along;
5. length constraints, even segments then odd (neither pair shares a vertex), then (when
   ``inextensible``) one follow-the-leader pass from the root that puts each vertex at its
   rest length from its parent, with the dynamic FTL velocity correction (Mueller, Kim and
   Chentanez 2012): a few Jacobi iterations leave long strands stretched under gravity;
6. collisions with spheres and capsules (vertices pushed to the surface, inside the FTL sweep
   when there is one; a vertex inside a collider in the rest pose may stay as deep as it was
   there -- ``SimHair.collision_slack``);
7. speed limit: faster vertices lose the excess (kinetic energy stays bounded).
The loops below run over the vertex index along the strands, each line over all strands."""
from __future__ import annotations

import numpy as np

from .frames import any_perpendicular, safe_normalize, transported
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
        p = global_shape(p, target, params)
        p = local_shape(p, g_after, hair.rest_local[b], params)
        p = lengths(p, hair.rest_lengths[b], params)
        slack = hair.collision_slack[idx] if hair.collision_slack is not None else None
        if params.inextensible:
            p, q = follow_the_leader(p, q, hair.rest_lengths[b], params, after.colliders, slack)
        else:
            p = collide(p, after.colliders, slack, params)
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
    moved = p + F32(velocity_kept(params.damping, float(h))) * (p - q) + acceleration * (h * h)
    return moved.astype(np.float32), p


def global_shape(p, target, params: SimParams):
    n = p.shape[1]
    reach = np.arange(n) < n * params.global_range
    reach[0] = False
    if params.global_stiffness <= 0.0 or not reach.any():
        return p
    out = p.copy()
    out[:, reach] += F32(params.global_stiffness) * (target[:, reach] - p[:, reach])
    return out


def local_shape(p, root_frame, rest_local, params: SimParams):
    """``local_iterations`` passes from the root: segment j's goal is its rest vector
    (``rest_local[:, j]``, in the frame of segment j - 1, the head-carried root frame for j =
    0) turned into the current frame; the root segment moves its tip only."""
    if params.local_stiffness <= 0.0:
        return p
    s = F32(params.local_stiffness)
    p = p.copy()
    n = p.shape[1]
    for _ in range(params.local_iterations):
        frame = root_frame
        for j in range(n - 1):
            goal = p[:, j] + np.einsum("sij,sj->si", frame, rest_local[:, j])
            correction = s * (goal - p[:, j + 1])
            if j == 0:
                p[:, 1] += correction
            else:
                p[:, j + 1] += F32(0.5) * correction
                p[:, j] -= F32(0.5) * correction
            frame = transported(frame, p[:, j + 1] - p[:, j])
    return p


def lengths(p, rest_lengths, params: SimParams):
    """Each segment back to its rest length, even segments then odd; the root does not move."""
    n = p.shape[1]
    if n < 2 or params.length_iterations <= 0:
        return p
    p = p.copy()
    w = np.ones(n, np.float32)
    w[0] = 0.0
    s = F32(params.length_stiffness)
    for _ in range(params.length_iterations):
        for parity in (0, 1):
            j = np.arange(parity, n - 1, 2)
            if not len(j):
                continue
            d = p[:, j + 1] - p[:, j]
            length = np.sqrt(np.einsum("snk,snk->sn", d, d))
            ok = length > F32(1e-12)
            stretch = np.where(ok, (length - rest_lengths[:, j]) / np.where(ok, length, F32(1.0)), F32(0.0))
            correction = (s * stretch)[..., None] * d
            wa, wb = w[j], w[j + 1]
            share_a = (wa / np.maximum(wa + wb, F32(1e-30)))[None, :, None]
            share_b = (wb / np.maximum(wa + wb, F32(1e-30)))[None, :, None]
            p[:, j] += share_a * correction
            p[:, j + 1] -= share_b * correction
    return p


def follow_the_leader(p, q, rest_lengths, params: SimParams, colliders=None, slack=None):
    """Each vertex moved onto its rest length from its parent along their current direction
    (the parent's own direction where they coincide) and then out of the colliders -- onto
    the collider's surface still at its rest length from the parent where it can be -- root
    to tip, so the next segment starts where the collided vertex is; the parent's previous
    position takes ``ftl_damping`` of the child's move (DFTL: the correction is not kept as
    velocity of the pair)."""
    p, q = p.copy(), q.copy()
    direction = safe_normalize(p[:, 1] - p[:, 0], F32([0, 0, 1]))
    s = F32(params.ftl_damping)
    for j in range(p.shape[1] - 1):
        direction = safe_normalize(p[:, j + 1] - p[:, j], direction)
        placed = p[:, j] + direction * rest_lengths[:, j, None]
        placed = collide_points(placed[:, None], colliders, None if slack is None else slack[:, j + 1, None],
                                params, p[:, j, None], rest_lengths[:, j, None])[:, 0]
        if j > 0:
            q[:, j] += s * (placed - p[:, j + 1])
        p[:, j + 1] = placed
    return p, q


def collide(p, colliders: np.ndarray, slack, params: SimParams):
    """Every vertex but the root pushed out of the colliders (``slack`` (S, n, C) or None)."""
    if not params.collisions or colliders is None or not len(colliders):
        return p
    p = p.copy()
    p[:, 1:] = collide_points(p[:, 1:], colliders, None if slack is None else slack[:, 1:], params)
    return p


def collide_points(x, colliders: np.ndarray, slack, params: SimParams, anchor=None, length=None):
    """Points ``x`` (S, k, 3) pushed out of each sphere / capsule (rows ax ay az bx by bz r,
    world space) to its radius less the point's slack for it (``slack`` (S, k, C) or None).
    With an ``anchor`` (S, k, 3) and ``length`` (S, k) -- the FTL pass's parent and rest
    length -- a point goes to the circle where the collider's surface (taken as the sphere
    about the axis point nearest it) meets the sphere of that length about the anchor, at the
    circle's point nearest it; straight out where the two do not meet."""
    if not params.collisions or colliders is None or not len(colliders):
        return x
    for i, c in enumerate(colliders.astype(np.float32)):
        a, b = c[:3], c[3:6]
        r = c[6] if slack is None or i >= slack.shape[2] else c[6] - slack[..., i]
        ab = b - a
        denom = F32(np.dot(ab, ab))
        t = np.clip(((x - a) @ ab) / denom, 0.0, 1.0) if denom > 1e-20 else np.zeros(x.shape[:-1], F32)
        closest = a + t[..., None] * ab
        d = x - closest
        dist = np.sqrt(np.einsum("...k,...k->...", d, d))
        radius = np.broadcast_to(r, dist.shape)
        inside = dist < radius
        if inside.any():
            pushed = closest + safe_normalize(d, F32([0, 0, 1])) * radius[..., None]
            if anchor is not None:
                pushed = kept_length(pushed, x, closest, radius, anchor, length)
            x = np.where(inside[..., None], pushed, x).astype(np.float32)
    return x


def kept_length(pushed, x, centre, radius, anchor, length):
    """The point of the circle {|y - centre| = radius, |y - anchor| = length} nearest ``x``
    (``pushed`` where the spheres do not meet)."""
    u = centre - anchor
    d = np.sqrt(np.einsum("...k,...k->...", u, u))
    ok = d > F32(1e-12)
    along = np.where(ok, (d * d + length * length - radius * radius) / (F32(2.0) * np.where(ok, d, F32(1.0))), F32(0.0))
    h2 = length * length - along * along
    meets = ok & (h2 >= 0.0) & (np.abs(along) <= length)
    axis = safe_normalize(u, F32([0, 0, 1]))
    off = x - anchor
    perp = off - np.einsum("...k,...k->...", off, axis)[..., None] * axis
    side = safe_normalize(perp, any_perpendicular(axis))
    on_circle = anchor + along[..., None] * axis + np.sqrt(np.maximum(h2, F32(0.0)))[..., None] * side
    return np.where(meets[..., None], on_circle, pushed).astype(np.float32)


def collision_slack(points: np.ndarray, colliders: np.ndarray) -> np.ndarray:
    """(P, C): how deep each point is inside each collider (0 outside) -- the rest pose's
    own penetration, which the collisions then leave alone (roots on a scalp that the
    spheres only approximate are not torn out of it)."""
    out = np.zeros((len(points), len(colliders)), np.float32)
    for i, c in enumerate(np.asarray(colliders, np.float32)):
        a, b, r = c[:3], c[3:6], c[6]
        ab = b - a
        denom = float(ab @ ab)
        t = np.clip(((points - a) @ ab) / denom, 0.0, 1.0) if denom > 1e-20 else np.zeros(len(points), np.float32)
        dist = np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
        out[:, i] = np.maximum(r - dist, 0.0)
    return out


def limit_speed(p, q, max_move):
    v = p - q
    speed = np.sqrt(np.einsum("snk,snk->sn", v, v))
    fast = speed > max_move
    count = int(fast.sum())
    if count:
        scale = np.where(fast, max_move / np.maximum(speed, F32(1e-30)), F32(1.0))[..., None]
        q = (p - v * scale).astype(np.float32)
    return p, q, count
