"""Volume path: the numpy voxelization of the GL 3.3 tier against the GPU and the exact DDA."""
import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.strands import StrandSet
from hair_preview.addon.render.volume import VolumeError, voxelize
from hair_preview.addon.render.volume.cpu_reference import segment_dda_reference
from hair_preview.addon.render.volume.cpu_voxelize import filter_cpu, voxelize_cpu

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


@pytest.fixture(scope="module")
def gpu(gpu):
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    return gpu


def test_cpu_vertex_equals_gpu(gpu):
    s = scalp_groom(400, 10, style="wavy")
    for mode in ("none", "mean", "max"):
        c = voxelize_cpu(s, 40, "vertex", filter=mode)
        g = voxelize(s, 40, "vertex", mode, ctx=gpu)
        assert np.array_equal(c.density, g.density)
        assert int(c.density.sum()) == s.point_count
        assert np.allclose(c.filtered, g.filtered, rtol=2e-3, atol=1e-3)
    occupied = c.density > 0
    agree = np.abs((c.tangent * g.tangent).sum(-1))[occupied]
    assert np.mean(agree > 0.99) > 0.99


def test_cpu_vertex_clips_points_outside():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1.0, 2.0, (3000, 3)).astype(np.float32)
    s = StrandSet.from_counts(pts, 3)
    c = voxelize_cpu(s, 32, "vertex", bounds=((0, 0, 0), (1, 1, 1)))
    assert int(c.density.sum()) == int(np.all((pts >= 0) & (pts <= 1), axis=1).sum())


def test_cpu_segment_is_close_to_the_exact_dda():
    s = scalp_groom(120, 8, style="curly")
    c = voxelize_cpu(s, 32, "segment")
    ref = segment_dda_reference(s, 32, c.origin, c.voxel_size)
    # sampled segments only ever find voxels the segment touches; they may miss corner clips
    assert (c.density <= ref).mean() > 0.999
    assert c.density.sum() >= 0.9 * ref.sum()          # ~94% here: corner clips are missed
    assert ((c.density > 0) == (ref > 0)).mean() > 0.995


def test_cpu_tangents_unit_or_zero_and_aligned():
    direction = np.array([0.0, 0.6, 0.8])
    roots = np.random.default_rng(0).normal(scale=0.02, size=(50, 3))
    pts = roots[:, None] + np.linspace(0, 0.5, 10)[None, :, None] * direction
    s = StrandSet.from_counts(pts.reshape(-1, 3), 10)
    for method in ("vertex", "segment"):
        c = voxelize_cpu(s, 32, method)
        length = np.linalg.norm(c.tangent, axis=-1)
        occ = c.density > 0
        assert np.allclose(length[occ], 1.0, atol=1e-5) and (length[~occ] == 0).all()
        assert np.abs(c.tangent[occ] @ direction).min() > 0.999
        assert np.isfinite(c.filtered).all()


def test_cpu_filter_and_errors():
    d = np.zeros((32, 32, 32), np.uint32)
    d[5, 5, 5] = 27
    assert filter_cpu(d, "max")[4:7, 4:7, 4:7].min() == 27
    assert np.isclose(filter_cpu(d, "mean")[4:7, 4:7, 4:7], 1.0).all()
    with pytest.raises(VolumeError):
        voxelize_cpu(scalp_groom(4, 4), 16)


def test_cpu_strand_stride_matches_the_gpu(gpu):
    s = scalp_groom(300, 8, seed=7)
    for method in ("vertex", "segment"):
        c = voxelize_cpu(s, 32, method, strand_stride=3)
        alone = voxelize_cpu(s.select(np.arange(0, s.strand_count, 3)), 32, method, bounds=c.bounds)
        assert c.strand_stride == 3
        assert np.array_equal(c.density, 3 * alone.density)
        assert np.allclose(c.filtered, 3 * alone.filtered)
    g = voxelize(s, 32, "vertex", ctx=gpu, strand_stride=3)
    assert np.array_equal(voxelize_cpu(s, 32, "vertex", strand_stride=3).density, g.density)
    with pytest.raises(VolumeError, match="strand_stride"):
        voxelize_cpu(s, 32, strand_stride=0)
