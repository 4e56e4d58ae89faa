"""The GPU strand solver (addon/sim/gpu.py, gpu_shaders/sim/) against the numpy reference
(addon/sim/reference.py): from the same state and parameters, N steps on both agree to
float32 rounding.

Why they are not bit-equal, and how the bounds were set: both run float32, and the kernels
sum a dot product as numpy's einsum does (sim_dot: llvmpipe's own dot() gave the last bit off
for ~30% of inputs), but numpy's matrix products (``@``: OpenBLAS, fused multiply-adds on this
machine) round otherwise -- the head-carried frames' turn in shock propagation, the local
shape's 3 x 3 systems -- and the errors compound: Verlet carries each step's rounding into
the next step's velocity, and the local shape constraint carries a frame through one minimal
rotation per segment (63 for a 64-vertex strand, several passes a substep), so a last-bit
difference at the root turns up amplified at the tip; SHAKE's line search (accept the Newton
step, or halve it) turns one into a different step where the tip whips (see
test_shake_lengths_on_short_strands). Each bound below is about 4x the worst difference
measured on llvmpipe (over every step of the run, positions and previous positions, in metres
on hair ~0.3 m long; the measured value is in the comment), and each test also checks that
the hair moved far more than its bound, so no bound is one that cannot fail. The scenes keep clear of strands folded
back on themselves, where both sides' rounding is amplified ~1 / (1 + cos) by the frames
carried through the fold (see the jumping head). The wind hash is integer arithmetic:
bit-equal. The roots are pinned to the target points, which both sides take as they are:
bit-equal too."""
from dataclasses import replace

import numpy as np
import pytest

from hair_preview.addon.gpu import dispatch, gl_state
from hair_preview.addon.gpu.gl_context import TIER_33
from hair_preview.addon.sim import gpu as sim_gpu
from hair_preview.addon.sim import collisions, reference, sdf
from hair_preview.addon.sim.gpu import GpuSolver, sim_defines
from hair_preview.addon.sim.hair import FollowMap, SimHair, Targets
from hair_preview.addon.sim.params import SimError, SimParams
from hair_preview.addon.strands import StrandSet

from collider_meshes import box_mesh, head_mesh

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

FPS = 30.0
HEAD = 0.1                       # head sphere radius (m): roots just inside it
COUNTS = (2, 5, 16, 64)          # vertex counts of the mixed groom (one bucket each)
SPHERE = (0.0, 0.0, 0.0, HEAD, 0.0, 0.0, 0.0, HEAD)     # Targets' capsule rows: a, r0, b, r1
CAPSULE = (-0.25, 0.0, -0.22, 0.07, 0.25, 0.05, -0.22, 0.07)   # shoulders under the hair
QUIET = SimParams(global_stiffness=0.0, local_stiffness=0.0, length_iterations=0, inextensible=False,
                  collisions=False)
MEASURE = False                # True: print each run's worst difference (to set the bounds)


@pytest.fixture(scope="module")
def gpu(gpu):
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    return gpu


def groom(counts=COUNTS, per_count=6, seed=3, length=0.3) -> StrandSet:
    """Curly strands ``length`` long from roots on the top of the head sphere (just inside it)."""
    rng = np.random.default_rng(seed)
    strands, sizes = [], []
    for n in counts:
        for _ in range(per_count):
            d = rng.normal(size=3)
            d[2] = abs(d[2]) + 0.5
            d /= np.linalg.norm(d)
            u = np.cross(d, [0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0])
            u /= np.linalg.norm(u)
            v = np.cross(d, u)
            phase = rng.uniform(0, 2 * np.pi) + 0.7 * np.arange(n - 1)
            tilt = rng.uniform(0.2, 0.7)
            seg = (np.cos(tilt) * d + np.sin(tilt) * (np.cos(phase)[:, None] * u + np.sin(phase)[:, None] * v))
            seg *= length / (n - 1)
            root = 0.98 * HEAD * d
            strands.append(np.concatenate([root[None], root + np.cumsum(seg, axis=0)]))
            sizes.append(n)
    return StrandSet.from_counts(np.concatenate(strands).astype(np.float32), np.array(sizes))


def rotation(frame: float) -> np.ndarray:
    a, b = 0.5 * np.sin(0.25 * frame), 0.3 * np.sin(0.17 * frame + 0.4)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return rz @ rx


def posed(rest: np.ndarray, colliders=(), moving=False, teleport_at=None, fields=()):
    """targets(frame): the rest pose (and colliders: capsule rows, SignedDistanceFields in head
    space) carried by the head, still or moving (turning and swaying; jumping 0.25 m at
    ``teleport_at``)."""
    colliders = np.asarray(colliders, np.float64).reshape(-1, 8)

    def targets(frame: int) -> Targets:
        if not moving:
            m, t = np.eye(3), np.zeros(3)
        else:
            m = rotation(frame)
            t = np.array([0.06 * np.sin(0.2 * frame), 0.04 * np.cos(0.3 * frame) - 0.04, 0.0])
            if teleport_at is not None and frame >= teleport_at:
                t = t + np.array([0.25, 0.0, 0.0])
        rows = colliders.copy()
        rows[:, :3] = colliders[:, :3] @ m.T + t
        rows[:, 4:7] = colliders[:, 4:7] @ m.T + t
        head = np.eye(4)
        head[:3, :3], head[:3, 3] = m, t
        poses = tuple(collisions.FieldPose(f, np.linalg.inv(head)) for f in fields)
        return Targets((rest.astype(np.float64) @ m.T + t).astype(np.float32), m.astype(np.float32),
                       rows.astype(np.float32), poses)
    return targets


def run_both(gpu, rest: StrandSet, params: SimParams, steps: int, targets, slack=False, warm=0):
    """``warm`` steps of the reference, then ``steps`` steps of the reference and the GPU from
    its state (the same on both); returns (reference hair, GPU hair, the worst difference over
    the compared steps, per-step slowed counts (reference, GPU), the largest move from the
    start)."""
    params, _ = params.clamped(1.0 / FPS)
    t0 = targets(0)
    ref, dev = SimHair(rest, t0), SimHair(rest, t0)
    if slack:
        ref.collision_slack = collisions.collision_slack(t0.points, t0.colliders, t0.fields,
                                                         params.collision_margin * params.units_per_metre)
        dev.collision_slack = ref.collision_slack.copy()
    for k in range(warm):
        reference.step(ref, params, 1.0 / FPS, targets(k), targets(k + 1), k)
    dev.restore(ref.state())
    solver = GpuSolver(gpu, dev)
    worst, slowed = 0.0, []
    try:
        for k in range(warm, warm + steps):
            a, b = targets(k), targets(k + 1)
            s_ref, s_gpu = {}, {}
            reference.step(ref, params, 1.0 / FPS, a, b, k, s_ref)
            solver.step(params, 1.0 / FPS, a, b, k, s_gpu)
            solver.download()
            worst = max(worst, float(np.abs(ref.positions - dev.positions).max()),
                        float(np.abs(ref.previous - dev.previous).max()),
                        float(np.abs(ref.root_velocity - dev.root_velocity).max()) / FPS)
            slowed.append((s_ref["slowed_vertices"], s_gpu["slowed_vertices"]))
        assert np.isfinite(dev.positions).all() and np.isfinite(dev.previous).all()
        # the roots: pinned to the end pose's points, which both sides take as they are
        roots = rest.offsets[:-1]
        assert np.array_equal(dev.positions[roots], b.points[roots])
        assert np.array_equal(ref.positions[roots], dev.positions[roots])
    finally:
        solver.release()
    moved = float(np.abs(ref.positions - t0.points).max())
    if MEASURE:
        print(f"\nworst GPU - numpy difference {worst:.3g} m over {steps} steps after {warm}; moved {moved:.3g} m; "
              f"slowed {sum(s for s, _ in slowed)}")
    return ref, dev, worst, slowed, moved


def run_reference(rest: StrandSet, params: SimParams, steps: int, targets, slack=False) -> SimHair:
    params, _ = params.clamped(1.0 / FPS)
    t0 = targets(0)
    hair = SimHair(rest, t0)
    if slack:
        hair.collision_slack = collisions.collision_slack(t0.points, t0.colliders)
    for k in range(steps):
        reference.step(hair, params, 1.0 / FPS, targets(k), targets(k + 1), k)
    return hair


def check(worst, moved, bound):
    assert worst <= bound, f"GPU and numpy differ by {worst:.3g} m (bound {bound:.3g})"
    assert moved > 100 * bound, f"the hair moved only {moved:.3g} m: the test says nothing"


# -- the wind hash ---------------------------------------------------------------------------------
def test_wind_hash_is_the_references_bit_for_bit(gpu):
    ctx = gpu.ctx
    prog = gpu.programs.compute("sim/wind_noise.comp", gpu.tier, sim_defines())
    strands = np.concatenate([np.arange(5000), np.random.default_rng(0).integers(0, 2 ** 32, 3000)]).astype(np.uint32)
    gpu.make_current()
    with gl_state.preserved():
        inputs = ctx.buffer(strands.tobytes())
        out = ctx.buffer(reserve=12 * len(strands))
        try:
            inputs.bind_to_storage_buffer(sim_gpu.SIM_SSBO["FOLLOW_GUIDES"])
            out.bind_to_storage_buffer(sim_gpu.SIM_SSBO["FOLLOW_POINTS"])
            for seed, step in ((0, 0), (7, 1), (123456, 99999), (1 << 30, (1 << 32) - 1)):
                prog["sim_noise_count"].value = len(strands)
                prog["sim_wind_seed"].value = tuple((seed * 3 + axis) % (1 << 32) for axis in range(3))
                prog["sim_noise_step"].value = step
                prog.run(*dispatch.dispatch_groups(len(strands), sim_gpu.ITEM_GROUP))
                ctx.memory_barrier()
                got = np.frombuffer(out.read(), np.float32).reshape(-1, 3)
                want = reference.wind_noise(seed, strands, step)
                assert got.tobytes() == want.tobytes(), (seed, step)
        finally:
            inputs.release()
            out.release()


# -- agreement -------------------------------------------------------------------------------------
def test_gravity_only(gpu):
    rest = groom()
    _, _, worst, _, moved = run_both(gpu, rest, QUIET, 2, posed(rest.points), warm=10)
    check(worst, moved, 1e-5)          # measured 2.3e-06 (free fall: 0.4 m in 12 steps)


@pytest.mark.parametrize("inextensible, bound", [(False, 1e-5), (True, 1.5e-5)])   # measured 2.5e-06, 3.5e-06
def test_all_constraints(gpu, inextensible, bound):
    rest = groom()
    params = SimParams(global_stiffness=0.3, global_range=0.4, local_stiffness=0.6, local_iterations=3,
                       length_iterations=5, inextensible=inextensible, collisions=False)
    _, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points), warm=2)
    check(worst, moved, bound)


def test_wind_with_turbulence(gpu):
    rest = groom()
    params = replace(SimParams(wind_strength=6.0, wind_turbulence=0.8, wind_seed=5, wind_direction=(1.0, 0.5, 0.0)),
                     collisions=False)
    _, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points), warm=2)
    check(worst, moved, 1e-5)          # measured 2.6e-06


def test_moving_turning_head_with_substeps(gpu):
    """The head sways and turns (start and end poses differ every step); 3 substeps lerp the
    poses: the roots pinned to them, a share of the head's motion carried down each strand."""
    rest = groom()
    params = SimParams(substeps=3, collisions=False)
    _, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points, moving=True), warm=2)
    check(worst, moved, 1.5e-5)        # measured 3.8e-06


def test_a_jumping_head_carries_the_whole_strand(gpu):
    """The head jumps 0.25 m in one step: the roots' acceleration passes the shock
    propagation's threshold and the whole strand follows (without the threshold it ends
    elsewhere). The jump is kept where the hair does not fold: a 0.4 m jump folds the 64-vertex
    strands to 170 degrees, where a frame carried through the fold turns ~100x its rounding
    (1 / (1 + cos)) and the follow-the-leader pass swings the rest of the strand by it -- the
    reference then differs from itself by 2e-5 m after one step from a state perturbed by 1e-7 m,
    and from the GPU by 2e-4 m, and chaotically by centimetres 20 steps on."""
    rest = groom()
    params = SimParams(substeps=3, collisions=False)
    targets = posed(rest.points, moving=True, teleport_at=4)
    ref, _, worst, _, moved = run_both(gpu, rest, params, 1, targets, warm=3)
    check(worst, moved, 5e-6)          # measured 8.8e-07 (the jump's frame)
    unshocked = run_reference(rest, replace(params, vsp_threshold=1e9), 4, targets)
    assert np.abs(unshocked.positions - ref.positions).max() > 0.01  # the threshold mattered


@pytest.mark.parametrize("inextensible", [False, True])
def test_collisions_with_a_sphere_and_a_capsule(gpu, inextensible):
    """The hair falls onto the head sphere and the shoulders' capsule; the roots start inside
    the sphere (its rest-pose slack keeps them there)."""
    rest = groom()
    targets = posed(rest.points, (SPHERE, CAPSULE), moving=True)
    params = SimParams(substeps=2, inextensible=inextensible)
    ref, dev, worst, _, moved = run_both(gpu, rest, params, 2, targets, slack=True, warm=2)
    check(worst, moved, 1.5e-5)        # measured 2.9e-06 without the FTL pass, 3.6e-06 with it
    free = run_reference(rest, replace(params, collisions=False), 4, targets, slack=True)
    assert np.abs(free.positions - ref.positions).max() > 0.005      # the colliders did something
    end = targets(4)
    for i, row in enumerate(end.colliders):                               # ... and the hair is outside
        a, b, r = row[:3], row[4:7], row[3]
        t = np.clip((dev.positions - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-20), 0, 1)
        dist = np.linalg.norm(dev.positions - (a + t[:, None] * (b - a)), axis=1)
        inside = dist < r - 1e-4
        ref_dist = np.linalg.norm(ref.positions - (a + np.clip((ref.positions - a) @ (b - a) / max(
            float((b - a) @ (b - a)), 1e-20), 0, 1)[:, None] * (b - a)), axis=1)
        assert (inside == (ref_dist < r - 1e-4)).all()                  # where numpy leaves them


def test_speed_limit_slows_the_same_vertices(gpu):
    rest = groom()
    params = SimParams(max_speed=0.6, substeps=3, collisions=False)
    _, _, worst, slowed, moved = run_both(gpu, rest, params, 1, posed(rest.points, moving=True, teleport_at=3),
                                          warm=7)
    check(worst, moved, 2e-5)          # measured 1.3e-06 (frames after the jump: slowed)
    assert sum(s for s, _ in slowed) > 100
    assert [s for s, _ in slowed] == [s for _, s in slowed]


def test_many_work_groups_go_along_y(gpu, monkeypatch):
    """More strands than one dispatch row holds (65535 groups) take a second dimension: the
    row made short here, every strand still simulated once."""
    monkeypatch.setattr(dispatch, "MAX_GROUPS_X", 5)
    assert dispatch.dispatch_groups(24) == (5, 5, 1)
    rest = groom()
    _, _, worst, _, moved = run_both(gpu, rest, SimParams(collisions=False), 2, posed(rest.points, moving=True),
                                     warm=2)
    check(worst, moved, 2e-5)          # measured 4.6e-06


# -- XPBD shape, SHAKE and compliant lengths (constraints.py, constraints.glsl, shake.glsl) ---------
FREE = SimParams(damping=0.0, global_stiffness=0.0, local_stiffness=0.0, inextensible=False, collisions=False,
                 vsp_coefficient=0.0)
SHORT = (2, 5, 16)               # strands SHAKE solves: the 64-vertex ones whip (see below)


def pendulums() -> StrandSet:
    """Five rigid pendulums 0.3 m long, released at 10 to 120 degrees in different planes."""
    points = []
    for k, degrees in enumerate((10.0, 30.0, 60.0, 90.0, 120.0)):
        theta, azimuth = np.radians(degrees), 0.7 * k
        root = np.array([0.02 * k, 0.0, 0.0])
        tip = 0.3 * np.array([np.sin(theta) * np.cos(azimuth), np.sin(theta) * np.sin(azimuth), -np.cos(theta)])
        points += [root, root + tip]
    return StrandSet.from_counts(np.array(points, np.float32), np.full(5, 2))


@pytest.mark.parametrize("inextensible", [False, True])
def test_a_rigid_pendulum_swings_alike(gpu, inextensible):
    """SHAKE's Newton steps on one segment (its 1 x 1 system), 30 frames of 8 substeps without
    damping, then the projections and (inextensible) the FTL pass: without shock propagation
    (vsp 0, a still head) the GPU gives numpy's states bit for bit on llvmpipe."""
    rest = pendulums()
    _, _, worst, _, moved = run_both(gpu, rest, replace(FREE, inextensible=inextensible), 30, posed(rest.points))
    check(worst, moved, 1e-6)          # measured 0


@pytest.mark.parametrize("moving", [False, True])
def test_shake_lengths_on_short_strands(gpu, moving):
    """The default solver (XPBD shape, SHAKE lengths, the FTL pass) on strands of 2, 5 and 16
    vertices, a still and a moving head. On 64-vertex strands whipping under gravity SHAKE finds
    no multipliers for the tip, and its line search's accept / halve decisions flip on a last-bit
    difference: the reference then differs from itself by ~1e-2 m within 10 frames from a state
    perturbed by 1e-7 m (measured), where these strands stay within ~2e-5 m of it."""
    rest = groom(counts=SHORT)
    _, _, worst, _, moved = run_both(gpu, rest, SimParams(collisions=False), 3, posed(rest.points, moving=moving),
                                     warm=2)
    check(worst, moved, 4e-5)          # measured 8.8e-06 (still), 9.8e-06 (moving)


def test_compliant_lengths(gpu):
    """Length stiffness 0.5: XPBD length passes (even segments, then odd) iterated with the
    shape passes, no SHAKE, no FTL pass: the strands stretch under gravity, alike."""
    rest = groom(counts=SHORT)
    params = SimParams(global_stiffness=0.3, global_range=0.4, local_stiffness=0.6, length_stiffness=0.5,
                       inextensible=False, collisions=False)
    ref, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points), warm=2)
    check(worst, moved, 1.5e-5)        # measured 3.2e-06
    segments = np.linalg.norm(np.diff(ref.positions.reshape(-1, 3), axis=0), axis=1)
    rest_segments = np.linalg.norm(np.diff(rest.points, axis=0), axis=1)
    inside = np.ones(len(segments), bool)
    inside[rest.offsets[1:-1] - 1] = False                                # the gaps between strands
    assert (segments[inside] / rest_segments[inside]).max() > 1.01          # compliant: they stretched


@pytest.mark.parametrize("moving", [False, True])
def test_xpbd_shape_constraints_over_substeps(gpu, moving):
    """Global and local shape by XPBD, their multipliers from zero each substep and carried
    over the substep's 3 passes (8 substeps a frame: max_substep), lengths by the FTL pass alone,
    on the whole groom (64-vertex strands too), a still and a turning head."""
    rest = groom()
    params = SimParams(global_stiffness=0.3, global_range=0.4, local_stiffness=0.6, local_iterations=3,
                       length_iterations=0, collisions=False)
    _, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points, moving=moving), warm=2)
    check(worst, moved, 2.5e-5)        # measured 5.8e-06 (still), 3.2e-06 (moving)


def test_degenerate_strands_stay_finite_and_alike(gpu):
    """Coincident vertices (zero rest lengths: SHAKE's pivots vanish, the local shape's parent
    has no length) and a strand folded back on itself: every division guarded as numpy guards
    it, no NaN."""
    points = np.array([[0, 0, 0], [0, 0, 0.1], [0, 0, 0.1], [0, 0.1, 0.1],           # a repeated vertex
                       [0.1, 0, 0], [0.1, 0, 0.1], [0.1, 0, 0],                         # folded back
                       [0.2, 0, 0], [0.2, 0, 0], [0.2, 0, 0]], np.float32)             # no length at all
    rest = StrandSet.from_counts(points, np.array([4, 3, 3]))
    ref, dev, worst, _, moved = run_both(gpu, rest, SimParams(collisions=False), 10, posed(rest.points))
    assert np.isfinite(ref.positions).all()
    check(worst, moved, 1e-6)          # measured 0


def test_a_restored_state_steps_on_as_the_uninterrupted_run(gpu):
    """The GPU keeps no solver state but hair.STATE (the multipliers start at zero each
    substep): three frames, the state downloaded, restored into a new SimHair and uploaded by a
    new solver, three more -- bit for bit the six frames of one solver."""
    rest = groom(counts=(5, 16, 64), per_count=3)
    targets = posed(rest.points, moving=True)
    params, _ = SimParams(collisions=False).clamped(1.0 / FPS)
    runs = []
    for cut in (None, 3):
        hair = SimHair(rest, targets(0))
        solver = GpuSolver(gpu, hair)
        try:
            for k in range(6):
                if k == cut:
                    solver.download()
                    saved = hair.state()
                    solver.release()
                    hair = SimHair(rest, targets(0))
                    hair.restore(saved)
                    solver = GpuSolver(gpu, hair)
                solver.step(params, 1.0 / FPS, targets(k), targets(k + 1), k)
            solver.download()
        finally:
            solver.release()
        runs.append(hair.state())
    assert set(runs[0]) == {"positions", "previous", "root_velocity"}
    for name in runs[0]:
        assert np.array_equal(runs[0][name], runs[1][name]), name
    assert np.abs(runs[0]["positions"] - targets(0).points).max() > 1e-2


# -- the layout: 64 / N strands of padded size N in a work group ------------------------------------
MIXED = (2, 3, 4, 5, 8, 16, 17, 33, 64)     # six padded sizes, four of them with two vertex counts


def test_padded_sizes_and_their_strand_lists():
    assert [sim_gpu.strand_lanes(n) for n in (2, 3, 4, 5, 8, 9, 16, 17, 32, 33, 64)] == \
        [2, 4, 4, 8, 8, 16, 16, 32, 32, 64, 64]
    offsets = np.cumsum([0, 5, 2, 64, 3, 4, 17, 8])
    assert [(n, s.tolist()) for n, s in sim_gpu.lane_lists(offsets)] == \
        [(2, [1]), (4, [3, 4]), (8, [0, 6]), (32, [5]), (64, [2])]


@pytest.mark.parametrize("scene", ["constraints", "ftl", "wind", "collisions"])
def test_a_mix_of_strand_lengths(gpu, scene):
    """Strands of 2 .. 64 vertices in one groom, five of each, in a shuffled order: each padded
    size on its own dispatch over its strand list, slots of N lanes holding strands of fewer
    vertices (3 in 4, 5 in 8, 17 in 32, 33 in 64), the last group of every size but 64 part
    empty. Each scene is an agreement test above, with its bound, on this groom. Its seed keeps
    the strands from folding back on themselves (most seeds fold one of the 45 to 160 degrees or
    more somewhere in a scene, which amplifies the rounding, see the module's docstring: the
    one-strand-per-group layout gave these states bit for bit on llvmpipe, folds included)."""
    rest = groom(counts=MIXED, per_count=5, seed=20)
    order = np.random.default_rng(1).permutation(rest.strand_count)
    counts = rest.points_per_strand[order]
    rest = StrandSet.from_counts(np.concatenate([rest.points[rest.offsets[k]:rest.offsets[k + 1]] for k in order]),
                                 counts)
    constraints = SimParams(global_stiffness=0.3, global_range=0.4, local_stiffness=0.6, local_iterations=3,
                            length_iterations=5, inextensible=False, collisions=False)
    params, colliders, moving, bound = {
        "constraints": (constraints, (), False, 6e-6),                # measured 1.06e-06
        "ftl": (replace(constraints, inextensible=True), (), False, 1.5e-5),   # measured 3.3e-06
        "wind": (replace(SimParams(wind_strength=6.0, wind_turbulence=0.8, wind_seed=5, wind_direction=(1.0, 0.5, 0.0)),
                         collisions=False), (), False, 1e-5),          # measured 8.9e-07
        "collisions": (SimParams(substeps=2, inextensible=True), (SPHERE, CAPSULE), True, 8e-6),   # measured 5.4e-07
    }[scene]
    assert [n for n, _ in sim_gpu.lane_lists(rest.offsets)] == [2, 4, 8, 16, 32, 64]
    _, _, worst, _, moved = run_both(gpu, rest, params, 2, posed(rest.points, colliders, moving=moving),
                                     slack=bool(colliders), warm=2)
    check(worst, moved, bound)


def test_a_strand_count_not_a_multiple_of_the_slots(gpu, monkeypatch):
    """69 four-vertex strands: four full groups of 16 slots and 5 strands in a fifth, whose other
    11 slots compute a copy of the last strand and write nothing; the dispatch row cut to 2
    groups makes the grid 2 x 3, its sixth group past the list. The speed limit counts every
    vertex once (an idle slot's copy would count its strand's again)."""
    monkeypatch.setattr(dispatch, "MAX_GROUPS_X", 2)
    assert dispatch.dispatch_groups(69, sim_gpu.STRAND_GROUP // 4) == (2, 3, 1)
    rest = groom(counts=(4,), per_count=69)
    params = SimParams(max_speed=0.6, substeps=3, collisions=False)
    _, _, worst, slowed, moved = run_both(gpu, rest, params, 2, posed(rest.points, moving=True, teleport_at=8),
                                          warm=7)
    check(worst, moved, 2e-5)          # measured 3.6e-07
    assert sum(s for s, _ in slowed) > 100
    assert [s for s, _ in slowed] == [s for _, s in slowed]


# -- follow hairs --------------------------------------------------------------------------------
def test_follow_hairs_match_the_follow_map(gpu):
    n, follow = 16, 3
    rest = groom(counts=(n,), per_count=12, seed=8)
    guides = rest.points.reshape(-1, n, 3)
    rng = np.random.default_rng(4)
    follow_rest = (np.repeat(guides, follow, axis=0)
                   + rng.normal(scale=0.01, size=(len(guides) * follow, 1, 3))
                   + rng.normal(scale=0.002, size=(len(guides) * follow, n, 3))).astype(np.float32)
    fmap = FollowMap(guides, follow_rest, np.repeat(np.arange(len(guides)), follow))
    targets = posed(rest.points, moving=True)
    params, _ = SimParams(collisions=False).clamped(1.0 / FPS)
    hair = SimHair(rest, targets(0))
    solver = GpuSolver(gpu, hair)
    try:
        worst = 0.0
        for k in range(12):
            solver.step(params, 1.0 / FPS, targets(k), targets(k + 1), k)
            got = solver.follow(fmap, targets(k + 1))
            solver.download()
            want = fmap.follow(hair.positions[hair.buckets[0]],
                               reference.head_root_frames(hair, hair.buckets[0], 0, targets(k + 1)))
            assert got.shape == want.shape == follow_rest.shape and got.dtype == np.float32
            worst = max(worst, float(np.abs(got - want).max()))
        if MEASURE:
            print(f"\nfollow hairs: worst difference {worst:.3g} m")
        assert worst <= 2e-6                         # measured 4.0e-07
        assert np.abs(want - follow_rest).max() > 100 * 2e-6
        wrong = FollowMap(guides, follow_rest[:2], [0, 1])
        wrong.guide_of = np.array([0, len(guides)])
        with pytest.raises(SimError, match="guides"):
            solver.follow(wrong, targets(0))
    finally:
        solver.release()
    mixed = SimHair(groom(), None)
    solver = GpuSolver(gpu, mixed)
    try:
        with pytest.raises(SimError, match="one vertex count"):
            solver.follow(fmap, Targets(mixed.rest))
    finally:
        solver.release()


# -- state, GL state, resources, refusals ---------------------------------------------------------
def test_upload_and_download_carry_the_state(gpu):
    """A state restored on the CPU and uploaded steps on exactly as it did the first time."""
    rest = groom(counts=(5, 16), per_count=4)
    targets = posed(rest.points, (SPHERE,), moving=True)
    params, _ = SimParams(substeps=2).clamped(1.0 / FPS)
    hair = SimHair(rest, targets(0))
    solver = GpuSolver(gpu, hair)
    try:
        for k in range(3):
            solver.step(params, 1.0 / FPS, targets(k), targets(k + 1), k)
        solver.download()
        saved = hair.state()
        runs = []
        for _ in range(2):
            hair.restore(saved)
            solver.upload()
            for k in range(3, 6):
                solver.step(params, 1.0 / FPS, targets(k), targets(k + 1), k)
            solver.download()
            runs.append(hair.state())
        for name in saved:
            assert np.array_equal(runs[0][name], runs[1][name]), name
        assert np.abs(runs[0]["positions"] - saved["positions"]).max() > 1e-3
    finally:
        solver.release()



def test_gl_state_is_left_as_found(gpu):
    """A host's unusual state (test_gl_state's look 0: its program, framebuffer, flags and
    storage buffers bound at the solver's own bindings) survives every call, read back raw."""
    from test_gl_state import Scene
    gpu.make_current()
    scene = Scene(gpu.ctx)
    try:
        scene.apply(0)
        host = scene.buffers[2:4]
        host[0].bind_to_storage_buffer(sim_gpu.SIM_SSBO["STATE"])
        host[1].bind_to_storage_buffer(sim_gpu.SIM_SSBO["COUNTER"], offset=256, size=64)
        before = gl_state.capture()
        rest = groom(counts=(8,), per_count=4)
        hair = SimHair(rest, None)
        targets = posed(rest.points, (SPHERE,), moving=True)
        solver = GpuSolver(gpu, hair)
        assert gl_state.differences(before, gl_state.capture()) == []
        fmap = FollowMap(rest.points.reshape(-1, 8, 3), rest.points.reshape(-1, 8, 3) + 0.01, np.arange(4))
        step = lambda: solver.step(SimParams(substeps=2), 1 / FPS, targets(0), targets(1), 0, {})  # noqa: E731
        for action in (solver.upload, step, solver.download, lambda: solver.follow(fmap, targets(1)), solver.release):
            action()
            assert gl_state.differences(before, gl_state.capture()) == []
        assert gpu.ctx.error == "GL_NO_ERROR"
    finally:
        scene.release()


def test_release_frees_the_buffers(gpu):
    rest = groom(counts=(4,), per_count=3)
    hair = SimHair(rest, None)
    solver = GpuSolver(gpu, hair)
    fmap = FollowMap(rest.points.reshape(-1, 4, 3), rest.points.reshape(-1, 4, 3), np.arange(3))
    solver.follow(fmap, Targets(hair.rest))
    held = list(solver.buffers.values())
    assert len(held) >= 12 and all(type(b.mglo).__name__ != "InvalidObject" for b in held)
    solver.release()
    assert all(type(b.mglo).__name__ == "InvalidObject" for b in held)
    assert not solver.buffers
    solver.release()                                   # twice is fine
    with pytest.raises(SimError, match="released"):
        solver.step(SimParams(), 1 / FPS, Targets(hair.rest), Targets(hair.rest))


def test_wrong_inputs_are_sim_errors(gpu):
    rest = groom(counts=(4,), per_count=3)
    hair = SimHair(rest, None)
    solver = GpuSolver(gpu, hair)
    try:
        with pytest.raises(SimError, match="shape"):
            solver.step(SimParams(), 1 / FPS, Targets(hair.rest[:5]), Targets(hair.rest))
    finally:
        solver.release()


def test_a_context_without_compute_shaders_is_refused():
    class Tier33:
        tier = TIER_33
    hair = SimHair(groom(counts=(4,), per_count=2), None)
    with pytest.raises(SimError, match="numpy reference"):
        GpuSolver(Tier33(), hair)


@pytest.fixture(scope="module")
def head_fields():
    """The head mesh's field and a box's under the hair (the shoulders), in head space."""
    head = sdf.sdf_from_triangles(*head_mesh(24, 48), resolution=32, padding=0.02)
    box = sdf.sdf_from_triangles(*box_mesh((0.25, 0.08, 0.04), centre=(0.0, 0.0, -0.2)), resolution=24,
                                 padding=0.02)
    return head, box


@pytest.mark.parametrize("inextensible, bound", [(False, 2e-5), (True, 1.5e-5)])   # measured 4.8e-06, 3.1e-06
def test_collisions_with_mesh_fields(gpu, head_fields, inextensible, bound):
    """The hair on a turning, swaying head mesh's field and a box's (collisions.collide's
    fields: two pushes each, friction against the step as the moving mesh sees it, the roots'
    rest-pose slack), and a capsule before them: two frames from the same state."""
    rest = groom()
    targets = posed(rest.points, (CAPSULE,), moving=True, fields=head_fields)
    params = SimParams(substeps=2, inextensible=inextensible, friction=0.3)
    ref, dev, worst, _, moved = run_both(gpu, rest, params, 2, targets, slack=True, warm=2)
    check(worst, moved, bound)
    free = run_reference(rest, replace(params, collisions=False), 4, targets)
    assert np.abs(free.positions - ref.positions).max() > 0.005      # the fields did something
    assert dev.collision_slack.shape[1] == 3
