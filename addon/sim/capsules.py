"""Two-radius capsules (cone-spheres, as TressFX 4.1's capsule colliders have them): a sphere of
radius r0 about a and one of radius r1 about b, joined by the cone tangent to both -- their
convex hull. A sphere is a capsule with a == b and r0 == r1. Rows (C, 8): ax ay az r0 bx by bz
r1, the two vec4s sdf.glsl's sim_capsule_* read.

The distance is exact, inside and out, where TressFX's own test interpolates the radius along
the axis (an approximation off by the cone's slope). In the plane of the axis and the point,
with x along the axis from a and y from it, the cone's side is the line tangent to both
circles, at sin(alpha) = (r0 - r1) / |b - a| to the axis, and the lines through the centres
along its normal (sin(alpha), cos(alpha)) split the plane into a's cap, the side and b's cap
(Quilez's round cone). Where one sphere holds the other (|r0 - r1| >= |b - a|) the shape is the
bigger sphere. float32 in the GLSL's operation order (capsule_distance), float64 for fitting."""
from __future__ import annotations

import math

import numpy as np

from .frames import EPS, any_perpendicular
from .params import MAX_COORDINATE, SimError
from .sdf import UP, check_contact, contact

F32 = np.float32
END_SLICE = 0.125       # fit_capsule: the share of the length at each end whose widest point sets its radius


def _unit(v: np.ndarray, fallback) -> np.ndarray:
    """v / |v| per row in v's own dtype, ``fallback`` where |v| <= frames.EPS or is not finite:
    frames.safe_normalize's operations (sim_normalize in the GLSL), float64 kept for fitting."""
    length = np.sqrt(np.einsum("...i,...i->...", v, v))
    ok = np.isfinite(length) & (length > EPS)
    out = v / np.where(ok, length, v.dtype.type(1.0))[..., None]
    return np.where(ok[..., None], out, np.broadcast_to(np.asarray(fallback, v.dtype), v.shape))


def round_cone(p, a, b, r0, r1, dtype=F32) -> tuple:
    """(signed distance (N,), outward unit normal (N, 3)) from rows ``p`` to the cone-sphere,
    in ``dtype``. Where the direction is undefined the normal is out of a's end at a's centre,
    out of b's end at b's, a perpendicular of the axis on the axis, +z at the centre of a lone
    sphere (no NaN)."""
    p, a, b = (np.asarray(x, dtype) for x in (p, a, b))
    r0, r1 = dtype(max(float(r0), 0.0)), dtype(max(float(r1), 0.0))
    ab = b - a
    length = np.sqrt(dtype(ab @ ab))
    if not length > abs(r0 - r1):
        centre, radius = (a, r0) if r0 >= r1 else (b, r1)
        d = p - centre
        return (np.sqrt(np.einsum("ij,ij->i", d, d)) - radius).astype(dtype), _unit(d, UP).astype(dtype)
    axis = ab / length
    sin = (r0 - r1) / length
    cos = np.sqrt(np.maximum(dtype(1.0) - sin * sin, dtype(0.0)))
    ap, bp = p - a, p - b
    x = ap @ axis
    radial = ap - x[:, None] * axis
    y = np.sqrt(np.einsum("ij,ij->i", radial, radial))
    along = x * cos - y * sin                        # position along the side line, from a's tangent point
    d_a = np.sqrt(np.einsum("ij,ij->i", ap, ap)) - r0
    d_b = np.sqrt(np.einsum("ij,ij->i", bp, bp)) - r1
    d_side = x * sin + y * cos - r0
    at_a, at_b = along < 0.0, along > length * cos
    distance = np.where(at_a, d_a, np.where(at_b, d_b, d_side))
    out = _unit(radial, any_perpendicular(axis[None].astype(F32))[0])
    n_side = sin * axis + cos * out
    n_a, n_b = _unit(ap, -axis), _unit(bp, axis)
    normal = np.where(at_a[:, None], n_a, np.where(at_b[:, None], n_b, n_side))
    return distance.astype(dtype), normal.astype(dtype)


def capsule_distance(points, a, b, r0: float, r1: float) -> tuple:
    """(signed distance (N,), outward unit normal (N, 3)) float32 from points (N, 3) to the
    cone-sphere with sphere (a, r0) and (b, r1); negative inside."""
    p = np.asarray(points, F32).reshape(-1, 3)
    return round_cone(p, a, b, r0, r1, F32)


def checked_rows(rows) -> np.ndarray:
    """(C, 8) float32 capsule rows, or SimError: finite, centres within +-MAX_COORDINATE,
    radii in 0..MAX_COORDINATE."""
    r = np.asarray(rows, np.float64)
    if r.ndim != 2 or r.shape[1] != 8:
        raise SimError(f"capsule rows must be (C, 8): ax ay az r0 bx by bz r1, got {r.shape}")
    radii = r[:, [3, 7]]
    if not np.isfinite(r).all() or np.abs(r).max(initial=0.0) > MAX_COORDINATE or (radii < 0).any():
        raise SimError(f"capsules need finite centres within +-{MAX_COORDINATE:g} and radii in "
                       f"0..{MAX_COORDINATE:g} scene units")
    return r.astype(F32)


def collide_capsules(x, x_prev, rows, friction: float, margin: float = 0.0) -> tuple:
    """(x, x_prev) for points (..., 3) after each capsule in turn (rows (C, 8), in order, each
    seeing the last one's result as sim_capsule_collide's loop does): the points closer than
    ``margin`` to a capsule's surface pushed out to it along its normal, with sdf.contact's
    friction. x_prev comes back as it was."""
    check_contact(margin, friction)
    capsules = checked_rows(rows)
    p = np.asarray(x, F32).reshape(-1, 3)                     # a non-finite point is never within: left as it is
    q = np.asarray(x_prev, F32).reshape(-1, 3)
    for row in capsules:
        distance, normal = capsule_distance(p, row[0:3], row[4:7], row[3], row[7])
        p = contact(p, q, distance, normal, margin, friction)
    return p.reshape(np.shape(x)), np.asarray(x_prev, F32)


def _end_radii(t: np.ndarray, radial: np.ndarray, low: float, high: float) -> tuple:
    """(r0, r1): the radius at each end of the extent ``low``..``high`` along the axis, on the
    line through the widest point of the first and of the last END_SLICE of it (a cone's
    flanks give its end radii, where the widest point of each end slice alone would give the
    slice's wide side)."""
    slice_ = END_SLICE * (high - low)
    points = []
    for near in (t <= low + slice_, t >= high - slice_):
        k = np.flatnonzero(near)[int(np.argmax(radial[near]))]
        points.append((float(t[k]), float(radial[k])))
    (t0, r0), (t1, r1) = points
    slope = (r1 - r0) / (t1 - t0) if t1 - t0 > 1e-12 * max(high - low, 1e-30) else 0.0
    return max(r0 + slope * (low - t0), 0.0), max(r0 + slope * (high - t0), 0.0)


def _volume(a, b, r0: float, r1: float) -> float:
    """The cone-sphere's volume, near enough to compare fits: the frustum between the centres
    and the two balls."""
    length = float(np.linalg.norm(np.asarray(b) - np.asarray(a)))
    return math.pi * (length * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0 + 2.0 * (r0 ** 3 + r1 ** 3) / 3.0)


def fit_capsule(points) -> tuple:
    """(a (3,), r0, b (3,), r1) float64: a cone-sphere around ``points`` (M, 3) along their
    principal axis, its end radii from the widest points near each end (_end_radii). Each
    end's sphere goes at the end, half its radius in or its radius in (the caps then reach
    the extreme points), and both radii grow by the most any point is still outside, which
    encloses every point (growing both radii by e grows the hull of the two balls by e
    everywhere); the enclosing sphere about the middle of the extent is a candidate too. The
    smallest by volume wins."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if not len(p) or not np.isfinite(p).all():
        raise SimError(f"fitting a capsule needs at least one point, all finite; got {len(p)} points")
    centre = p.mean(axis=0)
    offset = p - centre
    axis = np.linalg.eigh(offset.T @ offset)[1][:, -1]
    t = offset @ axis
    low, high = float(t.min()), float(t.max())
    r0, r1 = _end_radii(t, np.linalg.norm(offset - t[:, None] * axis, axis=1), low, high)
    middle = centre + 0.5 * (low + high) * axis
    ball = float(np.linalg.norm(p - middle, axis=1).max())
    best = (_volume(middle, middle, ball, ball), middle, ball, middle, ball)
    for inset0 in (0.0, 0.5, 1.0):
        for inset1 in (0.0, 0.5, 1.0):
            t0, t1 = low + inset0 * r0, high - inset1 * r1
            if t1 <= t0:
                continue
            a, b = centre + t0 * axis, centre + t1 * axis
            grow = max(float(round_cone(p, a, b, r0, r1, np.float64)[0].max()), 0.0)
            volume = _volume(a, b, r0 + grow, r1 + grow)
            if volume < best[0]:
                best = (volume, a, r0 + grow, b, r1 + grow)
    return best[1:]
