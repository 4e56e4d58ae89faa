"""Level of detail per hair object: strands (all of them, or a thinned share: thinning.py),
volume, or a band where both are drawn and blended by a stable dither.

The choice comes from the object's projected size on screen: the diameter of
its bounding sphere in pixels. Above ``raster_px`` the strands are drawn;
below ``volume_px`` the volume is raymarched; in between both are drawn and
mixed with weight ``(size − volume_px) / (raster_px − volume_px)`` toward
raster. Hysteresis: an object leaves its previous level only once the size
passes the threshold by ``hysteresis`` (a fraction), so a camera resting on
a threshold does not flicker. A per-object override (the object's ``ObjectLook.lod``, else
``StrandSet.meta['lod']``) or a frame-wide ``Settings.lod`` other than "auto" wins over the
size. The thresholds are the object's look's when it has one (hysteresis is the frame's).
Where strands are drawn, the share follows the strands' width on screen (thinning.py) unless
"raster" is forced, which draws them all; "thinned" forces the strands and their share.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..strands import StrandSet
from .thinning import FULL, Thinning, groom_layers, strand_share, thinning
from .view import View

LODS = ("raster", "thinned", "volume", "auto")
TIERS = ("strands", "thinned", "volume")   # what the report and the panel call the three
INSIDE_PX = 1e9   # the projected size a report gives hair the camera is inside (infinite here)


@dataclass
class LodChoice:
    name: str
    lod: str            # "raster" | "volume" | "blend"
    projected_px: float
    raster_weight: float  # 1 raster only, 0 volume only, between: dithered mix
    reason: str
    thinning: Thinning = FULL      # the share of strands its raster path draws
    shadow_share: float = 1.0      # the share its strands cast into the shadow maps
    forced: str = ""               # the LoD an override or --lod forced ("": chosen by size)

    @property
    def tier(self) -> str:
        if self.lod == "volume":
            return "volume"
        return "strands" if self.thinning.full else "thinned"

    def as_report(self) -> dict:
        # A camera inside the hair's bounding sphere makes the size infinite, which JSON (and the
        # report file, written with allow_nan=False) cannot hold: INSIDE_PX, above any threshold.
        px = self.projected_px if math.isfinite(self.projected_px) else INSIDE_PX
        return {"name": self.name, "lod": self.lod, "tier": self.tier, "projected_px": round(px, 2),
                "raster_weight": round(self.raster_weight, 4), "share": round(self.thinning.share, 4),
                "shadow_share": round(self.shadow_share, 4), "reason": self.reason}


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


def strand_width_px(size_px: float, diameter: float, bbox) -> float:
    """A strand's width on screen for hair ``size_px`` across: its ``diameter`` over the
    bounding sphere's (inf: the camera is inside, so the strands are as wide as they get)."""
    lo, hi = bbox
    bound = float(np.linalg.norm(np.asarray(hi, np.float64) - lo))
    if not math.isfinite(size_px) or bound <= 0.0:
        return math.inf
    return size_px * max(float(diameter), 0.0) / bound


def with_share(choice: LodChoice, strand_px: float, shadow_texels: float, layers: float, settings,
               look=None) -> LodChoice:
    """``choice`` with the share its strands are drawn at (forced "raster", or the overlay's
    full-strand refinement of an object not forced "thinned": all of them) and the share they
    cast shadows at; ``layers``: how deep the groom is (thinning.groom_layers)."""
    own = settings if look is None else look
    if choice.lod == "volume" or choice.forced == "raster" or (settings.lod_full_strands and choice.forced != "thinned"):
        return choice
    share, widen = strand_share(strand_px, layers, own.lod_strands_per_px, own.lod_min_share,
                                settings.lod_share_scale, settings.lod_max_layers)
    shadow, _ = strand_share(shadow_texels, layers, own.lod_strands_per_px, own.lod_min_share)
    choice.thinning = thinning(share, settings.lod_share_band, settings.lod_compensation, widen)
    choice.shadow_share = shadow
    if not choice.thinning.full:
        choice.reason += (f"; {share:.1%} of the strands ({strand_px:.3f} px wide, {layers:.1f} deep: "
                          f"{own.lod_strands_per_px:g} across a pixel)")
    return choice


def choose_lod(name: str, size_px: float, settings, previous: str | None, override: str | None,
               look=None) -> LodChoice:
    forced = override if override in ("raster", "thinned", "volume") else None
    if forced is None and settings.lod in ("raster", "thinned", "volume"):
        forced = settings.lod
    if forced:
        why = "object override" if override == forced else f"--lod {forced}"
        return LodChoice(name, "volume" if forced == "volume" else "raster", size_px,
                         0.0 if forced == "volume" else 1.0, why, forced=forced)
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
