"""The thinned level of detail: a share p of the strands (a prefix of strand_order's order)
drawn so the groom keeps its optical density.

The share rule: a strand of the groom is ``strand_px`` pixels wide on screen (its median
diameter at the object's projected size). Far hair has strands much thinner than a pixel, and
there the full groom spends a quad per segment on a sliver of coverage; the thinned tier draws
as few strands as keeps each one, once widened, at least ``lod_strand_px`` wide:
``p = strand_px / lod_strand_px``, clamped to [``lod_min_share``, 1]. Widened by 1/p, the drawn
strands cover in expectation what all N covered (coverage AA makes a sub-pixel strand's alpha
its width), so the frame's cost falls with p at the same mean image. The shadow maps take their
own share by the same rule in map texels (TressFX's shadow LOD): the deep shadows read only the
nearest strand per texel, which fewer strands still give.

No popping: strands ranked within ``h = band * min(p, 1 - p)`` of the cut fade linearly by rank
from p - h to p + h. That ramp integrates to exactly p, so the compensation stays 1/p, and at
p = 1 the band is empty: the full groom, drawn bit for bit as without the tier.

The compensation (``Settings.lod_compensation``): "width" scales every diameter by 1/p,
"opacity" every opacity by 1/p (saturating at opaque), "both" each by 1/sqrt(p)."""
from __future__ import annotations

import math
from dataclasses import dataclass

COMPENSATIONS = ("width", "opacity", "both")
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


def strand_share(strand_px: float, wanted_px: float, min_share: float, scale: float = 1.0) -> float:
    """The share of strands to draw for strands ``strand_px`` wide where each drawn strand
    should be ``wanted_px`` (0: the tier off), times ``scale`` (navigation's budget), at least
    ``min_share``; 1 when the strands are wide enough or their width is unknown."""
    if not (wanted_px > 0.0 and math.isfinite(strand_px) and strand_px > 0.0):
        return 1.0
    share = min(strand_px / wanted_px, 1.0) * max(scale, 0.0)
    return float(min(max(share, min(max(min_share, 1e-4), 1.0)), 1.0))


def thinning(share: float, band: float, compensation: str) -> Thinning:
    """How a share is drawn: its fade band and its compensation."""
    if not share < 1.0:
        return FULL
    p = max(float(share), 1e-6)
    h = max(min(float(band), 1.0), 0.0) * min(p, 1.0 - p)
    widen = {"width": (1.0 / p, 1.0), "opacity": (1.0, 1.0 / p),
             "both": (1.0 / math.sqrt(p), 1.0 / math.sqrt(p))}[compensation]
    return Thinning(p, p - h, p + h, *widen)


def strands_drawn(t: Thinning, strand_count: int) -> int:
    """How many strands of the order the draw covers: those ranked below ``fade_to``."""
    if t.full:
        return strand_count
    return min(strand_count, int(math.ceil(t.fade_to * strand_count)))
