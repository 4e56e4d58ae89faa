"""Bone weights at hair roots from the skinned surface they grow on (no bpy).

Each root is placed on its nearest surface triangle (barycentric coordinates of the
closest point), its bone weights are the corners' weights blended by those coordinates,
and the four largest are kept and normalised to sum to 1: what AMD's Maya exporter
writes to a ``.tfxbone``. The nearest triangle is searched among those around each
root's few nearest vertices, which holds for roots on or near the surface (hair grown
on it); the search runs in blocks, so memory stays bounded for any mesh.
"""
from __future__ import annotations

import numpy as np

from .strands import HairError

NEAREST_VERTICES = 4
BLOCK_PAIRS = 1 << 22      # root × vertex distances held at once


def _nearest_vertices(roots: np.ndarray, vertices: np.ndarray, k: int) -> np.ndarray:
    k = min(k, len(vertices))
    out = np.empty((len(roots), k), np.int64)
    vv = (vertices * vertices).sum(axis=1)
    step = max(1, BLOCK_PAIRS // max(len(vertices), 1))
    for a in range(0, len(roots), step):
        r = roots[a:a + step]
        d = vv[None, :] - 2.0 * (r @ vertices.T)
        near = np.argpartition(d, k - 1, axis=1)[:, :k] if k < len(vertices) else np.argsort(d, axis=1)
        out[a:a + step] = near
    return out


def _incident_triangles(triangles: np.ndarray, vertex_count: int) -> np.ndarray:
    """(V, M) the triangles around each vertex, padded by repeating its last (-1: none)."""
    corner_vertex = triangles.ravel()
    order = np.argsort(corner_vertex, kind="stable")
    counts = np.bincount(corner_vertex, minlength=vertex_count)
    width = max(int(counts.max()) if len(counts) else 1, 1)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(width)[None, :]
    index = np.minimum(slot, np.maximum(counts[:, None] - 1, 0)) + starts[:, None]
    table = (order[np.minimum(index, len(order) - 1)] // 3).astype(np.int64)
    table[counts == 0] = -1
    return table


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple:
    """(squared distance, barycentric (…, 3)) of each point's closest point on its triangle:
    the plane projection where it falls inside, else the nearest of the three edges."""
    p = np.broadcast_to(p, a.shape)
    ab, ac, ap = b - a, c - a, p - a
    d00, d01, d11 = (ab * ab).sum(-1), (ab * ac).sum(-1), (ac * ac).sum(-1)
    d20, d21 = (ap * ab).sum(-1), (ap * ac).sum(-1)
    denom = d00 * d11 - d01 * d01
    safe = np.where(np.abs(denom) > 1e-30, denom, 1.0)
    v = (d11 * d20 - d01 * d21) / safe
    w = (d00 * d21 - d01 * d20) / safe
    inside = (v >= 0.0) & (w >= 0.0) & (v + w <= 1.0) & (np.abs(denom) > 1e-30)
    best_bary = np.stack([1.0 - v - w, v, w], axis=-1)
    q = a + v[..., None] * ab + w[..., None] * ac
    best = np.where(inside, ((p - q) ** 2).sum(-1), np.inf)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e0, e1 = (a, b, c)[i], (a, b, c)[j]
        edge = e1 - e0
        span = (edge * edge).sum(-1)
        t = np.clip(np.divide(((p - e0) * edge).sum(-1), span, out=np.zeros(span.shape), where=span > 1e-30),
                    0.0, 1.0)
        dist = ((p - (e0 + t[..., None] * edge)) ** 2).sum(-1)
        bary = np.zeros(p.shape[:-1] + (3,))
        bary[..., i], bary[..., j] = 1.0 - t, t
        closer = dist < best
        best = np.where(closer, dist, best)
        best_bary = np.where(closer[..., None], bary, best_bary)
    return best, best_bary


def surface_points(roots: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> tuple:
    """(corner vertex indices (S, 3), barycentric coordinates (S, 3), distance (S,)) of each
    root's closest point on the surface."""
    roots = np.asarray(roots, np.float64).reshape(-1, 3)
    vertices = np.asarray(vertices, np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, np.int64).reshape(-1, 3)
    if not len(triangles):
        raise HairError("the surface has no faces to bind roots to")
    near = _nearest_vertices(roots, vertices, NEAREST_VERTICES)
    candidates = _incident_triangles(triangles, len(vertices))[near].reshape(len(roots), -1)
    valid = candidates >= 0
    tri = triangles[np.maximum(candidates, 0)]
    dist, bary = _closest_on_triangles(roots[:, None, :], vertices[tri[..., 0]], vertices[tri[..., 1]],
                                       vertices[tri[..., 2]])
    dist = np.where(valid, dist, np.inf)
    pick = np.argmin(dist, axis=1)
    rows = np.arange(len(roots))
    return tri[rows, pick], bary[rows, pick], np.sqrt(np.maximum(dist[rows, pick], 0.0))


def root_weights(vertex_weights: np.ndarray, corners: np.ndarray, bary: np.ndarray) -> tuple:
    """(bone indices (S, 4) int32, weights (S, 4) float32): each root's corners' bone weights
    (rows of ``vertex_weights`` (U, B) that ``corners`` (S, 3) index) blended by ``bary``, the
    four largest, normalised. A root whose corners carry no weight cannot be bound (TressFX
    needs a positive sum): refused, naming it."""
    table = np.asarray(vertex_weights, np.float64)
    if table.ndim != 2 or table.shape[1] == 0:
        raise HairError("the surface's armature has no deforming bones with weights")
    blended = sum(np.asarray(bary, np.float64)[:, c, None] * table[corners[:, c]] for c in range(3))
    take = min(4, table.shape[1])
    top = np.argsort(-blended, axis=1, kind="stable")[:, :take]
    weights = np.take_along_axis(blended, top, axis=1)
    total = weights.sum(axis=1)
    bad = np.flatnonzero(~(total > 0.0))
    if len(bad):
        raise HairError(f"strand {int(bad[0])}'s root lies where the surface has no bone weights "
                        f"({len(bad)} such root(s)); weight those faces to a bone")
    out_bones = np.zeros((len(blended), 4), np.int32)
    out_weights = np.zeros((len(blended), 4), np.float32)
    out_bones[:, :take] = top
    out_weights[:, :take] = weights / total[:, None]
    out_bones[out_weights == 0.0] = 0
    return out_bones, out_weights
