"""How finely to draw a hair object's curves this frame (gpu_shaders/raster/curve_pieces.glsl).

Blender evaluates hair curves as uniform Catmull-Rom splines through their points
(``StrandSet.meta['curve']``: kind and resolution, read from the Curves object; hair from
files and particles has none and stays a polyline). A control segment L pixels long on
screen is cut into ceil(sqrt(L / 2)) pieces (Blender's resolution at most): a piece of a
segment that turns by θ misses the spline by about L θ / (8 k²) pixels, under half a pixel
for θ up to 1 radian, while segments of a few pixels (far hair) stay whole and cost
nothing extra. One count per object, from its longest segment at its nearest depth.
"""
from __future__ import annotations

import math

import numpy as np

from ..strands import StrandSet

CATMULL_ROM = "catmull_rom"
POLY = "poly"
WHOLE_BELOW_PX = 4.0       # segments shorter than this on screen are never cut
PIECE_SCALE_PX = 2.0


def curve_of(strands: StrandSet) -> tuple:
    """(kind, resolution) of the hair's curves: (POLY, 1) where nothing says otherwise."""
    curve = strands.meta.get("curve") or {}
    return curve.get("type", POLY), max(int(curve.get("resolution", 1)), 1)


def longest_segment(strands: StrandSet) -> float:
    """The longest control segment, in world units (0 for hair without segments)."""
    if strands.point_count < 2:
        return 0.0
    lengths = np.linalg.norm(np.diff(strands.points, axis=0), axis=1)
    lengths[strands.offsets[1:-1] - 1] = 0.0      # the joins between strands are no segments
    return float(lengths.max())


def pieces_for(length_px: float, resolution: int) -> int:
    if not length_px > WHOLE_BELOW_PX:
        return 1
    return int(min(resolution, math.ceil(math.sqrt(min(length_px, 1e9) / PIECE_SCALE_PX))))


def segment_px(view, bbox, length: float) -> float:
    """``length`` world units in pixels at the bounding sphere's nearest depth (inf: inside it)."""
    lo, hi = (np.asarray(b, np.float64) for b in bbox)
    scale = abs(view.projection[1, 1]) * view.height / 2.0
    if view.is_orthographic:
        return length * scale
    radius = float(np.linalg.norm(hi - lo)) / 2.0
    depth = -float((view.view_matrix @ np.append((lo + hi) / 2.0, 1.0))[2]) - radius
    return math.inf if depth <= 1e-6 else length * scale / depth


def subdivisions(strands: StrandSet, view, bbox, longest: float) -> int:
    """Pieces per control segment for this frame (1: the control polygon)."""
    kind, resolution = curve_of(strands)
    if kind != CATMULL_ROM or resolution <= 1 or longest <= 0.0:
        return 1
    return pieces_for(segment_px(view, bbox, longest), resolution)
