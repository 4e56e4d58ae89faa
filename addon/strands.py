"""StrandSet: the one in-memory hair model.

Every reader produces one and every writer and renderer consumes one, so the
validation rules live here and nowhere else. Points are world-space float32;
strand ``i`` is ``points[offsets[i]:offsets[i + 1]]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

PER_POINT_ARRAYS = ("thickness", "transparency", "color", "tangents")
DEFAULT_HAIR_COLOR = (0.28, 0.17, 0.09)   # linear RGB of hair that says no colour (renderer, groom, demo)
DEFAULT_STRAND_DIAMETER = 2e-4            # metres, of hair that says no thickness (renderer, .hair header)
_WIDTHS = {"thickness": 1, "transparency": 1, "color": 3, "tangents": 3}


class HairError(ValueError):
    """Bad hair data or a bad hair file: says what is wrong and where.

    ``path`` is the file the problem was found in, when there is one; the CLI
    prints ``error: <path>: <message>``.
    """

    def __init__(self, message: str, path: Optional[str] = None):
        super().__init__(message)
        self.message = message
        self.path = path

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


def _raise_not_finite(name: str, array: np.ndarray, offsets: np.ndarray) -> None:
    """Name the first non-finite point of ``array``, if it has one."""
    bad = ~np.isfinite(array.reshape(len(array), -1)).all(axis=1)
    if bad.any():
        flat = np.flatnonzero(bad)
        point = int(flat[0])
        strand = int(np.searchsorted(offsets, point, side="right") - 1)
        raise HairError(f"{name} of point {point} (strand {strand}) is not finite "
                        f"({len(flat)} bad point(s) in all)")


_BLOCK = 512            # rows viewed as one wide row
_PIECE_BYTES = 1 << 20  # what one piece of a pass reads: it stays in the core's L2 for what follows


def _pieces(array: np.ndarray, visit=None):
    """``array``'s rows in pieces of about 1 MiB, each piece's 512-row blocks
    viewed as wide rows (numpy reduces narrow rows ~25x slower), then the rows
    after the last whole block as they are. ``visit(a, b)`` runs on rows a:b
    after their piece is used, while those rows are in cache."""
    n = len(array)
    if n == 0:
        return
    rows = array.reshape(n, -1)
    whole = n - n % _BLOCK
    wide = rows[:whole].reshape(-1, rows.shape[1] * _BLOCK)
    step = max(1, _PIECE_BYTES // max(1, wide[:1].nbytes))
    for start in range(0, len(wide), step):
        piece = wide[start:start + step]
        yield piece
        if visit:
            visit(start * _BLOCK, (start + len(piece)) * _BLOCK)
    if whole < n:
        yield rows[whole:]
        if visit:
            visit(whole, n)


def _all_finite(array: np.ndarray, visit=None) -> bool:
    """True when no value is NaN or Inf, in one pass with no temporary: the
    dot product of the values with themselves has no negative term, so it is
    finite exactly when every value is (an overflow only sends the caller on
    to the exact search). It runs about 3x faster than a per-column minimum
    and maximum."""
    with np.errstate(over="ignore", invalid="ignore"):
        for piece in _pieces(np.ascontiguousarray(array), visit):
            flat = piece.reshape(-1)
            if not np.isfinite(np.dot(flat, flat)):
                return False
    return True


def column_extent(array: np.ndarray, visit=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-column (minimum, maximum) of an (N, K) or (N,) array in one pass
    over memory, each piece (see ``_pieces``) reduced twice while it is in
    cache. A NaN anywhere makes both NaN; an empty array gives zeros."""
    array = np.ascontiguousarray(array)
    shape = array.shape[1:]
    if len(array) == 0:
        zero = np.zeros(shape, array.dtype)
        return zero, zero.copy()
    k = array[0].size
    found = {np.minimum: ([], []), np.maximum: ([], [])}  # per ufunc: wide pieces' results, the tail's
    for piece in _pieces(array, visit):
        for ufunc, (wide, tail) in found.items():
            (wide if piece.shape[1] > k else tail).append(ufunc.reduce(piece, axis=0))
    extent = []
    for ufunc, (wide, tail) in found.items():
        if wide:
            tail.append(ufunc.reduce(ufunc.reduce(np.stack(wide), axis=0).reshape(_BLOCK, k), axis=0))
        extent.append(ufunc.reduce(np.stack(tail), axis=0).reshape(shape))
    return extent[0], extent[1]


@dataclass(frozen=True)
class Extents:
    """What ``StrandSet.validated_extents`` found on its way: the fewest and
    most points of a strand, and the points' per-column minimum and maximum."""

    counts: tuple[int, int]
    lo: np.ndarray
    hi: np.ndarray


@dataclass
class StrandSet:
    """Strand hair as flat numpy arrays (no bpy).

    thickness is the strand diameter (Blender radius × 2); transparency is
    1 − opacity; colour is linear RGB. Optional arrays are per point.
    """

    points: np.ndarray
    offsets: np.ndarray
    thickness: Optional[np.ndarray] = None
    transparency: Optional[np.ndarray] = None
    color: Optional[np.ndarray] = None
    tangents: Optional[np.ndarray] = None
    uv: Optional[np.ndarray] = None
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=np.float32).reshape(-1, 3)
        self.offsets = np.ascontiguousarray(self.offsets, dtype=np.int64).ravel()
        for key in PER_POINT_ARRAYS:
            value = getattr(self, key)
            if value is not None:
                shape = (-1,) if _WIDTHS[key] == 1 else (-1, _WIDTHS[key])
                setattr(self, key, np.ascontiguousarray(value, dtype=np.float32).reshape(shape))
        if self.uv is not None:
            self.uv = np.ascontiguousarray(self.uv, dtype=np.float32).reshape(-1, 2)

    @classmethod
    def from_counts(cls, points, points_per_strand, **arrays) -> "StrandSet":
        """Build from per-strand point counts (a scalar for uniform strands)."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        counts = np.asarray(points_per_strand, dtype=np.int64)
        if counts.ndim == 0:
            if counts <= 0 or len(points) % int(counts):
                raise HairError(f"{len(points)} points do not split into strands of {int(counts)}")
            counts = np.full(len(points) // int(counts), int(counts), dtype=np.int64)
        offsets = np.zeros(len(counts) + 1, dtype=np.int64)
        np.cumsum(counts, out=offsets[1:])
        return cls(points=points, offsets=offsets, **arrays)

    @property
    def strand_count(self) -> int:
        return len(self.offsets) - 1

    @property
    def point_count(self) -> int:
        return len(self.points)

    @property
    def points_per_strand(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def segments_per_strand(self) -> np.ndarray:
        return self.points_per_strand - 1

    @property
    def segment_count(self) -> int:
        return self.point_count - self.strand_count

    def strand_of_point(self) -> np.ndarray:
        """Index of the strand each point belongs to."""
        return np.repeat(np.arange(self.strand_count), self.points_per_strand)

    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        return column_extent(self.points)

    def segment_indices(self) -> np.ndarray:
        """(segments, 2) uint32 point index pairs; no segment crosses strands."""
        starts = segment_starts(self.offsets)
        return np.stack([starts, starts + 1], axis=1)

    def computed_tangents(self) -> np.ndarray:
        """Unit tangents by central differences within each strand.

        Roots and tips use their one neighbour; a zero-length difference
        falls back to the strand's root-to-tip direction, then to +Z, so the
        result is always unit length and finite.
        """
        p = self.points.astype(np.float64)
        n = len(p)
        if n == 0:
            return np.zeros((0, 3), np.float32)
        prev_idx = np.arange(n) - 1
        next_idx = np.arange(n) + 1
        roots = self.offsets[:-1]
        tips = self.offsets[1:] - 1
        prev_idx[roots] = roots
        next_idx[tips] = tips
        d = p[next_idx] - p[prev_idx]
        chord = p[tips] - p[roots]
        fallback = np.repeat(chord, self.points_per_strand, axis=0)
        d = np.where(np.linalg.norm(d, axis=1, keepdims=True) > 1e-12, d, fallback)
        length = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(length > 1e-12, d / np.maximum(length, 1e-30), [0.0, 0.0, 1.0])
        return d.astype(np.float32)

    def tangents_or_computed(self) -> np.ndarray:
        return self.tangents if self.tangents is not None else self.computed_tangents()

    def validate(self) -> "StrandSet":
        """Raise HairError on data no reader, writer or renderer can use.

        Checks: offsets start at 0, rise, and end at the point count; every
        strand has at least 2 points; per-point arrays have one row per point;
        nothing is NaN or Inf; no strand has zero total length (no direction
        to shade with). Single zero-length segments are legal: tangents and
        the renderer step over them. Each array is read once: the
        zero-length test rides on the finite test's pass over the points.
        """
        self._check(bounds=False)
        return self

    def validated_extents(self) -> Extents:
        """``validate()``, with the points' finite test done by their
        per-column minimum and maximum, which the writer needs for the
        bounding box anyway: both are finite exactly when every value is (a
        NaN propagates to both, +Inf reaches the maximum, -Inf the minimum)."""
        counts, box = self._check(bounds=True)
        return Extents(counts, *box)

    def _check(self, bounds: bool) -> tuple:
        """The checks of ``validate()``; returns the fewest and most points of
        a strand and, with ``bounds``, the points' (minimum, maximum)."""
        off = self.offsets
        if len(off) < 1 or off[0] != 0:
            raise HairError("strand offsets must start at 0")
        if off[-1] != self.point_count:
            raise HairError(f"strand offsets add up to {int(off[-1])} points, "
                            f"but there are {self.point_count}")
        counts = np.diff(off)
        fewest, most = (int(counts.min()), int(counts.max())) if len(counts) else (0, 0)
        if len(counts) and fewest < 2:
            short = np.flatnonzero(counts < 2)
            raise HairError(f"strand {int(short[0])} has {int(counts[short[0]])} point(s); "
                            f"a strand needs at least 2 ({len(short)} such strand(s))")
        for key in PER_POINT_ARRAYS + ("uv",):
            value = getattr(self, key)
            if value is not None and len(value) != self.point_count:
                raise HairError(f"{key} has {len(value)} entries for {self.point_count} points")
        same_x = []
        visit = self._strand_ends_visitor(fewest == most, same_x)
        box = None
        for key in ("points",) + PER_POINT_ARRAYS + ("uv",):
            value = getattr(self, key)
            if value is None:
                continue
            ends = visit if key == "points" else None
            if key == "points" and bounds:
                box = column_extent(value, ends)
                finite = bool(np.isfinite(box[0]).all() and np.isfinite(box[1]).all())
            else:
                finite = _all_finite(value, ends)
            if not finite:
                _raise_not_finite("position" if key == "points" else key, value, off)
        if same_x:
            flat = self._coinciding(np.concatenate(same_x))
            if len(flat):
                raise HairError(f"strand {int(flat[0])} has zero length "
                                f"(all its points coincide; {len(flat)} such strand(s))")
        return (fewest, most), box

    def _strand_ends_visitor(self, uniform: bool, found: list):
        """``visit(a, b)`` for the pass over the points: appends to ``found``
        the strands rooted in rows a:b whose tip has their root's x, while
        those rows are in cache (strided views when every strand has the same
        count, else one gather per end). Only a strand whose tip equals its
        root can have zero length."""
        x = self.points[:, 0]
        count = int(self.offsets[1]) if uniform and self.strand_count else 0
        roots = self.offsets[:-1]
        tips = None if count else self.offsets[1:] - 1

        def visit(a: int, b: int) -> None:
            if count:
                first, last = -(-a // count), -(-b // count)
                root, tip = first * count, first * count + count - 1
                same = x[root:last * count:count] == x[tip:last * count + count - 1:count]
            else:
                first, last = np.searchsorted(roots, (a, b))
                same = x[roots[first:last]] == x[tips[first:last]]
            hits = np.flatnonzero(same)
            if len(hits):
                found.append(hits + first)

        return visit

    def _coinciding(self, same_x: np.ndarray) -> np.ndarray:
        """Of the strands whose tip has their root's x, those whose points all
        coincide: both ends compared whole, then the strands left point by
        point."""
        roots, tips = self.offsets[same_x], self.offsets[same_x + 1] - 1
        closed = same_x[(self.points[roots] == self.points[tips]).all(axis=1)]
        if not len(closed):
            return closed
        sub = self.select(closed)
        spread = np.maximum.reduceat(sub.points, sub.offsets[:-1]) - np.minimum.reduceat(sub.points, sub.offsets[:-1])
        return closed[(spread == 0).all(axis=1)]

    def transformed(self, matrix: np.ndarray) -> "StrandSet":
        """Apply a 4×4 affine matrix; tangents follow the linear part.

        The identity returns the arrays untouched, so round trips stay
        bit-exact; otherwise float32 arithmetic keeps it one pass per axis.
        """
        m = np.asarray(matrix, dtype=np.float64)
        if np.array_equal(m, np.eye(4)):
            return replace(self, meta=dict(self.meta))
        linear = m[:3, :3].T.astype(np.float32)
        pts = self.points @ linear
        pts += m[:3, 3].astype(np.float32)
        tangents = None
        if self.tangents is not None:
            t = self.tangents @ linear
            norm = np.linalg.norm(t, axis=1, keepdims=True)
            tangents = np.where(norm > 1e-12, t / np.maximum(norm, 1e-30), [0.0, 0.0, 1.0])
        return replace(self, points=pts, tangents=tangents, meta=dict(self.meta))

    def point_indices(self, strand_indices: np.ndarray) -> np.ndarray:
        """Indices of the points of the given strands, strand after strand (int64)."""
        idx = np.asarray(strand_indices, dtype=np.int64)
        counts = self.points_per_strand[idx]
        starts = self.offsets[idx]
        return np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) \
            + np.arange(int(counts.sum()))

    def select(self, strand_indices: np.ndarray) -> "StrandSet":
        """A new StrandSet holding only the given strands, in the given order."""
        counts = self.points_per_strand[np.asarray(strand_indices, dtype=np.int64)]
        point_idx = self.point_indices(strand_indices)
        arrays = {k: np.take(getattr(self, k), point_idx, axis=0) for k in PER_POINT_ARRAYS + ("uv",)
                  if getattr(self, k) is not None}
        return StrandSet.from_counts(np.take(self.points, point_idx, axis=0), counts, name=self.name,
                                     meta=dict(self.meta), **arrays)


def segment_starts(offsets: np.ndarray) -> np.ndarray:
    """First point of every segment of strands laid out by ``offsets`` (uint32)."""
    point_count = int(offsets[-1])
    last = np.zeros(point_count, dtype=bool)
    last[offsets[1:] - 1] = True
    return np.flatnonzero(~last).astype(np.uint32)


def concatenate(sets: list[StrandSet], name: str = "") -> StrandSet:
    """Join several StrandSets; an optional array absent from some is filled
    with that set's neutral value (thickness/colour need a default, so sets
    missing them get the first present set's mean)."""
    if not sets:
        return StrandSet(points=np.zeros((0, 3), np.float32), offsets=np.zeros(1, np.int64), name=name)
    counts = np.concatenate([s.points_per_strand for s in sets])
    arrays = {}
    for key in PER_POINT_ARRAYS + ("uv",):
        present = [getattr(s, key) for s in sets if getattr(s, key) is not None]
        if not present:
            continue
        if key == "tangents":
            fill = [s.tangents_or_computed() for s in sets]
        else:
            neutral = np.mean(np.concatenate(present), axis=0)
            fill = [getattr(s, key) if getattr(s, key) is not None
                    else np.broadcast_to(neutral, (s.point_count,) + neutral.shape) for s in sets]
        arrays[key] = np.concatenate(fill)
    return StrandSet.from_counts(np.concatenate([s.points for s in sets]), counts, name=name, **arrays)
