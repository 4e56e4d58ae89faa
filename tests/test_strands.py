import numpy as np
import pytest

from hair_preview.addon.strands import HairError, StrandSet, concatenate
from helpers import random_strands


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


@pytest.mark.parametrize("n", [1, 511, 512, 513, 5000])
def test_column_reductions_match_numpy(n):
    from hair_preview.addon.strands import column_max, column_min
    a = np.random.default_rng(n).normal(size=(n, 3)).astype(np.float32)
    assert np.array_equal(column_min(a), a.min(axis=0)) and np.array_equal(column_max(a), a.max(axis=0))
