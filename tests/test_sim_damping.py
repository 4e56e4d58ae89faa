"""Damping means the same at every frame rate and substep count (issue 25): a share of the
velocity per 1/60 s, so a groom is tuned once."""
from __future__ import annotations

import numpy as np
import pytest

from hair_preview.addon.sim.params import SimParams, velocity_kept
from hair_preview.addon.sim.simulation import HeadPose, SimGroup, Simulation
from hair_preview.addon.strands import StrandSet


@pytest.mark.parametrize("backend", ["numpy", "gpu"])
@pytest.mark.parametrize("fps, substeps", [(24, 1), (24, 8), (60, 2), (120, 8)])
def test_a_free_vertex_keeps_the_same_share_of_its_speed_per_second(backend, fps, substeps):
    """No gravity, no constraints: after one second at 1 m/s a vertex moves at (1 - d)^60."""
    points = np.array([[0, 0, 0], [0.1, 0, 0]], np.float32)
    params = SimParams(damping=0.05, global_stiffness=0.0, local_stiffness=0.0, length_iterations=0,
                       inextensible=False, gravity=0.0, collisions=False, substeps=substeps, max_speed=1e3,
                       max_substep=1.0)                            # the substeps as asked
    sim = Simulation([SimGroup("s", StrandSet.from_counts(points, 2), params)], fps, lambda f: HeadPose(np.eye(4)),
                     backend=backend, measure=False)
    hair = sim.groups[0].hair
    hair.previous[1] -= np.float32([0.0, 1.0, 0.0]) / (fps * substeps)
    if sim.groups[0].solver is not None:
        sim.groups[0].solver.upload()
    for _ in range(fps):
        sim.step()
    speed = float(np.linalg.norm(hair.positions[1] - hair.previous[1])) * fps * substeps
    assert speed == pytest.approx(0.95 ** 60, rel=0.01)


def test_the_share_kept_is_tressfx_s_at_60_fps_and_bounded():
    assert velocity_kept(0.1, 1.0 / 60.0) == pytest.approx(0.9)
    assert velocity_kept(0.1, 1.0 / 120.0) ** 2 == pytest.approx(0.9)
    assert velocity_kept(1.0, 0.01) == 0.0 and velocity_kept(0.0, 0.5) == 1.0
    assert velocity_kept(-3.0, 0.1) == 1.0 and velocity_kept(7.0, 0.1) == 0.0
