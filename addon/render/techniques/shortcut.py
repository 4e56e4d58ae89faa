"""ShortCut (TressFX 3): the K nearest layers of each pixel in order, the rest averaged beneath
them, in fixed memory (passes/shortcut.py, gpu_shaders/shortcut/)."""
from __future__ import annotations

from ..frame_graph import PassSpec
from ..passes import ShortCutAccumulationPass, ShortCutNearestDepthsPass, ShortCutResolvePass
from ..passes.shortcut import shortcut_bytes
from ..passes.voxelize import ordinal
from . import Technique


def _does(what: str):
    """A ShortCut pass's decision while ShortCut draws: ``what`` it computes."""
    def decide(plan):
        k = plan.settings.shortcut_layers
        return True, what.format(k=k, kth=ordinal(k))
    return decide


def _sweep(settings, quick: bool) -> list:
    return [("shortcut_layers", f"shortcut K={k}", {"oit_technique": "shortcut", "shortcut_layers": k})
            for k in ((2, 8) if quick else (1, 2, 8))]


def _chosen(why: str, settings) -> str:
    return (f"{why} by ShortCut: the {settings.shortcut_layers} nearest layers per pixel "
            f"in order, the rest averaged, in fixed memory")


def _spec(name, what, create, description):
    return PassSpec(name, _does(what), create, cache_key=lambda p: (p.settings.shortcut_layers,),
                    description=description)


TECHNIQUE = Technique(
    name="shortcut", mode="shortcut", label="ShortCut (bounded memory)",
    description="TressFX 3's ShortCut: the nearest layers of each pixel in order, the rest averaged beneath "
                "them; fixed memory (width x height x layers), a small error where many strands overlap",
    drawn_by="ShortCut draws the strands",
    chosen=_chosen,
    runs_on=lambda tier: tier.linked_lists,
    missing="image atomics (ShortCut needs GL 4.3)",
    passes=(
        _spec("shortcut_nearest_depths",
              "the {k} nearest depths per pixel by atomic min into an r32ui image, the "
              "farthest by atomic max, the count, and the product of 1 - alpha",
              lambda g, t, p: ShortCutNearestDepthsPass(g, t, p.settings.shortcut_layers),
              "ShortCut (TressFX 3) pass 1: K nearest fragment keys per pixel, transmittance"),
        _spec("shortcut_shaded_accumulation",
              "the {kth} depth as a depth-test gate, then only fragments at or in front of it "
              "shaded (PCF) and summed front to back; those behind never shaded",
              lambda g, t, p: ShortCutAccumulationPass(g, t, p.settings.shortcut_layers),
              "ShortCut pass 2: K-th depth gate, additive near colour"),
        _spec("shortcut_resolve",
              "the {k} near layers over the tail in their colour, darkened by the shadow maps "
              "at its middle; premultiplied RGBA",
              lambda g, t, p: ShortCutResolvePass(g, t, p.settings.shortcut_layers),
              "ShortCut pass 3: near layers, tail beneath, into the strand layer"),
    ),
    storage_bytes=lambda settings, width, height: shortcut_bytes(width, height, settings.shortcut_layers)["bytes"],
    reports=("shortcut",),
    sweep=_sweep,
    blender_id="SHORTCUT",
    knobs=("shortcut_layers",),
)
