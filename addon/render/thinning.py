"""The thinned level of detail: a share p of the strands (a prefix of strand_order's order)
drawn so the groom keeps its optical density.

The share rule. A groom of N strands, mean length l and diameter d inside a bounding sphere of
diameter B stacks ``L = N l d / (HAIR_AREA B^2)`` strands deep over its projected area: a
property of the groom, not of the distance (length, width and area all scale with the size on
screen). A strand w pixels wide on screen (the median diameter at the object's projected size)
then has about ``L / w`` strands crossing each pixel, and when that is far more than a pixel
needs the full groom spends a quad per segment on slivers of coverage. The thinned tier draws
a share ``p = K w / L`` (K = ``lod_strands_per_px``), clamped to [``lod_min_share``, 1], so
about K strands still cross each pixel, each widened by 1/p: in expectation the drawn strands
cover what all N covered (coverage AA makes a sub-pixel strand's alpha its width). Where the
groom is deeper than ``lod_max_layers`` the widening keeps only that many layers of coverage
(more changes nothing a pixel shows), so 64k strands and 1M draw about the same count at the
same size. The shadow maps take their own share by the same rule in map texels (TressFX's
shadow LOD): their lines are one texel wide whatever the strand, and the deep shadow reads the
nearest strand per texel, whose depth holds while about K strands still cross each texel.

No popping: strands ranked within ``h = band * min(p, 1 - p)`` of the cut fade linearly by rank
from p - h to p + h. That ramp integrates to exactly p, so the compensation stays 1/p, and at
p = 1 the band is empty: the full groom, drawn bit for bit as without the tier.

The compensation (``Settings.lod_compensation``): "width" scales every diameter by 1/p,
"opacity" every opacity by 1/p (saturating at opaque), "both" each by 1/sqrt(p)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COMPENSATIONS = ("width", "opacity", "both")
HAIR_AREA = 0.4         # the hair's projected area over its bounding diameter squared (a scalp groom's)
FULL_UNIFORM = (2.0, 3.0, 1.0, 1.0)     # every rank below the fade: the full groom unchanged


@dataclass(frozen=True)
class Thinning:
    share: float            # the expected share of strands drawn (the fade included)
    fade_from: float        # ranks below are drawn whole
    fade_to: float          # ranks at or above are not drawn
    width_scale: float
    opacity_scale: float

    @property
    def full(self) -> bool:
        return self.share >= 1.0

    def uniform(self) -> tuple:
        """The shaders' ``hp_thinning``: (fade from, fade to, width scale, opacity scale)."""
        if self.full:
            return FULL_UNIFORM
        return (self.fade_from, self.fade_to, self.width_scale, self.opacity_scale)


FULL = Thinning(1.0, 1.0, 1.0, 1.0, 1.0)


def groom_layers(strand_count: int, mean_length: float, diameter: float, bound: float) -> float:
    """How many strands deep the groom is on average over its projected area (see above)."""
    if not bound > 0.0:
        return 0.0
    return strand_count * max(mean_length, 0.0) * max(diameter, 0.0) / (HAIR_AREA * bound * bound)


def groom_depth(strands, default_diameter: float, bbox) -> tuple:
    """(median diameter, layers) of a StrandSet: the share rule's inputs (``default_diameter``
    where the strands carry no thickness)."""
    diameter = float(default_diameter) if strands.thickness is None or not len(strands.thickness) \
        else float(np.median(strands.thickness))
    lengths = np.linalg.norm(np.diff(strands.points, axis=0), axis=1)
    total = float(lengths.sum() - lengths[strands.offsets[1:-1] - 1].sum()) if len(lengths) else 0.0
    bound = float(np.linalg.norm(np.asarray(bbox[1], np.float64) - bbox[0]))
    return diameter, groom_layers(strands.strand_count, total / max(strands.strand_count, 1), diameter, bound)


def strand_share(strand_px: float, layers: float, per_px: float, min_share: float, scale: float = 1.0,
                 max_layers: float = 0.0) -> tuple:
    """(share, widening share) for strands ``strand_px`` wide (pixels or map texels) in a groom
    ``layers`` deep: the share that keeps ``per_px`` strands across each pixel (0: the tier
    off, every strand), times ``scale`` (navigation's budget), at least ``min_share``; and the
    share the widening compensates: the rule's before the scale (the budget's strands are
    dropped, not made up for: widened, they would cost the same fill), keeping at most
    ``max_layers`` layers of coverage (0: all of them). Before the scale, every strand where the width or the depth is unknown (a camera
    inside the hair)."""
    if not per_px > 0.0:
        return 1.0, 1.0
    known = math.isfinite(strand_px) and strand_px > 0.0 and layers > 0.0
    base = min(per_px * strand_px / layers, 1.0) if known else 1.0
    least = min(max(min_share, 1e-4), 1.0)
    share = min(max(base * min(max(scale, 0.0), 1.0), least), 1.0)
    unscaled = min(max(base, least), 1.0)
    kept = min(layers, max_layers) if max_layers > 0.0 and layers > 0.0 else layers
    widen = unscaled * layers / kept if kept > 0.0 else unscaled
    return float(share), float(min(max(widen, share), 1.0))


def thinning(share: float, band: float, compensation: str, widen_share: float | None = None) -> Thinning:
    """How a share is drawn: its fade band and its compensation for ``widen_share`` (None: the
    share itself; larger where the groom is deeper than the layers kept, which are not made up
    for)."""
    if not share < 1.0:
        return FULL
    p = max(float(share), 1e-6)
    w = min(max(float(widen_share if widen_share is not None else p), p), 1.0)
    h = max(min(float(band), 1.0), 0.0) * min(p, 1.0 - p)
    widen = {"width": (1.0 / w, 1.0), "opacity": (1.0, 1.0 / w),
             "both": (1.0 / math.sqrt(w), 1.0 / math.sqrt(w))}[compensation]
    return Thinning(p, p - h, p + h, *widen)


def strands_drawn(t: Thinning, strand_count: int) -> int:
    """How many strands of the order the draw covers: those ranked below ``fade_to``."""
    if t.full:
        return strand_count
    return min(strand_count, int(math.ceil(t.fade_to * strand_count)))
