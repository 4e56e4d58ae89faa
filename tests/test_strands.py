import numpy as np
import pytest

from hair_preview.addon.strands import HairError, StrandSet, concatenate
from helpers import random_strands

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


def test_counts_and_derived(strands):
    assert strands.offsets[0] == 0 and strands.offsets[-1] == strands.point_count
    assert strands.segment_count == int(strands.segments_per_strand.sum())
    idx = strands.segment_indices()
    assert len(idx) == strands.segment_count
    assert (np.searchsorted(strands.offsets, idx[:, 0], "right")
            == np.searchsorted(strands.offsets, idx[:, 1], "right")).all(), "a segment crosses strands"


@pytest.mark.parametrize("mutate, message", [
    (lambda s: s.points.__setitem__((7, 1), np.nan), "position of point 7 (strand"),
    (lambda s: s.points.__setitem__((3, 0), np.inf), "position of point 3"),
    (lambda s: setattr(s, "offsets", s.offsets[:-1]), "offsets add up to"),
    (lambda s: setattr(s, "thickness", s.thickness[:-1]), "thickness has"),
    (lambda s: s.color.__setitem__((5, 2), np.nan), "color of point 5"),
])
def test_validation_says_what_and_where(strands, mutate, message):
    mutate(strands)
    with pytest.raises(HairError, match=message.replace("(", r"\(")):
        strands.validate()


def test_short_and_zero_length_strands():
    one_point = StrandSet.from_counts(np.zeros((3, 3)), [2, 1])
    one_point.points[1] = 1.0
    with pytest.raises(HairError, match="strand 1 has 1 point"):
        one_point.validate()
    flat = StrandSet.from_counts(np.ones((4, 3)), [2, 2])
    flat.points[0] = 0.0
    with pytest.raises(HairError, match="strand 1 has zero length"):
        flat.validate()


def test_tangents_are_unit_even_with_zero_length_segments():
    pts = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0]], np.float32)
    s = StrandSet.from_counts(pts, [4, 2]).validate()
    t = s.computed_tangents()
    assert np.isfinite(t).all()
    assert np.allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-6)
    assert np.allclose(t[0], [1, 0, 0]) and np.allclose(t[5], [0, 1, 0])


def test_select_and_concatenate_conserve_points():
    s = random_strands(30, seed=3)
    perm = np.random.default_rng(0).permutation(s.strand_count)
    shuffled = s.select(perm)
    assert shuffled.point_count == s.point_count
    back = shuffled.select(np.argsort(perm))
    assert np.array_equal(back.points, s.points) and np.array_equal(back.color, s.color)
    joined = concatenate([s, random_strands(5, seed=4, attributes=False)])
    assert joined.strand_count == 35 and joined.thickness.shape == (joined.point_count,)
    joined.validate()


def test_transform_moves_points_and_turns_tangents():
    s = random_strands(4, seed=1)
    s.tangents = s.computed_tangents()
    m = np.eye(4)
    m[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    m[:3, 3] = [1, 2, 3]
    out = s.transformed(m)
    assert np.allclose(out.points, s.points @ m[:3, :3].T + [1, 2, 3], atol=1e-6)
    assert np.allclose(out.tangents, s.tangents @ m[:3, :3].T, atol=1e-6)


@pytest.mark.parametrize("n", [1, 511, 512, 513, 5000, 200_000])
def test_column_extent_matches_numpy_and_propagates_nan(n):
    from hair_preview.addon.strands import column_extent
    a = np.random.default_rng(n).normal(size=(n, 3)).astype(np.float32)
    lo, hi = column_extent(a)
    assert np.array_equal(lo, a.min(axis=0)) and np.array_equal(hi, a.max(axis=0))
    lo, hi = column_extent(a[:, 1].copy())
    assert lo.shape == () and lo == a[:, 1].min() and hi == a[:, 1].max()
    for row in {0, n // 2, n - 1}:
        for column, value in ((0, np.nan), (1, np.inf), (2, -np.inf)):
            bad = a.copy()
            bad[row, column] = value
            lo, hi = column_extent(bad)
            assert not (np.isfinite(lo[column]) and np.isfinite(hi[column])), (row, column)
    assert [e.tolist() for e in column_extent(np.zeros((0, 3), np.float32))] == [[0, 0, 0], [0, 0, 0]]


def _uniform_strands(n_strands, points, seed=0):
    return StrandSet.from_counts(np.random.default_rng(seed).normal(size=(n_strands * points, 3)), points)


# Row 87040 starts the second 1 MiB piece of a (N, 3) float32 pass; 200_000 leaves a tail past the last block.
EDGE_ROWS = [0, 511, 512, 87039, 87040, 199_999]


@pytest.mark.parametrize("check", ["validate", "validated_extents"])
@pytest.mark.parametrize("row", EDGE_ROWS)
def test_non_finite_values_are_found_anywhere(check, row):
    s = _uniform_strands(50_000, 4)
    s.thickness = np.full(s.point_count, 1e-3, np.float32)
    s.color = np.full((s.point_count, 3), 0.5, np.float32)
    for key, column, value in (("points", 0, np.nan), ("points", 2, -np.inf), ("color", 1, np.inf),
                               ("thickness", None, np.nan)):
        broken = StrandSet(**{k: getattr(s, k).copy() for k in ("points", "offsets", "thickness", "color")})
        target = getattr(broken, key)
        target[(row, column) if column is not None else row] = value
        name = "position" if key == "points" else key
        with pytest.raises(HairError, match=rf"{name} of point {row} \(strand {row // 4}\)"):
            getattr(broken, check)()


def test_huge_finite_values_pass_though_their_squares_overflow():
    s = _uniform_strands(10, 3)
    s.points *= np.float32(3e37)
    s.validate()
    assert np.isfinite(s.validated_extents().hi).all()


@pytest.mark.parametrize("check", ["validate", "validated_extents"])
@pytest.mark.parametrize("counts", ["uniform", "varied"])
@pytest.mark.parametrize("strand", [0, 21_759, 21_760, 30_000, 49_999])
def test_zero_length_strands_are_found_anywhere(check, counts, strand):
    rng = np.random.default_rng(strand)
    sizes = np.full(50_000, 4) if counts == "uniform" else rng.integers(2, 7, 50_000)
    s = StrandSet.from_counts(rng.normal(size=(int(sizes.sum()), 3)), sizes)
    a, b = s.offsets[strand], s.offsets[strand + 1]
    s.points[a:b] = s.points[a]
    with pytest.raises(HairError, match=f"strand {strand} has zero length"):
        getattr(s, check)()
    s.points[(a + b) // 2 if b - a > 2 else a, 1] += 1.0  # a loop back to its root is not zero length
    getattr(s, check)()


def test_zero_length_compares_as_floats_not_bits():
    s = StrandSet.from_counts(np.array([[0.0, 0, 0], [-0.0, 0, 0], [0, 0, 0], [1, 1, 1]], np.float32), 2)
    with pytest.raises(HairError, match="strand 0 has zero length"):
        s.validate()


def test_validated_extents_are_the_numpy_bounding_box_and_counts():
    s = random_strands(3000, seed=7)
    extents = s.validated_extents()
    assert extents.counts == (int(s.points_per_strand.min()), int(s.points_per_strand.max()))
    assert np.array_equal(extents.lo, s.points.min(axis=0)) and np.array_equal(extents.hi, s.points.max(axis=0))


def test_empty_strand_set_is_valid():
    empty = StrandSet(points=np.zeros((0, 3), np.float32), offsets=np.zeros(1, np.int64),
                      thickness=np.zeros(0, np.float32), color=np.zeros((0, 3), np.float32))
    extents = empty.validate().validated_extents()
    assert extents.counts == (0, 0) and extents.lo.tolist() == [0, 0, 0] == extents.hi.tolist()
