"""Rotation frames along strands, vectorized over strands (numpy, float32 like the GPU).

A frame is a 3x3 rotation whose columns are its x, y, z axes; a segment's frame has x along
the segment. Frames move from segment to segment by the minimal rotation between their x
axes (parallel transport), so a strand's frames follow its bends without twisting about it.
"""
from __future__ import annotations

import numpy as np

EPS = np.float32(1e-12)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis: np.cross's products and differences, without its axis
    handling (which costs more than the arithmetic on the solver's small blocks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def safe_normalize(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """``v`` / |v| per row, ``fallback`` (unit, broadcast) where |v| is zero or not finite."""
    length = np.sqrt(np.einsum("...i,...i->...", v, v))
    ok = np.isfinite(length) & (length > EPS)
    out = v / np.where(ok, length, np.float32(1.0))[..., None]
    return np.where(ok[..., None], out, np.broadcast_to(fallback, v.shape)).astype(np.float32)


def any_perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each unit row of ``a``."""
    helper = np.where((np.abs(a[..., :1]) < 0.9), np.float32([1, 0, 0]), np.float32([0, 1, 0]))
    return safe_normalize(cross(a, helper), np.float32([0, 0, 1]))


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation taking unit ``a`` to unit ``b`` about their common normal (Rodrigues);
    half a turn about a perpendicular where they are opposite."""
    v = cross(a, b)
    c = np.einsum("...i,...i->...", a, b)
    shape = a.shape[:-1]
    k = np.zeros(shape + (3, 3), np.float32)
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    eye = np.broadcast_to(np.eye(3, dtype=np.float32), shape + (3, 3))
    opposite = c < np.float32(-0.9999)
    scale = np.float32(1.0) / np.where(opposite, np.float32(1.0), np.float32(1.0) + c)
    rotation = eye + k + (k @ k) * scale[..., None, None]
    if opposite.any():
        u = any_perpendicular(a)
        flip = 2.0 * u[..., :, None] * u[..., None, :] - eye
        rotation = np.where(opposite[..., None, None], flip, rotation)
    return rotation.astype(np.float32)


def root_frames(first_segments: np.ndarray) -> np.ndarray:
    """A frame per strand with x along its first segment (z up where that is undefined)."""
    x = safe_normalize(first_segments, np.float32([0, 0, 1]))
    y = any_perpendicular(x)
    z = cross(x, y).astype(np.float32)
    return np.stack([x, y, z], axis=-1)


def transported(frame: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``frame`` turned so that its x axis lies along ``direction`` (kept where it is zero),
    then made orthonormal again (x exactly the direction, y the turned y without its part
    along x, z = x cross y): the float32 turn through a sharp fold would otherwise let the
    frame drift from a rotation, segment after segment."""
    x = frame[..., :, 0]
    d = safe_normalize(direction, x)
    turned_y = np.einsum("...ij,...j->...i", minimal_rotation(x, d), frame[..., :, 1])
    y = safe_normalize(turned_y - np.einsum("...i,...i->...", turned_y, d)[..., None] * d, any_perpendicular(d))
    z = cross(d, y)
    return np.stack([d, y, z], axis=-1).astype(np.float32)


def rest_frames_and_vectors(rest: np.ndarray) -> tuple:
    """(root frames (S, 3, 3), rest vectors (S, n - 1, 3)): segment j's rest vector in the
    frame of segment j - 1 (the root frame for j = 0), frames carried along the rest strand."""
    frames0 = root_frames(rest[:, 1] - rest[:, 0])
    frame = frames0
    vectors = np.empty((rest.shape[0], rest.shape[1] - 1, 3), np.float32)
    for j in range(rest.shape[1] - 1):
        seg = rest[:, j + 1] - rest[:, j]
        vectors[:, j] = np.einsum("sji,sj->si", frame, seg)
        frame = transported(frame, seg)
    return frames0, vectors
