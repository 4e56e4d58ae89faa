"""Signed distance fields of collider meshes and the strands' collisions with them (numpy; the
GLSL in gpu_shaders/sim/sdf.glsl mirrors sample, sample_transformed and collide_sdf operation
for operation on the float32 values this module computes with).

A field is a regular grid of nodes, ``origin + voxel * (i, j, k)`` for i < nx, j < ny, k < nz,
holding the signed distance to the mesh at each node (negative inside), float32, as an array of
shape (nz, ny, nx): x varies fastest in memory, as in a GL 3-D texture and the GPU record
(gpu_record). It lives in the space of the mesh it was built from: a collider that moves
rigidly keeps its field and passes its world-to-local matrix each frame (sample_transformed);
one that deforms is rebuilt (addon/blender/sim_colliders.py decides which).

Collisions are position based (Verlet state: velocity = x - x_prev): a point closer than
``radius`` to the surface goes out along the field's gradient to ``radius``, and friction then
takes away the tangential part of its step as seen from the surface (``contact``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frames import safe_normalize
from .mesh_distance import nearest_triangles
from .params import MAX_COORDINATE, SimError

F32 = np.float32
MIN_RESOLUTION, MAX_RESOLUTION = 8, 256      # nodes along the longest side (256^3: a 64 MiB field)
MAX_TRIANGLES = 1 << 20                     # a build takes ~0.1 s per 1000 triangles at 64^3: decimate past this
GPU_HEADER_FLOATS = 20                      # gpu_record's header (HP_SIM_SDF_HEADER in the GLSL)
PUSHES = 2                                  # collide_sdf's projections (HP_SIM_SDF_PUSHES)
SIGN_CHUNK = 1 << 16                        # nodes per pass of the sign (float64 temporaries: ~30 MB)
UP = F32([0.0, 0.0, 1.0])                   # the push direction where a gradient has none


@dataclass(frozen=True)
class SignedDistanceField:
    """Signed distances (nz, ny, nx) float32 at the nodes ``origin + voxel * (i, j, k)``."""
    origin: np.ndarray          # (3,) float32, the node (0, 0, 0)
    voxel: float                # node spacing (the same along every axis)
    distances: np.ndarray       # (nz, ny, nx) float32, negative inside

    @property
    def resolution(self) -> tuple:
        """(nx, ny, nz)."""
        nz, ny, nx = self.distances.shape
        return nx, ny, nz

    @property
    def inverse_voxel(self) -> np.float32:
        """1 / voxel as float32: sample multiplies by it (the GLSL reads the same value)."""
        return F32(1.0) / F32(self.voxel)


def sdf_defines() -> dict:
    """The defines sdf.glsl needs besides the solver's (sim_defines, which must add the storage
    binding HP_SIM_SSBO_SDF)."""
    return {"HP_SIM_SDF_HEADER": GPU_HEADER_FLOATS, "HP_SIM_SDF_PUSHES": PUSHES}


def _checked_mesh(vertices, triangles, resolution, padding) -> tuple:
    """(vertices float64 (V, 3), triangles int64 (T, 3)) or SimError saying what is wrong:
    checked before anything the size of the grid is allocated."""
    if not isinstance(resolution, (int, np.integer)) or not MIN_RESOLUTION <= int(resolution) <= MAX_RESOLUTION:
        raise SimError(f"a collider field's resolution must be a whole number in {MIN_RESOLUTION}..{MAX_RESOLUTION} "
                       f"(nodes along its longest side), got {resolution!r}")
    if not (isinstance(padding, (int, float, np.floating)) and np.isfinite(padding) and 0.0 <= padding <= MAX_COORDINATE):
        raise SimError(f"a collider field's padding must be finite and in 0..{MAX_COORDINATE:g}, got {padding!r}")
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or not len(t):
        raise SimError(f"a collider field needs vertices (V, 3) and at least one triangle (T, 3); got vertices "
                       f"{v.shape} and triangles {t.shape}")
    if len(t) > MAX_TRIANGLES:
        raise SimError(f"a collider field takes at most {MAX_TRIANGLES} triangles, got {len(t)}: decimate the "
                       f"collider mesh or use capsules")
    if not np.issubdtype(t.dtype, np.integer) or t.min() < 0 or t.max() >= len(v):
        raise SimError(f"collider triangles must index the {len(v)} vertices, got indices "
                       f"{t.min()}..{t.max()} ({t.dtype})")
    used = v[t.reshape(-1)]
    if not np.isfinite(used).all() or np.abs(used).max() > MAX_COORDINATE:
        raise SimError(f"collider vertices must be finite and within +-{MAX_COORDINATE:g} scene units")
    return v, t.astype(np.int64)


def grid_layout(low: np.ndarray, high: np.ndarray, resolution: int, padding: float) -> tuple:
    """(origin (3,) float32, voxel, (nx, ny, nz)): the box ``low``..``high`` grown by
    ``padding`` on every side, ``resolution`` nodes along its longest side and as many as cover
    it along the others (at least 2), centred on it."""
    low, high = np.asarray(low, np.float64) - padding, np.asarray(high, np.float64) + padding
    extent = high - low
    if not float(extent.max()) > 0.0:
        raise SimError("a collider field needs a mesh or a padding that spans some length; this one is a point")
    voxel = float(extent.max()) / (resolution - 1)
    shape = np.clip(np.ceil(extent / voxel - 1e-9).astype(np.int64) + 1, 2, resolution)
    origin = (low + high) / 2.0 - voxel * (shape - 1) / 2.0
    return origin.astype(F32), voxel, tuple(int(n) for n in shape)


def sdf_from_triangles(vertices, triangles, resolution: int = 48, padding: float = 0.0) -> SignedDistanceField:
    """The signed distance field of a triangle mesh (wound outward: counter-clockwise seen
    from outside) over its bounding box grown by ``padding`` (scene units; give at least the
    collision radius plus a strand's step, so a point about to touch is inside the grid):
    exact distances (mesh_distance.nearest_triangles) with the pseudo-normal sign (node_signs:
    exact for a closed mesh; see there for an open one)."""
    v, t = _checked_mesh(vertices, triangles, resolution, padding)
    used = v[t.reshape(-1)]
    origin, voxel, shape = grid_layout(used.min(axis=0), used.max(axis=0), int(resolution), float(padding))
    distance, nearest = nearest_triangles(origin, voxel, shape, v, t)
    sign = node_signs(origin, voxel, shape, v, t, nearest)
    return SignedDistanceField(origin, voxel, (distance * sign).reshape(shape[::-1]))


def _pseudo_normals(v: np.ndarray, t: np.ndarray) -> tuple:
    """(face (T, 3), edge (E, 3), corner (V, 3) pseudo-normals, each triangle's edge ids (T, 3)
    for its edges ab, bc, ca): unit face normals (0 for a degenerate face), their sums over an
    edge's faces and their angle-weighted sums at a vertex."""
    a, b, c = (v[t[:, i]] for i in range(3))
    face = np.cross(b - a, c - a)
    length = np.linalg.norm(face, axis=1)
    face = face / np.where(length > 0.0, length, 1.0)[:, None]
    pairs = np.stack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]], axis=1).reshape(-1, 2)
    keys = np.sort(pairs, axis=1) @ np.array([len(v), 1], np.int64)
    unique, edge_of = np.unique(keys, return_inverse=True)
    edge = np.stack([np.bincount(edge_of, np.repeat(face[:, i], 3), len(unique)) for i in range(3)], axis=1)
    angles = []
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        u, w = safe_normalize(q - p, UP).astype(np.float64), safe_normalize(r - p, UP).astype(np.float64)
        angles.append(np.arccos(np.clip(np.einsum("ij,ij->i", u, w), -1.0, 1.0)))
    weights = np.stack(angles, axis=1).reshape(-1)
    corner = np.stack([np.bincount(t.reshape(-1), weights * np.repeat(face[:, i], 3), len(v)) for i in range(3)], axis=1)
    return face, edge, corner, edge_of.reshape(-1, 3)


def _closest_feature(p, a, b, c) -> tuple:
    """(closest point (N, 3), feature (N,): 0, 1, 2 the corners a, b, c; 3, 4, 5 the edges ab,
    bc, ca; 6 the face), Ericson's Voronoi-region walk ("Real-Time Collision Detection" 5.1.5)
    on float64 rows, every division guarded (a degenerate triangle falls to an edge or corner)."""
    def dot(x, y):
        return np.einsum("ij,ij->i", x, y)

    def ratio(num, den):
        return np.where(den != 0.0, num / np.where(den != 0.0, den, 1.0), 0.0)[:, None]
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    regions = [(d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
               (vc <= 0) & (d1 >= 0) & (d3 <= 0), (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
               (vb <= 0) & (d2 >= 0) & (d6 <= 0)]
    feature = np.select(regions, [0, 1, 2, 3, 4, 5], 6)
    total = va + vb + vc
    points = [a, b, c, a + ratio(d1, d1 - d3) * ab, b + ratio(d4 - d3, (d4 - d3) + (d5 - d6)) * (c - b),
              a + ratio(d2, d2 - d6) * ac, a + ratio(vb, total) * ab + ratio(vc, total) * ac]
    closest = np.choose(feature[:, None], points)
    return closest, feature


def node_signs(origin, voxel: float, shape, v: np.ndarray, t: np.ndarray, nearest: np.ndarray) -> np.ndarray:
    """(P,) float32, -1 inside and +1 outside, for the grid nodes (flat order) given each
    node's nearest triangle: from the angle-weighted pseudo-normal (Baerentzen and Aanaes 2005)
    of the feature of that triangle holding the closest point -- the face, an edge (the sum of
    its faces' normals) or a corner (their normals weighted by their angles there) -- outside
    where (node - closest) points along it. Exact for a closed, consistently (outward) wound
    mesh, whatever triangle of a shared edge or corner is the nearest. An open mesh has no
    inside: the sign then says on which side of its nearest surface a node is (behind an open
    face reads inside), right near the surface of a mesh with a small hole (a head open at the
    neck), arbitrary far behind a sheet or through the hole."""
    face, edge, corner, edge_of = _pseudo_normals(v, t)
    nx, ny, _ = shape
    out = np.empty(len(nearest), F32)
    for start in range(0, len(nearest), SIGN_CHUNK):
        flat = np.arange(start, min(start + SIGN_CHUNK, len(nearest)))
        index = np.stack([flat % nx, (flat // nx) % ny, flat // (nx * ny)], axis=1)
        p = np.asarray(origin, np.float64) + float(voxel) * index
        k = nearest[flat]
        tri = t[k]
        closest, feature = _closest_feature(p, v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]])
        at_corner = corner[tri[np.arange(len(k)), np.minimum(feature, 2)]]
        on_edge = edge[edge_of[k, np.clip(feature - 3, 0, 2)]]
        normal = np.where((feature < 3)[:, None], at_corner, np.where((feature < 6)[:, None], on_edge, face[k]))
        out[flat] = np.where(np.einsum("ij,ij->i", p - closest, normal) < 0.0, -1.0, 1.0)
    return out


def as_rows(points) -> tuple:
    """(float32 (N, 3) rows, the leading shape to give back, which rows are finite)."""
    p = np.asarray(points, F32)
    shape = p.shape[:-1]
    rows = p.reshape(-1, 3)
    finite = np.isfinite(rows).all(axis=1)
    return np.where(finite[:, None], rows, F32(0.0)), shape, finite


def _trilinear(sdf: SignedDistanceField, p: np.ndarray) -> tuple:
    """(distance (N,), gradient (N, 3)) of the trilinear interpolant at rows ``p`` (float32),
    each clamped into the grid first, and (N, 3) how far beyond the grid each row is along
    each axis (0 inside). The same operations in the same order as sim_sdf_sample_local."""
    size = np.array(sdf.resolution)
    g = (p - sdf.origin) * sdf.inverse_voxel
    clamped = np.clip(g, F32(0.0), (size - 1).astype(F32))
    cell = np.minimum(np.floor(clamped).astype(np.int64), size - 2)
    f = clamped - cell.astype(F32)
    nx, nxy = size[0], size[0] * size[1]
    flat = sdf.distances.reshape(-1)
    base = (cell[:, 2] * size[1] + cell[:, 1]) * nx + cell[:, 0]
    c000, c100, c010, c110 = flat[base], flat[base + 1], flat[base + nx], flat[base + nx + 1]
    c001, c101, c011, c111 = flat[base + nxy], flat[base + nxy + 1], flat[base + nxy + nx], flat[base + nxy + nx + 1]
    fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
    c00, c10 = c000 + fx * (c100 - c000), c010 + fx * (c110 - c010)
    c01, c11 = c001 + fx * (c101 - c001), c011 + fx * (c111 - c011)
    c0, c1 = c00 + fy * (c10 - c00), c01 + fy * (c11 - c01)
    distance = c0 + fz * (c1 - c0)
    dx0 = (c100 - c000) + fy * ((c110 - c010) - (c100 - c000))
    dx1 = (c101 - c001) + fy * ((c111 - c011) - (c101 - c001))
    gradient = np.stack([dx0 + fz * (dx1 - dx0), (c10 - c00) + fz * ((c11 - c01) - (c10 - c00)), c1 - c0], axis=1)
    return distance, gradient * sdf.inverse_voxel, (g - clamped) * F32(sdf.voxel)


def sample(sdf: SignedDistanceField, points) -> tuple:
    """(distance (...,), gradient (..., 3)) at ``points`` (..., 3), float32: the trilinear
    interpolant of the nodes and its gradient (not unit: ~1 near the surface, less where the
    field folds). Beyond the grid the point is clamped onto it and its distance to the grid
    added, so far points read far outside and their gradient points away from the grid (along
    the axes it is beyond; the interpolant's along the others). A non-finite point reads
    +inf with a zero gradient: nothing collides with it."""
    p, shape, finite = as_rows(points)
    distance, gradient, beyond = _trilinear(sdf, p)
    out = np.sqrt(beyond[:, 0] * beyond[:, 0] + beyond[:, 1] * beyond[:, 1] + beyond[:, 2] * beyond[:, 2])
    outside = beyond != 0.0
    share = beyond / np.where(out > 0.0, out, F32(1.0))[:, None]
    gradient = np.where(outside, share, gradient)
    distance = np.where(finite, distance + out, F32(np.inf))
    gradient = np.where(finite[:, None], gradient, F32(0.0))
    return distance.reshape(shape).astype(F32), gradient.reshape(shape + (3,)).astype(F32)


def sample_transformed(sdf: SignedDistanceField, world_to_local, points) -> tuple:
    """sample for a field built in a mesh's local space, at world ``points``: (world distance,
    world gradient). The gradient is the local one through the matrix's transpose (chain rule),
    and the distance the local one divided by how much the matrix stretches the local unit
    normal (|M^T n|): exact for rigid motion and uniform scale; with a non-uniform scale it is
    the distance to the tangent plane of the surface (exact near a flat patch, off by the
    scale ratio's share of the curvature elsewhere). The gradient is divided alike, so its
    length stays what the field's is."""
    m = np.asarray(world_to_local, F32)
    linear, shift = m[:3, :3], m[:3, 3]
    p, shape, finite = as_rows(points)
    local = p @ linear.T + shift
    distance, gradient = sample(sdf, np.where(finite[:, None], local, F32(np.nan)))
    world = gradient @ linear
    stretched = safe_normalize(gradient, UP) @ linear
    stretch = np.sqrt(np.einsum("ij,ij->i", stretched, stretched))
    ok = stretch > F32(1e-12)
    scale = np.where(ok, F32(1.0) / np.where(ok, stretch, F32(1.0)), F32(1.0))
    return (distance * scale).reshape(shape).astype(F32), (world * scale[:, None]).reshape(shape + (3,)).astype(F32)


def contact(x, x_prev, distance, gradient, radius: float, friction: float) -> np.ndarray:
    """Positions after the contact of rows ``x`` (N, 3) whose ``distance`` to a surface is
    below ``radius``: pushed along the unit ``gradient`` (UP where it has none) to ``radius``,
    then friction, position based (Macklin et al. 2014, "Unified particle physics", 6.1): the
    tangential part of the step x - x_prev as seen from the surface is removed entirely when it
    is shorter than friction * depth (static), else shortened by friction * depth (kinetic).
    x moves, x_prev does not: the Verlet velocity x - x_prev loses the same tangential share
    (a point resting on a slope stays where it was; friction 0 leaves a pure normal push)."""
    hit = distance < F32(radius)
    depth = np.where(hit, F32(radius) - distance, F32(0.0))
    normal = safe_normalize(gradient, UP)
    pushed = x + normal * depth[:, None]
    step = pushed - x_prev
    tangent = step - np.einsum("ij,ij->i", step, normal)[:, None] * normal
    slide = np.sqrt(np.einsum("ij,ij->i", tangent, tangent))
    limit = F32(friction) * depth
    kinetic = slide > limit
    share = np.where(kinetic, limit / np.where(kinetic, slide, F32(1.0)), F32(1.0))
    moved = pushed - tangent * share[:, None]
    return np.where(hit[:, None], moved, x).astype(F32)


def collide_sdf(x, x_prev, sdf: SignedDistanceField, radius: float, friction: float, world_to_local=None) -> tuple:
    """(x, x_prev) for points (..., 3) after colliding with the field (in world space, or in
    the local space ``world_to_local`` maps to): contact for those within ``radius`` of the
    surface, then again for those the field still reads within it (up to PUSHES times: one
    step along the interpolated gradient from deep inside can end short of the surface where
    the nearest facet changes on the way, by up to a voxel's share of the curvature). x_prev
    comes back as it was (the friction moves x). For a collider that moved over the step, pass
    x_prev carried along with it (moved_with) so friction sees the step relative to the
    surface, and keep your own x_prev."""
    check_contact(radius, friction)
    p = np.array(x, F32).reshape(-1, 3)                       # a non-finite point reads +inf: left as it is
    q = np.asarray(x_prev, F32).reshape(-1, 3)
    active = np.arange(len(p))
    for _ in range(PUSHES):
        if world_to_local is None:
            distance, gradient = sample(sdf, p[active])
        else:
            distance, gradient = sample_transformed(sdf, world_to_local, p[active])
        hit = distance < F32(radius)
        active = active[hit]
        p[active] = contact(p[active], q[active], distance[hit], gradient[hit], radius, friction)
    return p.reshape(np.shape(x)), np.asarray(x_prev, F32)


def check_contact(radius: float, friction: float) -> None:
    """SimError unless the collision radius (or margin) and the friction are usable."""
    if not (np.isfinite(radius) and 0.0 <= radius <= MAX_COORDINATE):
        raise SimError(f"a collision radius must be finite and in 0..{MAX_COORDINATE:g} scene units, got {radius!r}")
    if not (np.isfinite(friction) and friction >= 0.0):
        raise SimError(f"a collision's friction must be finite and >= 0, got {friction!r}")


def moved_with(points, world_to_local_before, world_to_local_after) -> np.ndarray:
    """``points`` (..., 3) carried along with a rigid collider from its pose before to its pose
    after (local = before @ p, then back to world through after's inverse): x_prev as the
    collider sees it, for friction against a moving surface."""
    before = np.asarray(world_to_local_before, np.float64)
    carried = np.linalg.solve(np.asarray(world_to_local_after, np.float64), before)
    p = np.asarray(points, np.float64)
    return (p @ carried[:3, :3].T + carried[:3, 3]).astype(F32)


def gpu_record(sdf: SignedDistanceField, world_to_local) -> np.ndarray:
    """One field as sdf.glsl reads it from the float storage buffer (records back to back,
    each starting where the last ends; sim_sdf_next): GPU_HEADER_FLOATS floats -- the
    world-to-local matrix's first three rows (12, row-major), origin (3), voxel, 1 / voxel,
    nx, ny, nz (uint bits) -- then the distances, x fastest."""
    m = np.asarray(world_to_local, np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise SimError(f"a collider field's world-to-local matrix must be a finite 4x4, got {m.shape}")
    head = np.zeros(GPU_HEADER_FLOATS, F32)
    head[:12] = m[:3].reshape(-1)
    head[12:15], head[15], head[16] = sdf.origin, F32(sdf.voxel), sdf.inverse_voxel
    head[17:20] = np.array(sdf.resolution, np.uint32).view(F32)
    return np.concatenate([head, sdf.distances.reshape(-1).astype(F32)])
