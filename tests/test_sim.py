"""Strand dynamics, the numpy reference (addon/sim): the rest pose holds, the constraints do
what they say, follow hairs ride their guides, the cache replays, and the stiff and extreme
settings of issue 14 stay finite and bounded (the GPU kernels' agreement: test_sim_gpu.py)."""
import json
import os
import math
from dataclasses import replace

import numpy as np
import pytest

from hair_preview.addon.sim.frames import transported
from hair_preview.addon.sim.hair import SimHair
from hair_preview.addon.sim.motion import parse_motion
from hair_preview.addon.sim.params import (MAX_ITERATIONS, PROFILES, Collider, SimError, SimParams, blend,
                                           from_tfxsim)
from hair_preview.addon.sim.simulation import HeadPose, SimGroup, Simulation, group_from_interleaved
from hair_preview.addon.strands import StrandSet
from hair_preview.addon.formats import tressfx
from helpers import one_error_line, run_cli


STILL = HeadPose(np.eye(4))


def comb(strands=12, points=16, length=0.3, curl=0.0, seed=0) -> StrandSet:
    """Strands growing sideways (+x) from roots on a small patch, optionally curled about x."""
    rng = np.random.default_rng(seed)
    roots = np.zeros((strands, 3), np.float32)
    roots[:, 1:] = rng.uniform(-0.05, 0.05, (strands, 2))
    s = np.linspace(0.0, 1.0, points, dtype=np.float32)
    path = np.stack([s * length, curl * 0.02 * np.sin(s * curl * 6.0), curl * 0.02 * (1 - np.cos(s * curl * 6.0))], -1)
    return StrandSet.from_counts((roots[:, None] + path[None]).reshape(-1, 3).astype(np.float32), points)


BACKENDS = ("numpy", "gpu")       # the stability cases run on both (the GPU: llvmpipe compute shaders)


STAGE_SUBSTEP = 1.0 / 48.0     # these tests are about the stages: 2 substeps a 24 fps frame, as they were
                               # written for (the default max_substep's meaning: test_sim_physics.py)


def simulate(strands, params=SimParams(), frames=24, fps=24.0, motion=None, colliders=(), follow=0,
             follow_rest=None, backend="numpy", max_substep=STAGE_SUBSTEP):
    if max_substep is not None and params.max_substep == SimParams.max_substep:
        params = replace(params, max_substep=max_substep)
    group = SimGroup("g", strands, params, follow, follow_rest)
    pose = (lambda f: HeadPose(motion.matrix(f / fps))) if motion else (lambda f: STILL)
    sim = Simulation([group], fps, pose, colliders, backend=backend)
    for _ in range(frames):
        sim.step()
    return sim


def simulate_on(backend, *args, **kwargs):
    return simulate(*args, backend=backend, **kwargs)


def bounded(sim, params=SimParams()) -> bool:
    """No NaN and the energy of the velocity the solver carries under the speed limit's bound
    (every vertex at most max_speed): 1/2 N v_max^2. (The frames' kinetic energy may pass it
    where the head itself moves the roots faster: a teleport.)"""
    n = sum(g.hair.positions.shape[0] for g in sim.groups)
    limit = 0.5 * n * (params.max_speed * params.units_per_metre) ** 2
    return all(s.nan_count == 0 and math.isfinite(s.solver_kinetic_energy) and s.solver_kinetic_energy <= limit
               for s in sim.stats)


def test_the_rest_pose_is_a_fixed_point_without_forces():
    strands = comb(curl=2.0)
    sim = simulate(strands, SimParams(gravity=0.0), frames=48)
    assert np.abs(sim.groups[0].hair.positions - strands.points).max() < 1e-5
    assert sim.stats[-1].shape_residual < 1e-5 and sim.stats[-1].max_length_error < 1e-5


def test_two_runs_are_bit_equal():
    motion = parse_motion("shake", (0, 0, 1), (0, 0, 0))
    a = simulate(comb(), SimParams(wind_strength=5.0, wind_turbulence=0.5), motion=motion)
    b = simulate(comb(), SimParams(wind_strength=5.0, wind_turbulence=0.5), motion=motion)
    assert np.array_equal(a.groups[0].hair.positions, b.groups[0].hair.positions)


def test_gravity_bends_the_strands_down_and_keeps_their_length():
    strands = comb()
    sim = simulate(strands, SimParams(global_stiffness=0.0, local_stiffness=0.0), frames=48)
    p = sim.groups[0].hair.positions.reshape(12, 16, 3)
    assert (p[:, -1, 2] < strands.points.reshape(12, 16, 3)[:, -1, 2] - 0.1).all()    # the tips fell
    assert sim.stats[-1].max_length_error < 1e-4                                      # FTL: inextensible
    assert np.array_equal(p[:, 0], strands.points.reshape(12, 16, 3)[:, 0])           # roots pinned


def test_stiffer_shape_constraints_hold_the_groom_up():
    sag = {}
    for stiffness in (0.0, 0.3, 1.0):
        sim = simulate(comb(), SimParams(global_stiffness=stiffness, global_range=1.0, local_stiffness=stiffness),
                       frames=48)
        sag[stiffness] = float((comb().points[:, 2] - sim.groups[0].hair.positions[:, 2]).mean())
    assert sag[0.0] > sag[0.3] > sag[1.0] >= 0.0
    assert sag[1.0] < 0.01 * sag[0.0]


def test_length_error_falls_as_iterations_rise():
    errors = []
    for iterations in (1, 3, 10, 50):
        sim = simulate(comb(), SimParams(inextensible=False, global_stiffness=0.0, local_stiffness=0.0,
                                         length_iterations=iterations), frames=24)
        errors.append(sim.stats[-1].mean_length_error)
    assert errors == sorted(errors, reverse=True) and errors[-1] < 0.1 * errors[0]


def test_local_shape_keeps_a_curl_through_a_head_turn():
    curl = comb(curl=3.0)
    motion = parse_motion("turn:90:0.5", (0, 0, 1), (0, 0, 0))
    kept = simulate(curl, SimParams(gravity=0.0, global_stiffness=0.0, local_stiffness=1.0), frames=36, motion=motion)
    loose = simulate(curl, SimParams(gravity=0.0, global_stiffness=0.0, local_stiffness=0.05), frames=36,
                     motion=motion)
    assert kept.stats[-1].shape_residual < 0.05 < loose.stats[-1].shape_residual


@pytest.mark.parametrize("name,value", [("global_stiffness", 0.0), ("global_stiffness", 1.0),
                                        ("local_stiffness", 0.0), ("local_stiffness", 1.0),
                                        ("length_stiffness", 0.0), ("length_stiffness", 1.0),
                                        ("damping", 0.0), ("damping", 1.0)])
@pytest.mark.parametrize("backend", BACKENDS)
def test_extreme_stiffness_and_damping_stay_bounded(name, value, backend):
    params = replace(SimParams(wind_strength=20.0, wind_turbulence=1.0, inextensible=name != "length_stiffness"),
                     **{name: value, "global_range": 1.0})
    motion = parse_motion("shake:60:0.4", (0, 0, 1), (0, 0, 0))
    sim = simulate_on(backend, comb(), params, frames=48, motion=motion)
    assert bounded(sim, params)
    if name == "damping" and value == 1.0:
        assert sim.stats[-1].kinetic_energy < sim.stats[24].kinetic_energy * 10 + 1e-3


@pytest.mark.parametrize("iterations", [1, 2, 5, 20, 50])
@pytest.mark.parametrize("backend", BACKENDS)
def test_iterations_from_1_to_50(iterations, backend):
    params = SimParams(local_iterations=iterations, length_iterations=iterations)
    sim = simulate_on(backend, comb(), params, frames=12, motion=parse_motion("jump", (0, 0, 1), (0, 0, 0)))
    assert bounded(sim, params)


@pytest.mark.parametrize("fps,substeps", [(240, 1), (60, 1), (24, 1), (24, 4), (10, 1), (10, 8), (2, 1)])
def test_time_steps_from_1_240_to_1_10_second(fps, substeps):
    params = SimParams(substeps=substeps)
    group = SimGroup("g", comb(), params)
    motion = parse_motion("shake", (0, 0, 1), (0, 0, 0))
    sim = Simulation([group], fps, lambda f: HeadPose(motion.matrix(f / fps)), backend="numpy")
    for _ in range(int(fps)):
        sim.step()
    assert bounded(sim, params) and not sim.notes
    assert sim.stats[-1].max_length_error < 1e-4


@pytest.mark.parametrize("points", [2, 3, 64])
@pytest.mark.parametrize("backend", BACKENDS)
def test_two_and_sixty_four_vertex_strands(points, backend):
    sim = simulate_on(backend, comb(points=points), frames=24, motion=parse_motion("shake", (0, 0, 1), (0, 0, 0)))
    assert bounded(sim) and sim.stats[-1].max_length_error < 1e-3


def test_more_than_64_vertices_is_refused_with_the_strand():
    with pytest.raises(SimError, match="strand 0 has 65 points"):
        SimHair(comb(strands=2, points=65))


@pytest.mark.parametrize("backend", BACKENDS)
def test_zero_length_rest_segments_stay_finite(backend):
    strands = comb(strands=4, points=8)
    pts = strands.points.reshape(4, 8, 3).copy()
    pts[:, 3] = pts[:, 2]                     # one zero-length segment in the middle of each
    pts[1, 1:] = pts[1, 0]                    # a strand that is all one point
    sim = simulate_on(backend, StrandSet.from_counts(pts.reshape(-1, 3), 8), frames=24,
                   motion=parse_motion("shake", (0, 0, 1), (0, 0, 0)))
    assert bounded(sim) and np.isfinite(sim.groups[0].hair.positions).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_hair_that_starts_inside_a_sphere_is_not_torn_out(backend):
    strands = comb()
    ball = [Collider((0.1, 0.0, 0.0), 0.08)]            # swallows the first third of every strand
    sim = simulate_on(backend, strands, SimParams(gravity=0.0), frames=24, colliders=ball)
    assert np.abs(sim.groups[0].hair.positions - strands.points).max() < 1e-5
    shaken = simulate_on(backend, strands, frames=24, colliders=ball, motion=parse_motion("shake", (0, 0, 1), (0, 0, 0)))
    assert bounded(shaken)


def distance_to(c: Collider, points: np.ndarray) -> np.ndarray:
    a, b = np.array(c.a), np.array(c.b if c.b else c.a)
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0, 1) if ab @ ab > 0 else np.zeros(len(points))
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_colliders_push_strands_out(backend):
    strands = comb()
    free = simulate_on(backend, strands, frames=48).groups[0].hair.positions.reshape(12, 16, 3)
    x, _, z = free[:, 8].mean(axis=0)                                   # where the free strands hang
    free = free[:, 1:].reshape(-1, 3)
    for c in (Collider((x, 0.0, z), 0.03), Collider((x, -0.2, z), 0.02, (x, 0.2, z))):
        assert (distance_to(c, free) < c.radius - 0.01).any()          # without it the hair goes through
        sim = simulate_on(backend, strands, frames=48, colliders=[c], max_substep=None)    # the default substeps
        p = sim.groups[0].hair.positions.reshape(12, 16, 3)[:, 1:].reshape(-1, 3)
        assert distance_to(c, p).min() > c.radius - 1e-4               # with it none does
        assert bounded(sim) and sim.stats[-1].max_length_error < 5e-3  # on the surface, at their rest lengths
        #                                                           but what the last push stretched (2e-3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_teleporting_head_carries_the_hair_and_adds_no_energy(backend):
    strands = comb()
    motion = parse_motion("teleport:5:0.5", (0, 0, 1), (0, 0, 0))      # 5 m sideways at t = 0.5 s
    sim = simulate_on(backend, strands, frames=24, motion=motion)
    assert bounded(sim)
    jump = sim.stats[13]                                              # the frame after the jump
    settled = sim.stats[11]
    assert jump.max_length_error < 1e-3
    p = sim.groups[0].hair.positions.reshape(12, 16, 3)
    assert np.abs(p[:, 0] - (strands.points.reshape(12, 16, 3)[:, 0] + motion.matrix(1.0)[:3, 3])).max() < 1e-5
    assert np.linalg.norm(p - p[:, :1], axis=2).max() <= 0.3 + 1e-4     # still hanging from the moved roots
    assert jump.kinetic_energy < 2.0 * settled.kinetic_energy          # shock propagation: no velocity added
    assert sim.stats[-1].kinetic_energy < 2.0 * settled.kinetic_energy # and nothing flies on after it


@pytest.mark.parametrize("backend", BACKENDS)
def test_hurricane_wind_is_slowed_to_the_speed_limit(backend):
    params = SimParams(wind_strength=5000.0, wind_turbulence=1.0)
    sim = simulate_on(backend, comb(), params, frames=24)
    assert bounded(sim, params)
    assert sum(s.slowed_vertices for s in sim.stats) > 0


def test_settings_out_of_range_are_clamped_and_said():
    params, notes = SimParams(local_stiffness=2.0, damping=-1.0, length_iterations=500).clamped(1 / 24)
    assert (params.local_stiffness, params.damping, params.length_iterations) == (1.0, 0.0, MAX_ITERATIONS)
    assert len(notes) == 3 and any("local_stiffness 2 clamped to 1" in n for n in notes)
    with pytest.raises(SimError, match="time step"):
        SimParams().clamped(0.0)
    with pytest.raises(SimError, match="gravity"):
        SimParams(gravity=float("nan")).clamped(1 / 24)


def test_follow_hairs_keep_their_offsets_in_the_guides_frames():
    guides = comb(strands=6, curl=1.0)
    sets = tressfx.generate_follow_hairs(guides, 3, 0.01, 1.0, seed=2)
    group = group_from_interleaved("g", sets, 3, SimParams())
    motion = parse_motion("shake:45:0.5", (0, 0, 1), (0, 0, 0))
    sim = Simulation([group], 24.0, lambda f: HeadPose(motion.matrix(f / 24.0)), backend="numpy")
    rest = sim.group_points()[0].reshape(6, 4, 16, 3)
    assert np.abs(rest - sets.points.reshape(6, 4, 16, 3)).max() < 1e-5        # at rest: as generated
    for _ in range(12):
        sim.step()
    now = sim.group_points()[0].reshape(6, 4, 16, 3)
    assert now.shape[0] * now.shape[1] == sets.strand_count
    gap_rest = np.linalg.norm(rest[:, 1:] - rest[:, :1], axis=3)
    gap_now = np.linalg.norm(now[:, 1:] - now[:, :1], axis=3)
    assert np.abs(gap_now - gap_rest).max() < 1e-5                            # rigid in the guide's frame
    assert np.abs(now[:, 0] - sim.groups[0].hair.positions.reshape(6, 16, 3)).max() == 0.0


def test_playback_without_measuring_steps_the_same_state():
    motion = parse_motion("shake", (0, 0, 1), (0, 0, 0))
    runs = [Simulation([SimGroup("g", comb(), SimParams())], 24.0, lambda f: HeadPose(motion.matrix(f / 24.0)),
                       backend="numpy", measure=measure) for measure in (True, False)]
    for sim in runs:
        sim.goto(8)
    assert np.array_equal(runs[0].groups[0].hair.positions, runs[1].groups[0].hair.positions)
    assert runs[0].stats[-1].shape_residual > 0.0 and runs[1].stats[-1].shape_residual == 0.0
    assert runs[1].stats[-1].nan_count == 0


def test_scrubbing_back_replays_to_the_same_state():
    motion = parse_motion("shake", (0, 0, 1), (0, 0, 0))
    group = SimGroup("g", comb(), SimParams(wind_strength=3.0, wind_turbulence=1.0))
    sim = Simulation([group], 24.0, lambda f: HeadPose(motion.matrix(f / 24.0)), backend="numpy")
    sim.goto(10)
    at10 = sim.groups[0].hair.positions.copy()
    sim.goto(4)
    sim.goto(7)
    sim.goto(10)
    assert np.array_equal(sim.groups[0].hair.positions, at10)
    sim.goto(-5)
    assert sim.frame == 0 and np.array_equal(sim.groups[0].hair.positions, comb().points)


def test_profiles_blend_and_tfxsim_maps_onto_them(tmp_path):
    half = blend({"dry": 1.0, "stiff": 1.0})
    assert half.local_stiffness == pytest.approx((PROFILES["dry"].local_stiffness
                                                  + PROFILES["stiff"].local_stiffness) / 2)
    assert half.local_iterations == math.ceil((PROFILES["dry"].local_iterations
                                               + PROFILES["stiff"].local_iterations) / 2)
    assert blend({"wet": 1.0}) == PROFILES["wet"]
    with pytest.raises(SimError):
        blend({"dry": 0.0})
    sim_file = tmp_path / "x.tfxsim"
    sim_file.write_text("damping 0.25\nstiffnessForLocalShapeMatching 0.7\nlengthConstraintIterations 5\n")
    params = from_tfxsim(tressfx.read_tfxsim(str(sim_file)), SimParams(), {"localShapeMatchingIterations": "9"})
    assert (params.damping, params.local_stiffness, params.length_iterations, params.local_iterations) == \
        (0.25, 0.7, 5, 9)


def test_frames_stay_rotations_through_a_fold():
    frame = np.eye(3, dtype=np.float32)[None].repeat(1000, 0)
    rng = np.random.default_rng(3)
    for _ in range(200):                       # directions that fold nearly back on themselves
        d = -frame[:, :, 0] + rng.normal(0, 1e-3, (1000, 3)).astype(np.float32)
        frame = transported(frame, d)
    gram = np.einsum("sji,sjk->sik", frame, frame)
    assert np.abs(gram - np.eye(3)).max() < 1e-5 and (np.linalg.det(frame) > 0.999).all()


def test_motion_specs():
    m = parse_motion("shake:20:2", (0, 1, 0), (0, 0, 0))
    assert (m.amplitude, m.period) == (20.0, 2.0)
    assert np.allclose(m.matrix(0.0), np.eye(4))
    for bad in ("spin", "shake:x", "jump:1:0", "turn:1:2:3"):
        with pytest.raises(SimError, match="motion"):
            parse_motion(bad, (0, 1, 0), (0, 0, 0))


def test_simulate_cli_writes_the_cache_and_the_report(tmp_path):
    from hair_preview.addon.jobs.sim_job import read_cache
    source = tmp_path / "g.hair"
    from hair_preview.addon.formats import hair_format
    hair_format.write(str(source), comb(strands=20))
    out, rep = tmp_path / "sim.npz", tmp_path / "sim.json"
    res = run_cli("simulate", source, "--frames", 6, "--motion", "shake:40:0.5", "--backend", "numpy",
                  "--out", out, "--report", rep)
    assert res.returncode == 0, res.stderr
    cache = read_cache(str(out))
    assert cache["points"].shape == (7, 20 * 16, 3) and float(cache["fps"]) == 24.0
    assert np.array_equal(cache["points"][0], comb(strands=20).points)
    report = json.loads(rep.read_text())
    keys = {"frame", "max_length_error", "mean_length_error", "max_root_drift", "shape_residual",
            "kinetic_energy", "nan_count", "gpu_ms", "wall_ms"}
    assert [f["frame"] for f in report["frames"]] == list(range(7)) and all(keys <= set(f) for f in report["frames"])
    assert report["settings"] and all(f["nan_count"] == 0 for f in report["frames"])
    one_error_line(run_cli("simulate", source, "--frames", 3, "--motion", "spin", "--out", out), "--motion")
    one_error_line(run_cli("simulate", source, "--frames", 0, "--out", out), "--frames")
    one_error_line(run_cli("simulate", source, "--frames", 3, "--out", source), str(source))
    one_error_line(run_cli("simulate", source, "--frames", 3, "--follow", 2, "--out", out), "--follow")
    assert np.array_equal(read_cache(str(out))["points"], cache["points"])          # refused runs left it


def test_simulate_refuses_a_cache_too_large_before_stepping(tmp_path, tressfx_dir):
    res = run_cli("simulate", os.path.join(tressfx_dir, "testhair1", "TestHair1.tfxproj"), "--frames", 2000,
                  "--out", tmp_path / "big.npz", timeout=60)
    one_error_line(res, "GiB")
    assert not (tmp_path / "big.npz").exists()
