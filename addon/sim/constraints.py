"""The shape and length constraints of one substep (numpy reference; the GPU step mirrors it),
solved together by XPBD (Macklin, Mueller and Chentanez 2016) so that a stiffness means the same
at every step: each compliant constraint's multiplier starts at zero each substep and grows
over the iterations, and every pass of the loop visits all three kinds in turn --
1. global shape: the vertices within the effective range pulled toward the rest pose carried by
   the head;
2. local shape, sequential from the root: each segment pulled toward its rest direction in its
   parent segment's frame (curls stay curls), the frame carried along;
3. lengths: a rigid one (length stiffness 1) by SHAKE (Ryckaert, Ciccotti and Berendsen 1977):
   the vertices move along the segments' directions at the substep's start, one Newton step on
   the strand's tridiagonal system per pass; the projection onto the nearest point instead loses
   energy in proportion to the step (a pendulum 37 % a swing at one substep). A compliant one by
   XPBD along its current direction, even segments then odd.
Solved one kind after the other (all global, then all local, then all lengths), the rigid
lengths had the last word and the sag of a stiff groom depended on the step (47 % between 1/48
and 1/480 s); iterated together it converges to the one equilibrium the compliances define.
Carried from substep to substep, the multipliers made the rest pose drift away exponentially
(an integral term on an undamped oscillator): they are not.

The local shape's pull has no reaction on the parent segment (a follower force: it holds a curl
through a fast head turn in one sweep, where the constraint with its true three-vertex gradient
needs many), so kept as velocity it pumps energy in: a curl at rest fluttered away, the faster
the more converged the solve (more substeps, more iterations; the old solver did so at 10
substeps too). ``local_damping`` of its moves is taken out of the velocity, as the DFTL
correction takes the follow-the-leader pass's: at the default 0.9 the rest pose holds at 10
substeps, the sag keeps its step independence, the curl its hold.

Loop count: the larger of ``local_iterations`` and ``length_iterations`` (each kind takes part
in its own count of passes; global shape in all). Where a vertex moved so far in the substep
that no SHAKE multipliers exist (a whipping tip), ``length_iterations`` projections onto the
nearest point then take what is left."""
from __future__ import annotations

import numpy as np

from .frames import safe_normalize, transported
from .params import SimParams, compliance

F32 = np.float32
BACKTRACKS = 4     # Newton steps halved at most this often where the residual would grow


def scaled_compliance(stiffness: float, h) -> np.float32:
    """alpha / h^2 of a stiffness share (XPBD's alpha-tilde)."""
    return F32(compliance(stiffness) / float(h * h))


def global_reach(n: int, global_range: float) -> np.ndarray:
    """(n,) bool: the vertices the global shape pulls (i < n * range; never the root)."""
    reach = np.arange(n) < n * global_range
    reach[0] = False
    return reach


def shape_and_lengths(p, q, start, target, root_frame, rest_local, rest_lengths, params: SimParams, h):
    """(p, q) after the constraints on ``p`` (S, n, 3), the roots pinned: ``q`` the previous
    positions (they take ``local_damping`` of the local shape's moves), ``start`` the substep's
    start positions (SHAKE's directions), ``target`` the head-carried rest pose, ``root_frame``
    the head-carried root frames (S, 3, 3)."""
    n = p.shape[1]
    reach = global_reach(n, params.global_range)
    use_global = params.global_stiffness > 0.0 and bool(reach.any())
    local_passes = params.local_iterations if params.local_stiffness > 0.0 else 0
    length_passes = params.length_iterations if n >= 2 and params.length_stiffness > 0.0 else 0
    a_global, a_local = scaled_compliance(params.global_stiffness, h), scaled_compliance(params.local_stiffness, h)
    a_length = scaled_compliance(params.length_stiffness, h) if length_passes else F32(0.0)
    p = p.copy()
    lam_global, lam_local, lam_length = np.zeros_like(p), np.zeros_like(p), np.zeros(p.shape[:2], np.float32)
    for k in range(max(local_passes, length_passes, int(use_global))):
        if use_global:
            global_pass(p, target, reach, a_global, lam_global)
        if k < local_passes:
            before = p.copy()
            local_pass(p, root_frame, rest_local, a_local, lam_local)
            q = q + F32(params.local_damping) * (p - before)
        if k < length_passes and a_length > 0.0:
            length_pass(p, rest_lengths, a_length, lam_length)
        elif k < length_passes:
            p = shake_step(p, start, rest_lengths)
    if length_passes and a_length == 0.0:
        for _ in range(length_passes):
            length_pass(p, rest_lengths, F32(0.0), lam_length)
    return p, q


def global_pass(p, target, reach, a, lam) -> None:
    """XPBD toward the target, in place: dl = (-(x - t) - a lam) / (1 + a)."""
    x = p[:, reach]
    dl = (-(x - target[:, reach]) - a * lam[:, reach]) / (F32(1.0) + a)
    p[:, reach] = x + dl
    lam[:, reach] += dl


def local_pass(p, root_frame, rest_local, a, lam) -> None:
    """One XPBD pass from the root, in place: segment j's goal is its rest vector (``rest_local[:,
    j]``, in the frame of segment j - 1, the head-carried root frame for j = 0) turned into the
    current frame; C = tip - goal, dl = (-C - a lam_j) / (w + a) with w = 1 for the root segment
    (its tip alone moves) and 2 for the others (both ends move, half each way); ``lam`` holds
    segment j's multiplier at row j + 1."""
    frame = root_frame
    for j in range(p.shape[1] - 1):
        goal = p[:, j] + np.einsum("sij,sj->si", frame, rest_local[:, j])
        w = F32(1.0) if j == 0 else F32(2.0)
        dl = (-(p[:, j + 1] - goal) - a * lam[:, j + 1]) / (w + a)
        p[:, j + 1] += dl
        if j > 0:
            p[:, j] -= dl
        lam[:, j + 1] += dl
        frame = transported(frame, p[:, j + 1] - p[:, j])


def length_pass(p, rest_lengths, a, lam) -> None:
    """XPBD on each segment, even segments then odd, in place: dl = (-(|r| - rest) - a lam) /
    (w_a + w_b + a) along r's direction, the root's weight 0 (a = 0: onto the nearest point)."""
    n = p.shape[1]
    w = np.ones(n, np.float32)
    w[0] = 0.0
    for parity in (0, 1):
        j = np.arange(parity, n - 1, 2)
        if not len(j):
            continue
        r = p[:, j + 1] - p[:, j]
        length = np.sqrt(np.einsum("snk,snk->sn", r, r))
        dl = (-(length - rest_lengths[:, j]) - a * lam[:, j + 1]) / (w[j] + w[j + 1] + a)
        lam[:, j + 1] += dl
        unit = safe_normalize(r, F32([0, 0, 1]))
        p[:, j] -= (w[j] * dl)[..., None] * unit
        p[:, j + 1] += (w[j + 1] * dl)[..., None] * unit


def shake_step(p, start, rest):
    """One Newton step of SHAKE for chains whose roots are pinned (unit masses), from zero
    multipliers on the current positions: x_i = x~_i + lam_{i-1} d_{i-1} - lam_i d_i (d: the
    start's segment vectors), so segment j is r~_j + w_j lam_j d_j - lam_{j+1} d_{j+1} - [j > 0]
    lam_{j-1} d_{j-1}, w_j = 1 + [j > 0]; the step solves the linearised |r_j|^2 = rest_j^2
    (one Newton step from the last pass's multipliers: r is linear in them), backtracked."""
    n = p.shape[1]
    d = (start[:, 1:] - start[:, :-1]).astype(np.float32)          # (S, m, 3), m = n - 1
    r = (p[:, 1:] - p[:, :-1]).astype(np.float32)
    w = np.full(n - 1, 2.0, np.float32)
    w[0] = 1.0
    residual = np.einsum("smk,smk->sm", r, r) - rest * rest
    diagonal = F32(2.0) * w * np.einsum("smk,smk->sm", r, d)
    upper = F32(-2.0) * np.einsum("smk,smk->sm", r[:, :-1], d[:, 1:])     # d r_j / d lam_{j+1}
    lower = F32(-2.0) * np.einsum("smk,smk->sm", r[:, 1:], d[:, :-1])     # d r_j / d lam_{j-1}, j >= 1
    step = tridiagonal_solve(lower, diagonal, upper, -residual)
    r = backtracked(r, d, w, rest, step, residual)
    out = p.copy()
    out[:, 1:] = p[:, :1] + np.cumsum(r, axis=1)
    return out.astype(np.float32)


def backtracked(r, d, w, rest, step, residual):
    """The segments after t ``step``, t = 1, 1/2, ... (per strand, BACKTRACKS halvings at most)
    for the first t whose largest residual is below the current one; ``r`` where none is."""
    worst = np.abs(residual).max(axis=1)
    t = np.ones(len(r), np.float32)
    done = np.zeros(len(r), bool)
    out = r.copy()
    for _ in range(BACKTRACKS + 1):
        trial = chain_segments(r, d, t[:, None] * step, w)
        res = np.einsum("smk,smk->sm", trial, trial) - rest * rest
        better = ~done & (np.abs(res).max(axis=1) < worst)
        out[better] = trial[better]
        done |= better
        t = np.where(done, t, t * F32(0.5))
    return out


def chain_segments(base, d, lam, w):
    """The segment vectors once the multipliers ``lam`` (S, m) moved the vertices."""
    move = lam[..., None] * d
    r = base + w[None, :, None] * move
    r[:, :-1] -= move[:, 1:]
    r[:, 1:] -= move[:, :-1]
    return r


def tridiagonal_solve(lower, diagonal, upper, rhs):
    """x of the tridiagonal systems (one per strand: row j is lower[j-1] x_{j-1} + diagonal[j]
    x_j + upper[j] x_{j+1} = rhs[j]), by elimination (Thomas); a pivot that vanishes or is not
    finite leaves that strand's step at 0 (its lengths are then the last ones found)."""
    m = diagonal.shape[1]
    c = np.zeros_like(diagonal)
    y = np.zeros_like(diagonal)
    ok = np.ones(diagonal.shape[0], bool)
    for j in range(m):
        pivot = diagonal[:, j] - (lower[:, j - 1] * c[:, j - 1] if j > 0 else F32(0.0))
        ok &= np.isfinite(pivot) & (np.abs(pivot) > F32(1e-30))
        safe = np.where(ok, pivot, F32(1.0))
        if j + 1 < m:
            c[:, j] = upper[:, j] / safe
        y[:, j] = (rhs[:, j] - (lower[:, j - 1] * y[:, j - 1] if j > 0 else F32(0.0))) / safe
    x = np.zeros_like(diagonal)
    for j in range(m - 1, -1, -1):
        x[:, j] = y[:, j] - (c[:, j] * x[:, j + 1] if j + 1 < m else F32(0.0))
    x = np.where((ok & np.isfinite(x).all(axis=1))[:, None], x, F32(0.0))
    return x.astype(np.float32)
