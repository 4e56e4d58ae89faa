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
                color=DEFAULT_HAIR_COLOR) -> StrandSet:
    if style not in STYLES:
        raise HairError(f"unknown style {style!r}; choose one of {', '.join(STYLES)}")
    if strands < 1 or points < 2:
        raise HairError(f"a groom needs at least 1 strand of 2 points (got {strands} × {points})")
    rng = np.random.default_rng(seed)
    # Uniform directions on the sphere cap z > -0.25 (area-uniform in z).
    z = rng.uniform(-0.25, 1.0, strands)
    phi = rng.uniform(0.0, 2.0 * np.pi, strands)
    rxy = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    normal = np.stack([rxy * np.cos(phi), rxy * np.sin(phi), z], axis=1)
    root = normal * scalp_radius
    side = np.stack([-np.sin(phi), np.cos(phi), np.zeros(strands)], axis=1)
    out = np.cross(side, [0.0, 0.0, 1.0])  # horizontal, pointing away from the axis

    t = np.linspace(0.0, 1.0, points)[None, :, None]
    lengths = (length * rng.uniform(0.8, 1.1, strands))[:, None, None]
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
