"""Strand layers per density count (volume/coverage.py) against hand-computed geometry."""
import numpy as np
import pytest

from hair_preview.addon.render.volume.coverage import layers_per_count, mean_segment_length
from hair_preview.addon.strands import StrandSet

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


def bundle(strands=10, points=9, length=0.8, diameter=1e-3):
    x = np.linspace(0.0, length, points)
    pts = np.zeros((strands, points, 3), np.float32)
    pts[..., 0] = x
    pts[..., 1] = np.arange(strands)[:, None] * 0.01
    s = StrandSet.from_counts(pts.reshape(-1, 3), points)
    s.thickness = np.full(s.point_count, diameter, np.float32)
    return s


def test_counts_turn_into_strand_layers():
    s = bundle()
    seg = 0.1                                        # 0.8 m in 8 segments
    assert mean_segment_length(s) == pytest.approx(seg)
    v = np.array([0.05, 0.05, 0.05])
    # vertex: a point stands for (80 segments / 90 points) of a segment length
    assert layers_per_count(s, v, 2e-4, "vertex") == pytest.approx(seg * 80 / 90 * 1e-3 / 0.05 ** 2)
    # segment: a crossing holds L / (L / v + 1) of strand
    assert layers_per_count(s, v, 2e-4, "segment") == pytest.approx(seg / 3.0 * 1e-3 / 0.05 ** 2)
    s.thickness = None                               # the default diameter instead
    assert layers_per_count(s, v, 2e-4, "segment") == pytest.approx(seg / 3.0 * 2e-4 / 0.05 ** 2)


def test_degenerate_inputs_give_zero_not_nan():
    empty = StrandSet(points=np.zeros((0, 3), np.float32), offsets=np.zeros(1, np.int64))
    assert layers_per_count(empty, (0.1, 0.1, 0.1), 2e-4) == 0.0
    assert layers_per_count(bundle(), (0.0, 0.1, 0.1), 2e-4) == 0.0
    assert layers_per_count(bundle(), (np.inf, 0.1, 0.1), 2e-4) == 0.0
