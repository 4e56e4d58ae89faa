"""Volume path: GPU strand voxelization (vertex, segment DDA), tangents, filters, mips."""
import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.strands import StrandSet
from hair_preview.addon.render.volume import VolumeError, Voxelizer, fit_grid, voxelize
from hair_preview.addon.render.volume.cpu_reference import (segment_dda_reference, segment_voxels,
                                                            vertex_reference)
from hair_preview.addon.render.volume.grid import to_grid
from hair_preview.addon.render.volume.mip import mip_cpu

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

UNIT = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


@pytest.fixture(scope="module")
def gpu(gpu):
    if not gpu.tier.compute:
        pytest.skip("GL 4.3 compute not available")
    return gpu


def segments(*pairs) -> StrandSet:
    return StrandSet.from_counts(np.asarray(pairs, np.float32).reshape(-1, 3), 2)


def vox(gpu, strands, n=32, method="segment", bounds=UNIT, **kw):
    return voxelize(strands, n, method, ctx=gpu, bounds=bounds, **kw)


# -- grid placement ------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [31, 513, 0, -64, 64.5, "x"])
def test_resolution_outside_range_is_an_error(gpu, bad):
    with pytest.raises(VolumeError):
        fit_grid((0, 0, 0), (1, 1, 1), bad)
    with pytest.raises(VolumeError):
        voxelize(scalp_groom(4, 4), bad, ctx=gpu)


def test_bad_method_and_filter(gpu):
    s = scalp_groom(4, 4)
    with pytest.raises(VolumeError):
        voxelize(s, 32, "triangle", ctx=gpu)
    with pytest.raises(VolumeError):
        voxelize(s, 32, "vertex", "gauss", ctx=gpu)


def test_grid_fits_bbox_with_padding():
    lo, hi = np.array([0.0, -1.0, 2.0]), np.array([1.0, 0.0, 2.5])
    origin, voxel = fit_grid(lo, hi, 64)
    top = origin + voxel * 64
    assert (origin < lo).all() and (top > hi).all()
    assert (lo - origin).max() < 0.05 and (top - hi).max() < 0.05
    # a flat box still gets finite voxels
    origin, voxel = fit_grid((0, 0, 0), (1, 0, 0), 32)
    assert (voxel > 0).all() and np.isfinite(voxel).all()


# -- vertex method -------------------------------------------------------------------------
def test_vertex_conservation_inside(gpu):
    s = scalp_groom(300, 12)
    g = voxelize(s, 48, "vertex", ctx=gpu)
    assert g.density.dtype == np.uint32 and g.density.shape == (48, 48, 48)
    assert int(g.density.sum()) == s.point_count
    assert np.array_equal(g.density, vertex_reference(s, 48, g.origin, g.voxel_size))


def test_vertex_conservation_with_points_outside(gpu):
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.5, 1.5, (4000, 3)).astype(np.float32)
    s = StrandSet.from_counts(pts, 4)
    g = vox(gpu, s, 32, "vertex")
    inside = np.all((pts >= 0.0) & (pts <= 1.0), axis=1)
    assert 0 < inside.sum() < len(pts)
    assert int(g.density.sum()) == int(inside.sum())
    assert np.array_equal(g.density, vertex_reference(s, 32, g.origin, g.voxel_size))


def test_vertex_points_on_faces_corners_and_max_face(gpu):
    n = 32
    pts = np.array([[0.25, 0.5, 0.75],      # on faces of voxels (8, 16, 24)
                    [0.0, 0.0, 0.0],        # min corner -> (0, 0, 0)
                    [1.0, 1.0, 1.0],        # max corner -> (31, 31, 31)
                    [1.0, 0.5, 0.0],        # on the max x face -> (31, 16, 0)
                    [1.0000001, 0.5, 0.5],  # just outside: not counted
                    [-1e-7, 0.5, 0.5]],     # just outside
                   np.float32)
    s = StrandSet.from_counts(pts, 2)
    d = vox(gpu, s, n, "vertex").density
    assert d[8, 16, 24] == 1 and d[0, 0, 0] == 1 and d[31, 31, 31] == 1 and d[31, 16, 0] == 1
    assert int(d.sum()) == 4


# -- segment method ------------------------------------------------------------------------
def test_segment_matches_dda_reference_on_a_groom(gpu):
    s = scalp_groom(150, 8, style="curly")
    g = voxelize(s, 32, "segment", ctx=gpu)
    ref = segment_dda_reference(s, 32, g.origin, g.voxel_size)
    assert np.array_equal(g.density, ref)


def test_segment_matches_reference_random_with_clipping(gpu):
    rng = np.random.default_rng(7)
    pts = rng.uniform(-0.3, 1.3, (600, 3)).astype(np.float32)
    s = StrandSet.from_counts(pts, 2)
    g = vox(gpu, s, 36, "segment")
    ref = segment_dda_reference(s, 36, g.origin, g.voxel_size)
    assert np.array_equal(g.density, ref)


def test_segment_axis_aligned(gpu):
    n = 32
    y, z = (5 + 0.5) / n, (9 + 0.5) / n
    s = segments([0.0, y, z], [1.0, y, z],            # whole row along x
                 [0.5 / n, 0.0, 3.5 / n], [0.5 / n, 1.0, 3.5 / n])  # whole column along y
    d = vox(gpu, s, n).density
    assert np.array_equal(d[:, 5, 9], np.ones(n, np.uint32))
    assert np.array_equal(d[0, :, 3], np.ones(n, np.uint32))
    assert int(d.sum()) == 2 * n


def test_segment_diagonal_through_corners(gpu):
    n = 32
    s = segments([0, 0, 0], [1, 1, 1], [1, 0, 0], [0, 1, 1])
    d = vox(gpu, s, n).density
    idx = np.arange(n)
    expected = np.zeros((n, n, n), np.uint32)
    expected[idx, idx, idx] += 1                  # ties step every axis: only the diagonal
    expected[n - 1 - idx, idx, idx] += 1
    assert np.array_equal(d, expected)
    assert np.array_equal(d, segment_dda_reference(s, n, *_unit_grid(n)))


def _unit_grid(n):
    return np.zeros(3, np.float32), np.full(3, 1.0 / n, np.float32)


def test_segment_on_voxel_faces_and_grid_boundary(gpu):
    n = 32
    s = segments([0.25, 0.25, 0.1], [0.25, 0.25, 0.9],   # along an edge between 4 voxel columns
                 [0.5, 0.1, 0.5], [0.5, 0.9, 0.5],       # in a face
                 [0.1, 0.5, 0.5], [0.5, 0.5, 0.5],       # ends exactly on a face
                 [0.5, 0.3, 0.3], [0.2, 0.3, 0.3],       # starts on a face moving -x
                 [1.0, 0.1, 0.1], [1.0, 0.9, 0.9],       # on the grid's max face
                 [0.0, 0.0, 0.0], [1.0, 0.0, 0.0],       # along the min edge
                 [1.0, 1.0, 1.0], [1.0, 1.0, 1.0])       # zero length on the max corner
    d = vox(gpu, s, n).density
    assert np.array_equal(d, segment_dda_reference(s, n, *_unit_grid(n)))
    g = to_grid(s.points, *_unit_grid(n))
    assert segment_voxels(g[4], g[5], n) == [(x, 16, 16) for x in range(3, 16)]  # not x = 16
    assert segment_voxels(g[6], g[7], n)[0] == (15, 9, 9)     # lower voxel when moving -x
    assert set(v[0] for v in segment_voxels(g[8], g[9], n)) == {31}
    assert d[31, 31, 31] >= 1


def test_segment_zero_length_and_outside(gpu):
    n = 32
    s = segments([0.3, 0.3, 0.3], [0.3, 0.3, 0.3],       # zero length inside: its voxel once
                 [2.0, 2.0, 2.0], [2.0, 2.0, 2.0],       # zero length outside: nothing
                 [1.5, 0.5, 0.5], [3.0, 0.5, 0.5],       # wholly outside
                 [-1.0, 0.55, 0.55], [0.3, 0.55, 0.55],  # enters through x = 0 -> voxels 0..9
                 [0.45, 0.45, 2.0], [0.45, 0.45, -2.0])  # crosses the whole grid -> 32 voxels
    d = vox(gpu, s, n).density
    assert d[9, 9, 9] == 1
    assert np.array_equal(d[:10, 17, 17], np.ones(10)) and d[10, 17, 17] == 0
    assert np.array_equal(d[14, 14, :], np.ones(n))
    assert int(d.sum()) == 1 + 10 + 32
    assert np.array_equal(d, segment_dda_reference(s, n, *_unit_grid(n)))


# -- filters -------------------------------------------------------------------------------
def test_filters_close_vertex_gaps(gpu):
    n = 32
    t = np.linspace(0.05, 0.95, 16, dtype=np.float32)     # ~1.9 voxels between points
    line = np.stack([t, 0.3 + 0.4 * t, 0.5 + 0.0 * t], axis=1)
    s = StrandSet.from_counts(line, len(line))
    covered = segment_dda_reference(s, n, *_unit_grid(n)) > 0
    raw = vox(gpu, s, n, "vertex", filter="none")
    assert (raw.density[covered] == 0).any()               # holes along the line
    for mode in ("max", "mean"):
        g = vox(gpu, s, n, "vertex", filter=mode)
        assert g.filter == mode
        assert (g.filtered[covered] > 0).all(), mode
    g = vox(gpu, s, n, "vertex", filter="max")
    assert g.filtered.max() == raw.density.max()
    mean = vox(gpu, s, n, "vertex", filter="mean").filtered
    assert np.isclose(mean.sum(), raw.density.sum(), rtol=1e-2) or mean.sum() < raw.density.sum()


# -- tangents ------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["vertex", "segment"])
def test_tangent_field_of_a_straight_bundle(gpu, method):
    rng = np.random.default_rng(1)
    direction = np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
    roots = rng.normal(scale=0.03, size=(200, 3))
    t = np.linspace(0.0, 0.6, 12)
    pts = roots[:, None, :] + t[None, :, None] * direction
    pts[::2] = pts[::2, ::-1]                        # half the strands run the other way
    s = StrandSet.from_counts(pts.reshape(-1, 3), 12)
    g = voxelize(s, 32, method, ctx=gpu)
    tan = g.tangent
    length = np.linalg.norm(tan, axis=-1)
    occupied = g.density > 0
    assert np.isfinite(tan).all()
    assert np.allclose(length[occupied], 1.0, atol=1e-5)
    assert (length[~occupied] == 0).all()
    assert np.abs(tan[occupied] @ direction).min() > 0.99


# -- mips, rebuilds, timings ---------------------------------------------------------------
def test_mip_chain_matches_cpu_and_ends_at_one_cell(gpu):
    s = scalp_groom(200, 8)
    vx = Voxelizer(gpu)
    g = vx.run(s, 40, "vertex")
    chain = mip_cpu(g.filtered)
    assert [lv.size for lv in g.mip_levels] == [20, 10, 5, 3, 2, 1]
    for k in range(1, len(chain) + 1):
        assert np.array_equal(vx.mip.read_level(k), chain[k - 1])
    assert chain[-1][0, 0, 0, 1] == g.filtered.max()
    vx.release()


def test_rebuild_clears_and_reuses_textures(gpu):
    vx = Voxelizer(gpu)
    a = scalp_groom(100, 8, seed=1)
    b = scalp_groom(60, 8, seed=2)
    g1 = vx.run(a, 32, "segment")
    first = g1.density.copy()
    tex = vx.accumulators
    g2 = vx.run(b, 32, "segment")
    assert vx.accumulators is tex                      # kept between frames
    assert np.array_equal(g2.density, segment_dda_reference(b, 32, g2.origin, g2.voxel_size))
    g3 = vx.run(a, 32, "segment")
    assert np.array_equal(g3.density, first)              # no leftovers from the last frame
    vx.run(a, 48, "segment")
    assert vx.accumulators is not tex                  # new size, new buffers
    vx.release()


def test_timings_and_finite_outputs(gpu):
    s = scalp_groom(100, 8)
    g = voxelize(s, 32, "vertex", ctx=gpu)
    for key in ("clear", "voxelize_vertex", "tangent_resolve", "filter_max", "mip", "total"):
        assert key in g.timings_ms and np.isfinite(g.timings_ms[key]) and g.timings_ms[key] >= 0
    for arr in (g.density, g.tangent, g.filtered):
        assert np.isfinite(arr).all()


def test_single_strand(gpu):
    s = StrandSet.from_counts(np.array([[0, 0, 0], [0.1, 0.02, 0.0], [0.2, 0.0, 0.01]], np.float32), 3)
    for method in ("vertex", "segment"):
        g = voxelize(s, 32, method, ctx=gpu)
        assert g.density.sum() >= 3
        assert np.isfinite(g.tangent).all() and np.isfinite(g.filtered).all()
    g = voxelize(s, 32, "segment", ctx=gpu)
    assert np.array_equal(g.density, segment_dda_reference(s, 32, g.origin, g.voxel_size))


# -- the occupied-voxel list, strand stride, GPU-derived tangents --------------------------
def _fields(g):
    return g.density.copy(), g.tangent.copy(), g.filtered.copy()


def _same_grid(a, b):
    assert np.array_equal(a[0], b[0])
    assert np.array_equal(a[1], b[1])
    assert np.array_equal(a[2], b[2])


@pytest.mark.parametrize("capacity", [None, 10])
def test_rebuilding_moving_hair_leaves_nothing_behind(gpu, capacity):
    """Frame after frame (the hair moves, the method and filter change) the reused grid equals
    a fresh voxelization; with a 10-voxel list every walk covers the whole grid instead."""
    hair = scalp_groom(150, 8, seed=3)
    frames = [(hair, "segment", None), (hair.transformed(_shift(0.03)), "segment", None),
              (hair, "vertex", "max"), (hair.transformed(_shift(-0.05)), "vertex", "none"),
              (hair, "segment", "mean"), (hair, "segment", None)]
    bounds = ((-0.3, -0.3, -0.2), (0.3, 0.3, 0.4))
    reused = Voxelizer(gpu, list_capacity=capacity)
    for strands, method, flt in frames:
        got = _fields(reused.run(strands, 32, method, flt, bounds=bounds))
        fresh_vx = Voxelizer(gpu)
        fresh = _fields(fresh_vx.run(strands, 32, method, flt, bounds=bounds))
        fresh_vx.release()
        _same_grid(got, fresh)
        occupied = int((got[0] > 0).sum())
        assert reused.occupied_voxels() == occupied
        if capacity:
            assert occupied > capacity                     # the list overflowed: dense walks
    reused.release()


def _shift(dz):
    m = np.eye(4)
    m[2, 3] = dz
    return m


def test_strand_stride_counts_every_kth_strand_k_times(gpu):
    hair = scalp_groom(300, 8, seed=4)
    bounds = ((-0.3, -0.3, -0.2), (0.3, 0.3, 0.4))
    for method in ("segment", "vertex"):
        full = vox(gpu, hair, 32, method, bounds=bounds)
        assert full.strand_stride == 1
        subset = hair.select(np.arange(0, hair.strand_count, 3))
        alone = _fields(vox(gpu, subset, 32, method, bounds=bounds))
        strided = vox(gpu, hair, 32, method, bounds=bounds, strand_stride=3)
        assert strided.strand_stride == 3 and strided.segment_count == subset.segment_count
        assert np.array_equal(strided.density, 3 * alone[0])
        occupied = alone[0] > 0                              # the tensor scales with the weight
        assert np.abs((strided.tangent * alone[1]).sum(-1))[occupied].min() > 0.999
    with pytest.raises(VolumeError, match="strand_stride"):
        vox(gpu, hair, 32, strand_stride=0)


def test_tangents_derived_on_the_gpu_match_the_strands_own(gpu):
    hair = scalp_groom(300, 10, style="wavy", seed=5)
    with_tangents = StrandSet.from_counts(hair.points, hair.points_per_strand,
                                          tangents=hair.computed_tangents())
    for method in ("vertex", "segment"):
        derived = vox(gpu, hair, 32, method, bounds=None)
        given = vox(gpu, with_tangents, 32, method, bounds=None)
        assert np.array_equal(derived.density, given.density)
        occupied = derived.density > 0
        agree = np.abs((derived.tangent * given.tangent).sum(-1))[occupied]
        assert agree.min() > 0.999


def test_point_end_bits_mark_roots_and_tips():
    from hair_preview.addon.render.volume.voxelize import point_end_bits
    offsets = np.array([0, 2, 5, 20, 37])
    words = point_end_bits(offsets, 37)
    bits = (words[:, None] >> (2 * np.arange(16, dtype=np.uint32))[None, :]) & 3
    flat = bits.reshape(-1)[:37]
    expected = np.zeros(37, np.uint32)
    expected[offsets[:-1]] |= 1
    expected[offsets[1:] - 1] |= 2
    assert np.array_equal(flat, expected)
    assert not bits.reshape(-1)[37:].any()


def test_unchanged_strands_reuse_the_last_grid(gpu):
    hair = scalp_groom(120, 8, seed=6)
    vx = Voxelizer(gpu)
    first = vx.run(hair, 32, "segment")
    density = first.density.copy()
    again = vx.run(hair, 32, "segment")
    assert first.rebuilt and not again.rebuilt
    assert np.array_equal(again.density, density)
    assert vx.run(hair, 32, "vertex").rebuilt                   # another method rebuilds
    assert not vx.run(hair, 32, "vertex").rebuilt
    hair.points[:40] += np.float32(0.01)                          # moved in place
    moved = vx.run(hair, 32, "vertex")
    assert moved.rebuilt
    assert np.array_equal(moved.density, vox(gpu, hair, 32, "vertex", bounds=None).density)
    hair.points[501] += np.float32(0.01)                          # one point, off the sampled rows
    assert vx.run(hair, 32, "vertex").rebuilt
    vx.release()
