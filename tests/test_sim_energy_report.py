"""The energies a simulation reports (issue 25, item 3): ``kinetic_energy`` is the frames' own
motion (finite differences of consecutive frames' points), not the velocity the solver carries
on (``solver_kinetic_energy``, the DFTL correction in it), so a chain hanging at rest reports 0
on both backends; ``potential_energy`` gives the scale; a restored frame reports what it did."""
import numpy as np
import pytest

from hair_preview.addon.sim import simulation
from hair_preview.addon.sim.params import SimParams
from hair_preview.addon.sim.simulation import HeadPose, SimGroup, Simulation
from hair_preview.addon.strands import StrandSet

SEGMENTS, LENGTH = 8, 0.4


def chain(direction) -> StrandSet:
    """One strand of SEGMENTS segments, LENGTH metres from the origin along ``direction``."""
    s = np.linspace(0.0, LENGTH, SEGMENTS + 1)[:, None]
    return StrandSet.from_counts((s * np.asarray(direction, np.float64)).astype(np.float32), SEGMENTS + 1)


def run(strands, frames, fps=24.0, backend="numpy", gpu=None, params=SimParams()) -> tuple:
    """(the simulation after ``frames`` steps, each frame's guide points from group_points)."""
    sim = Simulation([SimGroup("chain", strands, params)], fps, lambda f: HeadPose(np.eye(4)),
                     backend=backend, gpu=gpu)
    points = [sim.group_points()[0]]
    for _ in range(frames):
        sim.step()
        points.append(sim.group_points()[0])
    return sim, points


@pytest.fixture(scope="module")
def compute(gpu):
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    return gpu


@pytest.fixture(params=["numpy", "gpu"])
def backend(request):
    """(backend, its GPU context or None): the GPU case skips only without compute shaders."""
    if request.param == "numpy":
        return "numpy", None
    return "gpu", request.getfixturevalue("compute")


def test_a_chain_hanging_at_rest_reports_no_kinetic_energy(backend):
    sim, _ = run(chain((0.0, 0.0, -1.0)), 60, backend=backend[0], gpu=backend[1])
    try:
        scale = (SEGMENTS + 1) * SimParams().gravity * LENGTH          # m g L of the chain, unit masses
        last = sim.stats[-1]
        assert sim.backend == backend[0] and last.frame == 60
        assert last.kinetic_energy < 1e-6 * scale
        assert abs(last.potential_energy) < 1e-6 * scale              # it hangs in its rest pose
        assert sim.stats[0].kinetic_energy == 0.0
    finally:
        sim.release()


@pytest.mark.parametrize("fps", [24.0, 2.0])
def test_kinetic_energy_is_the_finite_difference_of_the_frames(backend, fps):
    """A chain released horizontally: the kinetic energy is 1/2 sum |dx * fps|^2 of consecutive
    frames' points exactly, and the potential energy g * sum(height) below the rest pose."""
    sim, points = run(chain((1.0, 0.0, 0.0)), 12, fps=fps, backend=backend[0], gpu=backend[1])
    try:
        g = SimParams().gravity
        for f in range(1, 13):
            v = (points[f].astype(np.float64) - points[f - 1].astype(np.float64)) * fps
            assert sim.stats[f].kinetic_energy == 0.5 * float(np.einsum("ij,ij->", v, v))
            assert sim.stats[f].potential_energy == pytest.approx(g * float(points[f][:, 2].astype(np.float64).sum()),
                                                                  rel=1e-12, abs=1e-12)
        assert sim.stats[0].kinetic_energy == 0.0 and sim.stats[0].potential_energy == 0.0
        assert min(s.potential_energy for s in sim.stats) < -0.1 * g * LENGTH    # it fell
        assert max(s.kinetic_energy for s in sim.stats) > 0.0
    finally:
        sim.release()


def energies(stats) -> tuple:
    return stats.frame, stats.kinetic_energy, stats.solver_kinetic_energy, stats.potential_energy


def test_a_restored_frame_reports_the_energy_it_did_when_stepped():
    sim, _ = run(chain((1.0, 0.0, 0.0)), 30)
    stepped = [energies(s) for s in sim.stats]
    sim.goto(10)                                   # back: the cached state, its stats
    assert [energies(s) for s in sim.stats] == stepped[:11]
    sim.goto(30)                                   # forward to a frame still cached: its own stats
    assert [energies(s) for s in sim.stats] == stepped
    sim.goto(12)
    sim.step()                                     # stepped again from a restored frame
    assert energies(sim.stats[-1]) == stepped[13]


def test_frames_replayed_from_a_thinned_cache_report_the_same_energy(monkeypatch):
    monkeypatch.setattr(simulation, "CACHE_BYTES", 1)      # every step doubles the spacing of kept frames
    sim, _ = run(chain((1.0, 0.0, 0.0)), 20)
    stepped = [energies(s) for s in sim.stats]
    missing = next(f for f in range(20, 0, -1) if f not in sim._cache)
    sim.goto(0)
    sim.goto(missing)                              # replayed from the nearest kept frame before it
    assert [energies(s) for s in sim.stats] == stepped[:missing + 1]
