"""Bone weights at hair roots (issue 26): the closest surface point by barycentric
coordinates, the corners' weights blended, the four largest normalised."""
import numpy as np
import pytest

from hair_preview.addon.skinning import root_weights, surface_points
from hair_preview.addon.strands import HairError

pytestmark = pytest.mark.blender_free


def _grid(n=6):
    """A bumpy n×n grid of quads split into triangles, 1 unit across."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    vertices = np.stack([x, y, 0.05 * np.sin(6 * x) * np.cos(5 * y)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    triangles = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    return vertices, triangles


def test_roots_on_the_surface_find_their_triangle_and_coordinates():
    vertices, triangles = _grid()
    rng = np.random.default_rng(3)
    picked = rng.integers(0, len(triangles), 200)
    bary = rng.dirichlet([2, 2, 2], 200)
    roots = np.einsum("sc,scd->sd", bary, vertices[triangles[picked]])
    roots += rng.normal(scale=1e-4, size=roots.shape)        # a little off the surface, as exported points are
    corners, found, distance = surface_points(roots, vertices, triangles)
    on_surface = np.einsum("sc,scd->sd", found, vertices[corners])
    assert distance.max() < 1e-3 and np.allclose(found.sum(1), 1) and (found >= -1e-12).all()
    np.testing.assert_allclose(on_surface, roots, atol=1e-3)


def test_a_root_off_every_triangle_takes_the_nearest_edge():
    vertices, triangles = _grid()
    corners, bary, distance = surface_points([[1.5, 0.5, 0.0]], vertices, triangles)
    assert distance[0] == pytest.approx(0.5, abs=0.02) and bary.min() == 0.0


def test_weights_blend_keep_four_and_sum_to_one():
    table = np.array([[0.5, 0.2, 0.1, 0.1, 0.1, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [0.2, 0.2, 0.2, 0.2, 0.2, 0.0]])
    bones, weights = root_weights(table, np.array([[0, 1, 2]]), np.array([[0.5, 0.3, 0.2]]))
    blended = 0.5 * table[0] + 0.3 * table[1] + 0.2 * table[2]
    top = np.argsort(-blended, kind="stable")[:4]
    np.testing.assert_array_equal(bones[0], top)
    np.testing.assert_allclose(weights[0], blended[top] / blended[top].sum(), rtol=1e-6)
    assert weights.sum() == pytest.approx(1.0) and weights[0, 0] > 0


def test_unweighted_roots_and_boneless_surfaces_are_refused():
    with pytest.raises(HairError, match="strand 1's root lies where the surface has no bone weights"):
        root_weights(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0, 0, 0], [1, 1, 1]]), np.full((2, 3), 1 / 3))
    with pytest.raises(HairError, match="no deforming bones"):
        root_weights(np.zeros((2, 0)), np.zeros((1, 3), int), np.full((1, 3), 1 / 3))
