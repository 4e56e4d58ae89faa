"""Level of detail per hair object: raster, volume, or a band where both are
drawn and blended by a stable dither.

The choice comes from the object's projected size on screen: the diameter of
its bounding sphere in pixels. Above ``raster_px`` the strands are drawn;
below ``volume_px`` the volume is raymarched; in between both are drawn and
mixed with weight ``(size − volume_px) / (raster_px − volume_px)`` toward
raster. Hysteresis: an object leaves its previous level only once the size
passes the threshold by ``hysteresis`` (a fraction), so a camera resting on
a threshold does not flicker. A per-object override (the object's ``ObjectLook.lod``, else
``StrandSet.meta['lod']``) or a frame-wide ``Settings.lod`` other than "auto" wins over the
size. The thresholds are the object's look's when it has one (hysteresis is the frame's).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..strands import StrandSet
from .view import View

LODS = ("raster", "volume", "auto")
INSIDE_PX = 1e9   # the projected size a report gives hair the camera is inside (infinite here)


@dataclass
class LodChoice:
    name: str
    lod: str            # "raster" | "volume" | "blend"
    projected_px: float
    raster_weight: float  # 1 raster only, 0 volume only, between: dithered mix
    reason: str

    def as_report(self) -> dict:
        # A camera inside the hair's bounding sphere makes the size infinite, which JSON (and the
        # report file, written with allow_nan=False) cannot hold: INSIDE_PX, above any threshold.
        px = self.projected_px if math.isfinite(self.projected_px) else INSIDE_PX
        return {"name": self.name, "lod": self.lod, "projected_px": round(px, 2),
                "raster_weight": round(self.raster_weight, 4), "reason": self.reason}


def projected_size_px(strands: StrandSet, view: View, bbox=None) -> float:
    """Diameter in pixels of the bounding sphere of the hair (of ``bbox``, when the caller has
    it), seen from the view."""
    lo, hi = strands.bbox() if bbox is None else bbox
    center = (lo.astype(np.float64) + hi) / 2.0
    radius = float(np.linalg.norm(hi.astype(np.float64) - lo)) / 2.0
    cam = view.view_matrix @ np.append(center, 1.0)
    scale = abs(view.projection[1, 1]) * view.height / 2.0  # NDC→pixel for one unit at depth 1
    if view.is_orthographic:
        return 2.0 * radius * scale
    depth = -cam[2]
    if depth <= radius:  # the camera is inside or at the sphere: as big as it gets
        return math.inf
    return 2.0 * radius * scale / math.sqrt(max(depth * depth - radius * radius, 1e-30))


def choose_lod(name: str, size_px: float, settings, previous: str | None, override: str | None,
               look=None) -> LodChoice:
    forced = override if override in ("raster", "volume") else None
    if forced is None and settings.lod in ("raster", "volume"):
        forced = settings.lod
    if forced:
        why = "object override" if override in ("raster", "volume") else f"--lod {forced}"
        return LodChoice(name, forced, size_px, 1.0 if forced == "raster" else 0.0, why)
    thresholds = settings if look is None else look
    lo, hi, h = thresholds.lod_volume_px, thresholds.lod_raster_px, settings.lod_hysteresis
    if previous == "raster":
        hi *= 1.0 - h
    elif previous == "volume":
        lo *= 1.0 + h
    if size_px >= hi:
        return LodChoice(name, "raster", size_px, 1.0, f"{size_px:.0f} px on screen ≥ {hi:.0f} px")
    if size_px <= lo:
        return LodChoice(name, "volume", size_px, 0.0, f"{size_px:.0f} px on screen ≤ {lo:.0f} px")
    weight = (size_px - lo) / max(hi - lo, 1e-9)
    return LodChoice(name, "blend", size_px, float(weight),
                     f"{size_px:.0f} px in the transition band {lo:.0f}–{hi:.0f} px")
