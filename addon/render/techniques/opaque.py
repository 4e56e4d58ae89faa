"""Opaque strands: depth-tested, no blending, no coverage AA -- the trivial technique, and the
fallback wherever the asked one cannot run or nothing needs blending."""
from __future__ import annotations

from ..frame_graph import PassSpec
from ..passes import OpaqueStrandPass
from . import Technique

TECHNIQUE = Technique(
    name="opaque", mode="opaque", label="Opaque",
    description="opaque strands: depth test, no blending, no coverage anti-aliasing",
    drawn_by="opaque strands",
    chosen=lambda why, settings: "Settings.oit_technique is opaque: depth test, no blending, no coverage AA",
    blends=False,
    passes=(PassSpec("opaque_strands", lambda plan: (True, plan.mode_reason),
                     lambda g, t, p: OpaqueStrandPass(g, t),
                     description="expanded strand quads, Kajiya-Kay + ADSM, depth-tested"),),
    reports=("opaque_depth_prepass",),
)
