"""Which strand mode a frame draws in and why: the Settings' technique where the tier runs it,
the fallback where nothing needs blending or the tier lacks what it needs, or none; and which
objects are opaque or wholly invisible (both memoized per object version by the renderer)."""
from __future__ import annotations

import numpy as np

from ..strands import StrandSet
from . import techniques
from .settings import Settings


def is_opaque(strands: StrandSet, settings: Settings) -> bool:
    if settings.opaque is not None:
        return bool(settings.opaque)
    t = strands.transparency
    return t is None or len(t) == 0 or float(np.max(t)) <= settings.opaque_threshold


def is_invisible(strands: StrandSet, settings: Settings) -> bool:
    """Every point fully transparent: within Settings.opaque_threshold of transparency 1."""
    t = strands.transparency
    return t is not None and len(t) > 0 and float(np.min(t)) >= 1.0 - settings.opaque_threshold


def frame_mode(raster: list, tier, settings: Settings, notes: list) -> tuple:
    """The frame's strand mode and why: the mode of Settings.oit_technique where the tier runs it
    (else the fallback technique's, with a note), the fallback's where nothing needs blending, or
    "none"."""
    if not raster:
        return "none", "no strands"
    technique, fallback = techniques.get(settings.oit_technique), techniques.fallback()
    if not technique.blends:
        return technique.mode, technique.chosen("", settings)
    opaque = all(o.state.memo("opaque", (o.token, settings.opaque, settings.opaque_threshold),
                              lambda o=o: is_opaque(o.strands, settings)) for o in raster)
    if opaque and not settings.coverage_aa:
        return fallback.mode, "hair fully opaque and coverage AA off: depth test, no linked lists"
    why = "coverage AA" if opaque else "transparent hair"
    if technique.runs_on(tier):
        return technique.mode, technique.chosen(why, settings)
    reason = f"tier {tier.name} has no {technique.missing}: {why} dropped, strands drawn opaque"
    notes.append(reason)
    return fallback.mode, reason
