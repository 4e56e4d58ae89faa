"""The exact distance from every node of a regular grid to a triangle mesh (numpy, no bpy):
what sdf.sdf_from_triangles is built on, with the nearest triangle of each node for its sign.

Testing every node against every triangle is 2.6 billion pairs for a 64^3 grid of a 10k-triangle
head, so the grid is cut into an octree of boxes (2^k nodes a side), each carrying the triangles
that may be nearest to one of its nodes, and each level keeps for a child box only the
triangles its bounds cannot rule out:
- a triangle's lower bound: the distance to its bounding disk (the circle about its centroid
  through its farthest corner, in its plane), which holds the triangle;
- the upper bound: the distance to the centroid of the child's best triangle (a point on the
  mesh), and the test relative to it: for a node p within h of the box centre c, with u the
  direction from the disk to c and v the one from that centroid q to c,
      d(p, disk) - |p - q| >= D(c) - |c - q| - h |u - v| - h^2 / (2 |c - q|),
  so a triangle whose right side is > 0 is never nearest in the box. Far from the surface u and
  v nearly agree, and the band kept is ~h |u - v| wide instead of the 2 h of plain bounds
  (a quarter of the pairs at the last box level on a sphere head).
The nodes of the last boxes (2^3) are tested the same way (h = 0) with the bounding rectangle
on each triangle's longest edge as a second lower bound (a thin triangle's disk is far bigger
than it: the rectangle cuts the exact tests to a third on the test head, whose neck is long
thin triangles), and what survives -- six triangles a node on a UV-sphere head, nine on the
test head -- gets the exact point-triangle distance. The bounds are evaluated in float32 with a
small tolerance, so a triangle is dropped only when it is farther by more than rounding; the
exact distances are float32 too (the grid stores float32).

Memory: the grid is worked through in subtrees of SUBTREE^3 nodes, one per task of a thread
pool (numpy lets go of the GIL in its loops). Every pass over candidate pairs goes in chunks of
CHUNK pairs x 8 children or nodes, which bounds the temporaries to ~20 MB a worker; a subtree's
candidate lists take ~10 bytes a pair (under 1 MB a subtree on the test heads) and the result 8
bytes a grid node (distance, nearest triangle)."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

F32 = np.float32
CHUNK = 8192                 # candidate pairs per pass (x 8 children or nodes)
SUBTREE = 16                 # nodes a side of one thread pool task
WORKERS = max(1, min(8, os.cpu_count() or 1))
TOLERANCE = 1e-4             # of a voxel: rounding the bounds may not drop a triangle for
OFFSETS = np.array([[(c >> 0) & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], np.int64)


def triangle_tables(vertices: np.ndarray, triangles: np.ndarray) -> tuple:
    """(exact, bounds): float32 columns per triangle. ``exact`` (33, T): corners a, b, c, edges
    b - a, c - b, a - c, unit normal (0 for a degenerate one), the edges' outward in-plane
    normals and their inverse squared lengths (0 for a zero-length edge). ``bounds`` (18, T):
    centroid, bounding-disk radius, unit normal, then the bounding rectangle on the longest
    edge -- its length L, its start A less the centroid, unit vectors along it and across it
    toward the third corner, and that corner's height H (the rectangle holds the triangle, as
    the angles on the longest edge are acute, and bounds a thin one far closer than its disk)."""
    a, b, c = (vertices[triangles[:, i]].astype(np.float64) for i in range(3))
    edges = (b - a, c - b, a - c)
    normal = np.cross(edges[0], c - a)
    length = np.linalg.norm(normal, axis=1)
    normal = normal / np.where(length > 0.0, length, 1.0)[:, None]
    sides = [np.cross(e, normal) for e in edges]
    squared = [np.einsum("ij,ij->i", e, e) for e in edges]
    inverse = [np.where(s > 0.0, 1.0 / np.where(s > 0.0, s, 1.0), 0.0)[:, None] for s in squared]
    exact = np.concatenate([a, b, c, *edges, normal, *sides, *inverse], axis=1).T
    centroid = (a + b + c) / 3.0
    radius = np.sqrt(np.max([np.einsum("ij,ij->i", x - centroid, x - centroid) for x in (a, b, c)], axis=0))
    longest = np.argmax(np.stack(squared, axis=1), axis=1)[:, None]
    start, end, apex = (np.where(longest == 0, x, np.where(longest == 1, y, z)) for x, y, z in ((a, b, c), (b, c, a), (c, a, b)))
    along = end - start
    span = np.linalg.norm(along, axis=1)
    along = along / np.where(span > 0.0, span, 1.0)[:, None]
    across = np.cross(normal, along)
    height = np.einsum("ij,ij->i", apex - start, across)
    across = across * np.where(height < 0.0, -1.0, 1.0)[:, None]
    bounds = np.concatenate([centroid, radius[:, None], normal, span[:, None], start - centroid, along, across,
                             np.abs(height)[:, None]], axis=1).T
    return np.ascontiguousarray(exact, F32), np.ascontiguousarray(bounds, F32)


def _chunks(counts: np.ndarray) -> list:
    """(first box, end box, first pair, end pair) runs of whole boxes of about CHUNK pairs (a
    box with more is a run of its own): a child's bound needs all its parent's pairs."""
    cum = np.concatenate([[0], np.cumsum(counts)])
    out, b0 = [], 0
    while b0 < len(counts):
        b1 = int(np.searchsorted(cum, cum[b0] + CHUNK, side="right")) - 1
        b1 = min(max(b1, b0 + 1), len(counts))
        out.append((b0, b1, int(cum[b0]), int(cum[b1])))
        b0 = b1
    return out


def _keep(base: np.ndarray, offsets: np.ndarray, h: float, counts: np.ndarray, tri: np.ndarray,
          bounds: np.ndarray, tolerance: float) -> np.ndarray:
    """(8, N) bool: which of the pairs (box, triangle ``tri``; ``counts`` per box, boxes whose
    reference point is ``base`` (3, B)) may be nearest somewhere in child ``k`` (centre base +
    offsets[k], half-diagonal ``h``; h = 0: the child is a node)."""
    g, radius, n = bounds[0:3, tri], bounds[3, tri], bounds[4:7, tri]
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    d0 = np.repeat(base, counts, axis=1) - g
    dg = [d0[i] + offsets[:, i:i + 1] for i in range(3)]                      # (8, N): centre - centroid
    g2 = dg[0] * dg[0] + dg[1] * dg[1] + dg[2] * dg[2]
    s = dg[0] * n[0] + dg[1] * n[1] + dg[2] * n[2]                           # height over the plane
    s2 = s * s
    in_plane = np.sqrt(np.maximum(g2 - s2, F32(0.0)))
    beyond = np.maximum(in_plane - radius, F32(0.0))
    disk2 = s2 + beyond * beyond                                              # squared distance to the disk
    best2 = np.minimum.reduceat(g2, starts, axis=1)                           # (8, boxes)
    if h == 0.0:
        reach = np.sqrt(best2) + F32(tolerance)
        return np.maximum(disk2, _rectangle2(dg, s2, tri, bounds)) <= np.repeat(reach * reach, counts, axis=1)
    disk = np.sqrt(disk2)
    best = np.sqrt(best2)
    first = np.minimum.reduceat(np.where(g2 == np.repeat(best2, counts, axis=1), np.arange(len(tri)), len(tri)),
                                starts, axis=1)
    inverse = np.where(best > 0.0, F32(1.0) / np.where(best > 0.0, best, F32(1.0)), F32(0.0))
    v = [np.repeat(dg[i][np.arange(8)[:, None], first] * inverse, counts, axis=1) for i in range(3)]
    dv = dg[0] * v[0] + dg[1] * v[1] + dg[2] * v[2]
    nv = n[0] * v[0] + n[1] * v[1] + n[2] * v[2]
    pulled = np.where(in_plane > 0.0, (in_plane - beyond) / np.where(in_plane > 0.0, in_plane, F32(1.0)), F32(0.0))
    uv = np.where(disk > 0.0, (dv - pulled * (dv - s * nv)) / np.where(disk > 0.0, disk, F32(1.0)), F32(-1.0))
    spread = np.sqrt(np.maximum(F32(2.0) - F32(2.0) * uv, F32(0.0)))          # |u - v|
    curve = np.repeat(np.where(best > 0.0, F32(0.5 * h * h) * inverse, F32(np.inf)), counts, axis=1)
    margin = np.maximum(disk - F32(2.0 * h), disk - F32(h) * spread - curve) - np.repeat(best, counts, axis=1)
    return margin <= F32(tolerance)


def _rectangle2(dg: list, s2: np.ndarray, tri: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(8, N) squared distances from the nodes (``dg``: node - centroid, ``s2``: squared height
    over the plane) to each triangle's bounding rectangle (triangle_tables)."""
    length, start, along, across, height = bounds[7, tri], bounds[8:11, tri], bounds[11:14, tri], \
        bounds[14:17, tri], bounds[17, tri]
    w = [dg[i] - start[i] for i in range(3)]
    u = w[0] * along[0] + w[1] * along[1] + w[2] * along[2]
    v = w[0] * across[0] + w[1] * across[1] + w[2] * across[2]
    du = np.maximum(np.maximum(-u, u - length), F32(0.0))
    dv = np.maximum(np.maximum(-v, v - height), F32(0.0))
    return s2 + du * du + dv * dv


def _refine(lo: np.ndarray, counts: np.ndarray, tri: np.ndarray, size: int, grid: tuple, bounds: np.ndarray) -> tuple:
    """One octree level: boxes of ``size`` nodes a side (corner indices ``lo`` (B, 3), their
    pairs grouped by box) -> their children's (lo, counts, triangles), grouped by child."""
    origin, voxel, shape, tolerance = grid
    half = size // 2
    child_lo = lo.T[:, None, :] + (OFFSETS.T * half)[:, :, None]             # (3, 8, B)
    valid = (child_lo < shape[:, None, None]).all(axis=0)
    base = (origin[:, None] + voxel * (lo.T.astype(F32) + F32(0.5 * (half - 1)))).astype(F32)
    offsets = (OFFSETS * half * voxel).astype(F32)
    h = float(0.5 * np.sqrt(3.0) * (half - 1) * voxel)
    out_lo, out_counts, out_tri = [], [], []
    for b0, b1, s0, s1 in _chunks(counts):
        c, t = counts[b0:b1], tri[s0:s1]
        keep = _keep(base[:, b0:b1], offsets, h, c, t, bounds, tolerance) & np.repeat(valid[:, b0:b1], c, axis=1)
        slot, k = np.divmod(np.flatnonzero(keep), len(t))                     # grouped by slot, then box
        box = np.repeat(np.arange(b0, b1), c)[k]
        key = slot * len(lo) + box
        new = np.ones(len(key), bool)
        new[1:] = key[1:] != key[:-1]
        starts = np.flatnonzero(new)
        out_counts.append(np.diff(np.append(starts, len(key))))
        out_lo.append(child_lo[:, slot[starts], box[starts]].T)
        out_tri.append(t[k])
    return np.concatenate(out_lo), np.concatenate(out_counts), np.concatenate(out_tri)


def point_triangle_d2(px, py, pz, t: np.ndarray) -> np.ndarray:
    """Squared distances (N,) from points (three (N,) coordinate arrays) to triangles (``t``: the
    (33, N) exact columns): the plane's where the point's projection is strictly inside the
    triangle, else the nearest of its three edges (a degenerate triangle is its edges)."""
    def dot(u, w):
        return u[0] * w[0] + u[1] * w[1] + u[2] * w[2]

    def edge(w, e, inverse):
        along = np.clip(dot(w, e) * inverse, F32(0.0), F32(1.0))
        r = (w[0] - along * e[0], w[1] - along * e[1], w[2] - along * e[2])
        return dot(r, r)
    wa = (px - t[0], py - t[1], pz - t[2])
    wb = (px - t[3], py - t[4], pz - t[5])
    wc = (px - t[6], py - t[7], pz - t[8])
    inside = (dot(wa, t[21:24]) < 0.0) & (dot(wb, t[24:27]) < 0.0) & (dot(wc, t[27:30]) < 0.0)
    nearest_edge = np.minimum(np.minimum(edge(wa, t[9:12], t[30]), edge(wb, t[12:15], t[31])), edge(wc, t[15:18], t[32]))
    s = dot(wa, t[18:21])
    return np.where(inside, s * s, nearest_edge)


def _finish(lo, counts, tri, grid: tuple, tables: tuple, out: tuple) -> None:
    """The nodes of the last boxes (2^3): their surviving pairs' exact distances, the nearest
    written to ``out`` (distance squared, triangle; flat node order)."""
    origin, voxel, shape, tolerance = grid
    exact, bounds = tables
    index = lo.T[:, None, :] + OFFSETS.T[:, :, None]                         # (3, 8, B)
    valid = (index < shape[:, None, None]).all(axis=0)
    base = (origin[:, None] + voxel * lo.T.astype(F32)).astype(F32)
    offsets = (OFFSETS * voxel).astype(F32)
    world = base[:, None, :] + offsets.T[:, :, None]
    keys, tris = [], []
    for b0, b1, s0, s1 in _chunks(counts):
        c, t = counts[b0:b1], tri[s0:s1]
        keep = _keep(base[:, b0:b1], offsets, 0.0, c, t, bounds, tolerance) & np.repeat(valid[:, b0:b1], c, axis=1)
        slot, k = np.divmod(np.flatnonzero(keep), len(t))
        keys.append(np.repeat(np.arange(b0, b1), c)[k] * 8 + slot)
        tris.append(t[k])
    key, tk = np.concatenate(keys), np.concatenate(tris)
    d2 = np.empty(len(key), F32)
    for start in range(0, len(key), 8 * CHUNK):
        part = slice(start, start + 8 * CHUNK)
        box, slot = np.divmod(key[part], 8)
        d2[part] = point_triangle_d2(world[0, slot, box], world[1, slot, box], world[2, slot, box], exact[:, tk[part]])
    nearest2 = np.full(len(lo) * 8, np.inf, F32)
    np.minimum.at(nearest2, key, d2)
    nearest_tri = np.zeros(len(lo) * 8, np.int32)
    win = d2 == nearest2[key]
    nearest_tri[key[win]] = tk[win]
    ok = valid.T.ravel()
    flat = ((index[2] * shape[1] + index[1]) * shape[0] + index[0]).T.ravel()[ok]
    out[0][flat], out[1][flat] = nearest2[ok], nearest_tri[ok]


def _subtree(job) -> None:
    lo, size, tri, grid, tables, out = job
    counts = np.array([len(tri)])
    while size > 2:
        lo, counts, tri = _refine(lo, counts, tri, size, grid, tables[1])
        size //= 2
    _finish(lo, counts, tri, grid, tables, out)


def nearest_triangles(origin, voxel: float, shape, vertices: np.ndarray, triangles: np.ndarray) -> tuple:
    """(distance (P,) float32 >= 0, nearest triangle (P,) int32) for the grid nodes ``origin +
    voxel * (i, j, k)``, ``shape`` = (nx, ny, nz), in flat order (k * ny + j) * nx + i."""
    tables = triangle_tables(vertices, triangles)
    shape = np.asarray(shape, np.int64)
    grid = (np.asarray(origin, F32), F32(voxel), shape, TOLERANCE * float(voxel))
    size = 1 << int(np.ceil(np.log2(max(int(shape.max()), 2))))
    lo, counts, tri = np.zeros((1, 3), np.int64), np.array([len(triangles)]), np.arange(len(triangles))
    while size > max(SUBTREE, 2):
        lo, counts, tri = _refine(lo, counts, tri, size, grid, tables[1])
        size //= 2
    total = int(np.prod(shape))
    out = (np.full(total, np.inf, F32), np.zeros(total, np.int32))
    starts = np.concatenate([[0], np.cumsum(counts)])
    jobs = [(lo[i:i + 1], size, tri[starts[i]:starts[i + 1]], grid, tables, out) for i in range(len(lo))]
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        list(pool.map(_subtree, jobs))
    return np.sqrt(out[0]), out[1]
