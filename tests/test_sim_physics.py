"""What the solver's settings mean at every frame rate and step (numpy reference): energy kept
without damping (SHAKE lengths), stiffness by compliance (XPBD); damping per second is
tests/test_sim_damping.py's."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.sim.constraints import global_pass, scaled_compliance
from hair_preview.addon.sim.params import PROFILES, SimParams
from hair_preview.addon.sim.simulation import HeadPose, SimGroup, Simulation
from hair_preview.addon.strands import StrandSet

G = 9.82
FREE = dict(damping=0.0, global_stiffness=0.0, local_stiffness=0.0, collisions=False, vsp_coefficient=0.0)


def run(strands, params, fps, seconds):
    sim = Simulation([SimGroup("s", strands, params)], fps, lambda f: HeadPose(np.eye(4)), backend="numpy",
                     measure=False)
    frames = [sim.group_points()[0].copy()]
    for _ in range(int(round(seconds * fps))):
        sim.step()
        frames.append(sim.group_points()[0].copy())
    return np.array(frames, np.float64)


def exact_period(theta0: float, length: float) -> float:
    """4 sqrt(L/g) K(sin(theta0/2)), K by the arithmetic-geometric mean."""
    a, b = 1.0, math.cos(theta0 / 2.0)
    for _ in range(30):
        a, b = (a + b) / 2.0, math.sqrt(a * b)
    return 2.0 * math.pi * math.sqrt(length / G) / a


@pytest.mark.parametrize("degrees", [10.0, 90.0])
def test_a_rigid_pendulum_keeps_its_amplitude_and_period(degrees):
    theta = math.radians(degrees)
    tip = 0.5 * np.array([math.sin(theta), 0.0, -math.cos(theta)])
    frames = run(StrandSet.from_counts(np.array([[0, 0, 0], tip], np.float32), 2), SimParams(**FREE), 60, 6.0)
    angle = np.degrees(np.arctan2(frames[:, 1, 0], -frames[:, 1, 2]))
    peaks = [angle[i] for i in range(1, len(angle) - 1) if angle[i - 1] < angle[i] >= angle[i + 1] and angle[i] > 0]
    assert len(peaks) >= 3 and all(abs(p / degrees - 1.0) < 0.02 for p in peaks)      # within 2 % a swing
    x = frames[:, 1, 0]
    crossings = [i + x[i] / (x[i] - x[i + 1]) for i in range(len(x) - 1) if x[i] > 0 >= x[i + 1]]
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1) / 60.0
    assert abs(period / exact_period(theta, 0.5) - 1.0) < 0.005


def chain_energy(rate: int, seconds: float = 2.0) -> np.ndarray:
    """Total energy of an 8-segment chain released horizontal, sampled at every substep (the
    dynamics run at ``rate`` steps a second, one substep each: the head is still)."""
    points = (np.linspace(0.0, 1.0, 9)[:, None] * np.array([0.5, 0.0, 0.0])).astype(np.float32)
    x = run(StrandSet.from_counts(points, 9), SimParams(substeps=1, max_substep=1.0, **FREE), rate, seconds)
    v = (x[2:] - x[:-2]) * rate / 2.0
    return 0.5 * (v[:, 1:] ** 2).sum(axis=(1, 2)) + G * x[1:-1, 1:, 2].sum(axis=1)


def test_a_chain_released_horizontal_keeps_its_energy_at_the_default_substeps():
    """Within 5 % of the energy it falls through (-2.25 m g for unit masses) over 2 s at 1/240 s
    substeps (max_substep: 60 fps gets 4), 2.8 % measured. At 1/120 s it is kept within 0.5 %
    but for one drop of 10.4 % at 1.05 s, when its tip whips 4.6 cm in a substep along a 6.25 cm
    segment and SHAKE has no solution, so the projection takes that substep's lengths."""
    assert SimParams().clamped(1.0 / 60.0)[0].substeps == 4
    scale = 2.25 * G
    e = chain_energy(240)
    assert np.abs(e - e[0]).max() < 0.05 * scale
    e2 = chain_energy(120)
    assert np.abs(e2 - e2[0]).max() < 0.2 * scale


def sag(fps: int, params: SimParams, seconds: float = 5.0) -> float:
    groom = scalp_groom(50, 12, "straight", seed=2)
    x = run(groom, params, fps, seconds)
    return float(np.linalg.norm(x[-1] - groom.points, axis=1).mean())


STIFF = replace(PROFILES["stiff"], damping=0.3)


def test_a_stiff_groom_sags_alike_at_3_and_20_iterations():
    few = sag(24, replace(STIFF, local_iterations=3, length_iterations=3), 3.0)
    many = sag(24, replace(STIFF, local_iterations=20, length_iterations=20), 3.0)
    assert abs(few / many - 1.0) < 0.05                              # 0.4 % measured


def test_a_stiff_groom_sags_alike_at_24_and_240_fps():
    """max_substep (1/240 s) gives the 24 fps frame 10 substeps: 4.0 % measured; at 5 (1/120 s) the
    iterations leave 6.5 % (constraints.py)."""
    assert abs(sag(24, STIFF, 3.0) / sag(240, STIFF, 3.0) - 1.0) < 0.05


def test_a_tfxsim_stiffness_is_tressfx_s_pull_at_60_fps():
    """At the assets' 60 fps, one pass of the XPBD pull from zero removes the share s of the
    violation, TressFX's global shape matching: alpha = (1/60)^2 (1/s - 1)."""
    p = np.zeros((1, 3, 3), np.float32)
    target = np.ones((1, 3, 3), np.float32)
    for s in (0.05, 0.5, 0.9, 1.0):
        moved = p.copy()
        global_pass(moved, target, np.array([False, True, True]), scaled_compliance(s, 1.0 / 60.0),
                    np.zeros_like(p))
        assert np.allclose(moved[0, 1:], s, rtol=1e-5) and (moved[0, 0] == 0).all()
