"""Hair curves as Blender evaluates them, on the CPU (no bpy): the uniform Catmull-Rom spline
through each strand's points with its ends doubled (Blender's curve_catmull_rom.cc), each
control segment cut into ``resolution`` pieces, so a strand of n points becomes
(n − 1) × resolution + 1 points. What ``export --evaluated-curves`` writes; the overlay
evaluates the same spline on the GPU (gpu_shaders/raster/curve_pieces.glsl). Bézier curves by
their handles, the form the overlay and headless frames draw them in."""
from __future__ import annotations

import numpy as np

from .strands import HairError, StrandSet


def catmull_rom(p: np.ndarray, j: np.ndarray, f: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """Points on segment j (from point j to j + 1) at parameter f, with the neighbours clamped
    to each strand's ``first`` and ``last`` points (the doubled ends)."""
    p0, p1, p2, p3 = (p[np.maximum(j - 1, first)], p[j], p[j + 1], p[np.minimum(j + 2, last)])
    t = f[..., None]
    s = 1.0 - t
    return 0.5 * (p0 * (-t * s * s) + p1 * (2.0 + t * t * (3.0 * t - 5.0))
                  + p2 * (2.0 + s * s * (3.0 * s - 5.0)) + p3 * (-s * t * t))


def _resolutions(strands: StrandSet, resolution) -> np.ndarray:
    """``resolution`` (one for all, or one per strand, as Blender's curve attribute) per strand."""
    res = np.broadcast_to(np.asarray(resolution, np.int64), (strands.strand_count,))
    if len(res) and not ((res >= 1) & (res <= 1024)).all():
        raise HairError(f"a curve resolution must be 1..1024, got {int(res[(res < 1) | (res > 1024)][0])}")
    return res


def _local(new_counts: np.ndarray):
    """For every new point: its strand and its index along it."""
    strand = np.repeat(np.arange(len(new_counts)), new_counts)
    local = np.arange(int(new_counts.sum())) - np.repeat(np.cumsum(new_counts) - new_counts, new_counts)
    return strand, local


def _pieces(strands: StrandSet, resolution):
    """Each strand cut into its ``resolution`` pieces per control segment: the new point counts
    (n − 1) × resolution + 1, and for every new point its segment j and parameter f on it."""
    strands.validate()
    res = _resolutions(strands, resolution)
    new_counts = (strands.points_per_strand - 1) * res + 1
    strand, local = _local(new_counts)
    first, last = strands.offsets[:-1][strand], strands.offsets[1:][strand] - 1
    r = res[strand]
    j = np.minimum(first + local // r, last - 1)
    f = np.where(first + local // r > last - 1, 1.0, (local % r) / r)
    return new_counts, j, f, first, last


def _mixed(strands: StrandSet, points: np.ndarray, new_counts, index: np.ndarray, weight: np.ndarray) -> StrandSet:
    """The evaluated strands: ``points``, every per-point array mixed as Blender interpolates
    attributes to evaluated points (new point i: Σ_k weight[i, k] × value[index[i, k]]),
    tangents recomputed."""
    extra = {}
    for key in ("thickness", "transparency", "color", "uv"):
        value = getattr(strands, key)
        if value is not None:
            v = value.astype(np.float64)[index]
            extra[key] = np.einsum("ik,ik...->i...", weight, v)
    meta = {k: v for k, v in strands.meta.items() if k != "curve"}
    return StrandSet.from_counts(points, new_counts, name=strands.name, meta=meta, **extra)


def _linear(strands: StrandSet, points: np.ndarray, new_counts, j, f) -> StrandSet:
    """Per-point arrays interpolated linearly along each segment (Catmull-Rom and Bézier)."""
    return _mixed(strands, points, new_counts, np.stack([j, j + 1], axis=1), np.stack([1.0 - f, f], axis=1))


def evaluated(strands: StrandSet, resolution) -> StrandSet:
    """``strands`` evaluated as Catmull-Rom curves of ``resolution`` pieces per segment."""
    new_counts, j, f, first, last = _pieces(strands, resolution)
    points = catmull_rom(strands.points.astype(np.float64), j, f, first, last)
    return _linear(strands, points, new_counts, j, f)


def bezier_evaluated(strands: StrandSet, left: np.ndarray, right: np.ndarray, resolution) -> StrandSet:
    """``strands`` evaluated as Bézier curves of ``resolution`` pieces per segment: segment j
    is the cubic from point j (its ``right`` handle) to point j + 1 (its ``left`` handle), at
    uniform parameter steps as Blender's curve_bezier.cc evaluates it. (Blender draws a segment
    whose two handles are both of type Vector as one straight piece; its cubic is that line.)"""
    if left.shape != strands.points.shape or right.shape != strands.points.shape:
        raise HairError(f"Bézier handles of {len(left)} and {len(right)} points for {strands.point_count} points")
    new_counts, j, f, _, _ = _pieces(strands, resolution)
    p = strands.points.astype(np.float64)
    t = f[:, None]
    s = 1.0 - t
    points = (p[j] * (s * s * s) + right[j].astype(np.float64) * (3.0 * s * s * t)
              + left[j + 1].astype(np.float64) * (3.0 * s * t * t) + p[j + 1] * (t * t * t))
    return _linear(strands, points, new_counts, j, f)


def _knot_vectors(n: np.ndarray, order: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """Blender's knot vector of each open curve (calculate_knots in curve_nurbs.cc), (S, W) with
    W the longest n + order: knot modes 0 Normal (0, 1, 2, …), 1 Endpoint (the ends repeated
    order times, so the curve meets its end points), 2 Bézier and 3 Endpoint Bézier (inner knots
    repeated order − 1 times). A row past its curve's n + order knots holds its last knot."""
    bezier, endpoint = (mode == 2) | (mode == 3), (mode == 1) | (mode == 3)
    repeat = np.where(bezier, order - 1, 1)[:, None]
    head = np.where(endpoint, order, np.where(bezier, np.minimum(2, order - 1), 1))[:, None]
    tail = np.where(endpoint, order, 0)[:, None]
    size = (n + order)[:, None]
    body = size - tail
    i = np.arange(int(size.max()))[None, :]
    counted = lambda k: np.where(k < head, 0, 1 + (k - head) // repeat)  # noqa: E731
    knots = np.where(i < body, counted(i), counted(body) + counted(np.maximum(i - body, 0)))
    return np.minimum(knots, np.take_along_axis(knots, size - 1, axis=1)).astype(np.float64)


def _nurbs_basis(u, span, knot, degree, width: int) -> np.ndarray:
    """The B-spline basis (E, width) at parameters u over knot span ``span`` (of points
    span − degree … span; ``knot(i)``: each point's knot i), by the Cox–de Boor triangle
    (The NURBS Book, A2.2); columns past a curve's order are zero."""
    basis = np.zeros((len(u), width))
    basis[:, 0] = 1.0
    for j in range(1, width):
        live = j <= degree
        saved = np.zeros(len(u))
        for r in range(j):
            left = u - knot(span + 1 - j + r)
            right = knot(span + 1 + r) - u
            temp = np.where(live, basis[:, r] / np.maximum(right + left, 1e-12), 0.0)
            basis[:, r] = np.where(live, saved + right * temp, basis[:, r])
            saved = left * temp
        basis[:, j] = np.where(live, saved, 0.0)
    return basis


def nurbs_evaluated(strands: StrandSet, resolution, order, knots_mode, weights=None,
                    per_span: bool = True) -> StrandSet:
    """``strands`` evaluated as open NURBS curves as Blender's curve_nurbs.cc evaluates them:
    per strand its ``order`` (2–10) and ``knots_mode`` (0–3, _knot_vectors), per point its
    ``weight`` (rational; None: all 1). ``per_span`` (Blender 4.5 on): ``resolution`` points
    across each knot span of non-zero width and one at the end; else (before 4.5)
    ``resolution`` × (n − 1) points at even steps over the knot range: the same curve. Every
    per-point array is mixed by the same weights. A strand Blender cannot evaluate (fewer
    points than its order; Bézier knots and no more points than the order) keeps its points."""
    strands.validate()
    res = _resolutions(strands, resolution)
    n = strands.points_per_strand.astype(np.int64)
    order = np.broadcast_to(np.asarray(order, np.int64), n.shape)
    mode = np.broadcast_to(np.asarray(knots_mode, np.int64), n.shape)
    if len(n) and not (((order >= 2) & (order <= 10)).all() and ((mode >= 0) & (mode <= 3)).all()):
        raise HairError("a NURBS order must be 2..10 and its knots mode 0..3")
    if not len(n):
        return strands
    degree = order - 1
    knots = _knot_vectors(n, order, mode)
    width = knots.shape[1]
    s_index = np.arange(width - 1)[None, :]
    breaks = (knots[:, 1:] > knots[:, :-1]) & (s_index >= degree[:, None]) & (s_index < n[:, None])
    spans = breaks.sum(axis=1)
    valid = (n >= order) & ~((mode == 2) & (n <= order)) & (spans > 0)
    break_strand, break_span = np.nonzero(breaks & valid[:, None])
    first_break = np.cumsum(spans * valid) - spans * valid
    if per_span:
        evaluated_n = np.where(valid, res * spans + 1, n)
    else:
        evaluated_n = np.where(valid, res * (n - 1), n)
    strand, local = _local(evaluated_n)
    ok = valid[strand]
    at = lambda s_, i: knots[s_, np.clip(i, 0, width - 1)]  # noqa: E731
    if per_span:
        which = np.minimum(local // res[strand], np.maximum(spans[strand] - 1, 0))
        span = break_span[np.where(ok, first_break[strand] + which, 0)] if len(break_span) else np.zeros_like(local)
        f = (local - which * res[strand]) / res[strand]
        u = at(strand, span) + (at(strand, span + 1) - at(strand, span)) * f
    else:
        start, stop = at(strand, degree[strand]), at(strand, n[strand])
        u = start + (stop - start) * local / np.maximum(evaluated_n[strand] - 1, 1)
        offset = float(knots.max()) + 1.0
        keys = knots[break_strand, break_span] + break_strand * offset
        found = np.searchsorted(keys, u + strand * offset, side="right") - 1 - first_break[strand]
        which = np.clip(found, 0, np.maximum(spans[strand] - 1, 0))
        span = break_span[np.where(ok, first_break[strand] + which, 0)] if len(break_span) else np.zeros_like(local)
    d = degree[strand]
    basis = _nurbs_basis(u, span, lambda i: at(strand, i), d, int(order.max()))
    first = strands.offsets[:-1][strand]
    base = np.where(ok, first + span - d, first + np.minimum(local, n[strand] - 1))
    basis = np.where(ok[:, None], basis, np.eye(1, basis.shape[1]))
    index = np.minimum(base[:, None] + np.arange(basis.shape[1]), strands.point_count - 1)
    w = np.ones(strands.point_count) if weights is None else np.asarray(weights, np.float64)
    mix = basis * w[index]
    mix /= np.maximum(mix.sum(axis=1, keepdims=True), 1e-12)
    points = np.einsum("ik,ikc->ic", mix, strands.points.astype(np.float64)[index])
    return _mixed(strands, points, evaluated_n, index, mix)
