"""ShortCut (TressFX 3): the K nearest layers of each pixel in order over the tail behind them
(shaded with one shadow tap, weighted by its alphas and its estimated depth order), in fixed
memory (passes/shortcut.py, gpu_shaders/shortcut/)."""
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
            f"in order over the shaded tail's weighted mean, in fixed memory")


def _spec(name, what, create, description):
    return PassSpec(name, _does(what), create, cache_key=lambda p: (p.settings.shortcut_layers,),
                    description=description)


TECHNIQUE = Technique(
    name="shortcut", mode="shortcut", label="ShortCut (bounded memory)",
    description="TressFX 3's ShortCut: the nearest layers of each pixel in order over the shaded tail's "
                "weighted mean; fixed memory (width x height x layers), the tail's order estimated",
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
              "a depth-test gate at the {kth} depth or where the tail's estimate falls under its "
              "cut, then the {k} nearest shaded (PCF) and summed front to back, the tail "
              "(one shadow tap) weighted by its alphas and estimated order",
              lambda g, t, p: ShortCutAccumulationPass(g, t, p.settings.shortcut_layers),
              "ShortCut pass 2: cut gate, additive near colour and tail"),
        _spec("shortcut_resolve",
              "the {k} near layers over the tail's weighted mean colour; premultiplied RGBA",
              lambda g, t, p: ShortCutResolvePass(g, t, p.settings.shortcut_layers),
              "ShortCut pass 3: near layers, tail beneath, into the strand layer"),
    ),
    storage_bytes=lambda settings, width, height: shortcut_bytes(width, height, settings.shortcut_layers)["bytes"],
    reports=("shortcut",),
    sweep=_sweep,
    blender_id="SHORTCUT",
    knobs=("shortcut_layers",),
)
