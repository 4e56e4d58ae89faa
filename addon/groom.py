"""Procedural groom: the embedded default hair for the demo and benchmarks.

Strands grow from the upper part of a scalp sphere (Z up, centred at the
origin), leave along the surface normal and droop under a gravity-like bend;
``wavy`` and ``curly`` add a planar wave or a helix around that path. The same
seed always gives the same groom, so renders and benchmarks are repeatable.
"""
from __future__ import annotations

import numpy as np

from .strands import DEFAULT_HAIR_COLOR, HairError, StrandSet

STYLES = ("straight", "wavy", "curly")


def scalp_groom(strands: int = 20000, points: int = 16, style: str = "wavy", seed: int = 1,
                scalp_radius: float = 0.1, length: float = 0.22,
                root_thickness: float = 6e-4, tip_thickness: float = 1.5e-4,
                color=DEFAULT_HAIR_COLOR, face: bool = False) -> StrandSet:
    """``face``: leave a face open toward -Y (no roots below the hairline there, a short fringe
    above it), so the groom reads as hair on a head (the demo)."""
    if style not in STYLES:
        raise HairError(f"unknown style {style!r}; choose one of {', '.join(STYLES)}")
    if strands < 1 or points < 2:
        raise HairError(f"a groom needs at least 1 strand of 2 points (got {strands} × {points})")
    rng = np.random.default_rng(seed)
    z, phi = _roots(rng, strands, face)
    rxy = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    normal = np.stack([rxy * np.cos(phi), rxy * np.sin(phi), z], axis=1)
    root = normal * scalp_radius
    side = np.stack([-np.sin(phi), np.cos(phi), np.zeros(strands)], axis=1)
    out = np.cross(side, [0.0, 0.0, 1.0])  # horizontal, pointing away from the axis

    t = np.linspace(0.0, 1.0, points)[None, :, None]
    lengths = (length * rng.uniform(0.8, 1.1, strands) * (_fringe(normal) if face else 1.0))[:, None, None]
    # Rise along the normal, then fall: a quadratic bend toward -Z and outward.
    path = (root[:, None] + normal[:, None] * (lengths * 0.35 * t)
            + out[:, None] * (lengths * 0.25 * t)
            + np.array([0.0, 0.0, -1.0]) * (lengths * 0.9 * t * t))
    if style != "straight":
        phase = rng.uniform(0.0, 2.0 * np.pi, strands)[:, None, None]
        amp = (0.012 if style == "wavy" else 0.008) * (0.2 + t)
        turns = 3.0 if style == "wavy" else 7.0
        angle = phase + 2.0 * np.pi * turns * t
        path = path + side[:, None] * (amp * np.sin(angle))
        if style == "curly":
            path = path + out[:, None] * (amp * np.cos(angle))
    thickness = np.broadcast_to(root_thickness + (tip_thickness - root_thickness) * t[..., 0],
                                (strands, points))
    shade = rng.uniform(0.8, 1.2, strands)[:, None, None]
    colour = np.broadcast_to(np.clip(np.asarray(color)[None, None, :] * shade * (0.85 + 0.3 * t), 0.0, 1.0),
                             (strands, points, 3))
    return StrandSet.from_counts(path.reshape(-1, 3), points, thickness=thickness.reshape(-1),
                                 color=colour.reshape(-1, 3), name="groom").validate()


HAIRLINE_Z = 0.45       # face side: no roots below this height on the unit scalp
FACE_SIDE = -0.35       # a root faces the face where its normal's y is below this


def _roots(rng, strands: int, face: bool) -> tuple:
    """(z, phi) of the root directions, area-uniform on the cap z > -0.25; ``face``: drawn until
    ``strands`` fall outside the face (below the hairline on the -Y side)."""
    if not face:
        return rng.uniform(-0.25, 1.0, strands), rng.uniform(0.0, 2.0 * np.pi, strands)
    z, phi = np.empty(0), np.empty(0)
    while len(z) < strands:
        cz, cphi = rng.uniform(-0.25, 1.0, 2 * strands), rng.uniform(0.0, 2.0 * np.pi, 2 * strands)
        y = np.sqrt(np.maximum(1.0 - cz * cz, 0.0)) * np.sin(cphi)
        keep = ~((y < FACE_SIDE) & (cz < HAIRLINE_Z))
        z, phi = np.concatenate([z, cz[keep]]), np.concatenate([phi, cphi[keep]])
    return z[:strands], phi[:strands]


def _fringe(normal: np.ndarray) -> np.ndarray:
    """Length factor: a short fringe over the forehead, full length toward the back and sides."""
    front = np.clip((-normal[:, 1] - 0.1) / 0.6, 0.0, 1.0)
    return 1.0 - 0.7 * front
