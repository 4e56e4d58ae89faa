"""Strands resampled to one vertex count, and the error that cost.

TressFX simulates every strand with the same power-of-two vertex count (4 to 64: a work
group of 64 threads holds whole strands), and Blender hair has any count. Each strand
that does not already have N points gets N points spaced evenly by arc length along its
polyline (``smooth``: on the uniform Catmull-Rom spline through its points, Blender's own
evaluation of hair curves, with its end points doubled as Blender does), root and tip
kept bit for bit; strands that have N points already are kept as they are.

The deviation reported bounds the Hausdorff distance between each strand's polyline and
the polyline written: both are parametrised by their normalised arc length (the new one
piecewise linearly between its vertices), their difference is then piecewise linear
between the two sets of breakpoints, so its largest length is at a vertex of either.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .curve_eval import catmull_rom
from .strands import HairError, StrandSet

VERTEX_COUNTS = (4, 8, 16, 32, 64)
DEFAULT_TOLERANCE = 0.01   # deviation, as a share of the strand's length, a strand is counted above


def check_vertex_count(count: int, where: str = "--vertices") -> int:
    if count not in VERTEX_COUNTS:
        raise HairError(f"vertices per strand must be 4, 8, 16, 32 or 64 (TressFX simulates strands of "
                        f"a power of two vertices, up to its 64-thread group), got {count}", where)
    return int(count)


def default_vertex_count(strands: StrandSet) -> int:
    """The smallest allowed count at or above the median points per strand (64 at most)."""
    if not strands.strand_count:
        return VERTEX_COUNTS[0]
    median = float(np.median(strands.points_per_strand))
    return next((n for n in VERTEX_COUNTS if n >= median), VERTEX_COUNTS[-1])


@dataclass
class Resampled:
    """The resampled strands and what it cost: deviations in the strands' units (and as a
    share of the strand's length); ``reduced``: strands that had more points than N."""

    strands: StrandSet
    vertices: int
    changed: int = 0
    reduced: int = 0
    max_deviation: float = 0.0
    max_fraction: float = 0.0
    reduced_max_deviation: float = 0.0
    tolerance: float = DEFAULT_TOLERANCE
    over_tolerance: int = 0
    smooth: bool = False

    def as_dict(self) -> dict:
        return {"vertices": self.vertices, "strands": self.strands.strand_count, "resampled": self.changed,
                "reduced": self.reduced, "max_deviation": self.max_deviation,
                "max_deviation_fraction": self.max_fraction, "reduced_max_deviation": self.reduced_max_deviation,
                "tolerance_fraction": self.tolerance, "over_tolerance": self.over_tolerance,
                "smooth": self.smooth}

    def summary(self, unit: str = "") -> str:
        """One line for the user: what moved, by how much, what lost detail."""
        if not self.changed:
            return f"{self.strands.strand_count} strands of {self.vertices} vertices written as they are"
        text = (f"{self.changed} of {self.strands.strand_count} strands resampled to {self.vertices} vertices"
                f"{' (smooth)' if self.smooth else ''}: largest deviation {self.max_deviation:.4g}{unit} "
                f"({100 * self.max_fraction:.3g}% of its strand's length), {self.over_tolerance} above "
                f"{100 * self.tolerance:.3g}%")
        if self.reduced:
            text += (f"; {self.reduced} had more points than {self.vertices} and lost detail "
                     f"(up to {self.reduced_max_deviation:.4g}{unit})")
        return text


def resample(strands: StrandSet, vertices: int, smooth: bool = False,
             tolerance: float = DEFAULT_TOLERANCE) -> Resampled:
    """``strands`` with ``vertices`` points each (see the module docstring)."""
    check_vertex_count(vertices, "vertices")
    if not (np.isfinite(tolerance) and tolerance >= 0.0):
        raise HairError(f"the tolerance must be a finite share >= 0, got {tolerance}", "--tolerance")
    counts = strands.points_per_strand
    moved = np.flatnonzero(counts != vertices)
    if not len(moved):
        return Resampled(strands, vertices, tolerance=tolerance, smooth=smooth)
    strands.validate()   # (hair kept as it is is validated by its writer)
    sub = strands.select(moved)
    points, arrays, deviation, length = _resample_all(sub, vertices, smooth)
    fraction = deviation / np.maximum(length, 1e-30)
    out = _merged(strands, moved, vertices, points, arrays)
    reduced = counts[moved] > vertices
    return Resampled(out, vertices, changed=len(moved), reduced=int(reduced.sum()),
                     max_deviation=float(deviation.max()), max_fraction=float(fraction.max()),
                     reduced_max_deviation=float(deviation[reduced].max()) if reduced.any() else 0.0,
                     tolerance=tolerance, over_tolerance=int((fraction > tolerance).sum()), smooth=smooth)


def _arc(sub: StrandSet) -> tuple:
    """(cumulative arc length over all points, each strand's start value and length, segment
    lengths): one running sum whose segments across strand ends are zero."""
    p = sub.points.astype(np.float64)
    seg = np.zeros(len(p))
    seg[:-1] = np.linalg.norm(p[1:] - p[:-1], axis=1)
    seg[sub.offsets[1:] - 1] = 0.0
    cum = np.zeros(len(p))
    np.cumsum(seg[:-1], out=cum[1:])
    start = cum[sub.offsets[:-1]]
    return p, cum, start, cum[sub.offsets[1:] - 1] - start, seg


def _resample_all(sub: StrandSet, n: int, smooth: bool) -> tuple:
    """(points (S, n, 3), per-point arrays (S, n, ...), each strand's deviation, its length)."""
    p, cum, start, length, seg = _arc(sub)
    first, last = sub.offsets[:-1, None], sub.offsets[1:, None] - 1
    target = start[:, None] + length[:, None] * np.linspace(0.0, 1.0, n)[None, :]
    j = np.clip(np.searchsorted(cum, target, side="right") - 1, first, last - 1)
    f = np.clip(np.divide(target - cum[j], seg[j], out=np.zeros_like(target), where=seg[j] > 0.0), 0.0, 1.0)
    linear = p[j] + f[..., None] * (p[j + 1] - p[j])
    q = catmull_rom(p, j, f, first, last) if smooth else linear
    q[:, 0], q[:, -1] = p[first[:, 0]], p[last[:, 0]]
    arrays = {}
    for key in ("thickness", "transparency", "color", "uv"):
        value = getattr(sub, key)
        if value is not None:
            v = value.astype(np.float64)
            w = f if v.ndim == 1 else f[..., None]
            arrays[key] = v[j] + w * (v[j + 1] - v[j])
    at_new = np.linalg.norm(q - linear, axis=2).max(axis=1)
    at_old = _old_point_deviation(sub, p, cum, start, length, q)
    return q, arrays, np.maximum(at_new, at_old), length


def _old_point_deviation(sub: StrandSet, p, cum, start, length, q) -> np.ndarray:
    """Per strand, the largest distance of an old point from the new polyline at the same
    normalised arc length (the bound of the module docstring at the old vertices)."""
    n = q.shape[1]
    strand = sub.strand_of_point()
    u = np.divide(cum - start[strand], length[strand], out=np.zeros_like(cum), where=length[strand] > 0.0)
    x = np.clip(u, 0.0, 1.0) * (n - 1)
    k = np.minimum(x.astype(np.int64), n - 2)
    g = (x - k)[:, None]
    on_new = q[strand, k] + g * (q[strand, k + 1] - q[strand, k])
    gap = np.linalg.norm(p - on_new, axis=1)
    return np.maximum.reduceat(gap, sub.offsets[:-1])


def _merged(strands: StrandSet, moved: np.ndarray, n: int, points: np.ndarray, arrays: dict) -> StrandSet:
    """Every strand with n points: the resampled ones in their places, the others as they were."""
    count = strands.strand_count
    kept = np.setdiff1d(np.arange(count), moved, assume_unique=True)
    kept_points = strands.point_indices(kept)
    out_points = np.empty((count, n, 3), np.float32)
    out_points[moved] = points
    out_points[kept] = strands.points[kept_points].reshape(-1, n, 3)
    extra = {}
    for key, value in arrays.items():
        full = np.empty((count, n) + value.shape[2:], np.float32)
        full[moved] = value
        full[kept] = getattr(strands, key)[kept_points].reshape((-1, n) + value.shape[2:])
        extra[key] = full.reshape((-1,) + value.shape[2:])
    return StrandSet.from_counts(out_points.reshape(-1, 3), n, name=strands.name, meta=dict(strands.meta), **extra)
