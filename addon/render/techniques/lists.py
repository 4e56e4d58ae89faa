"""Per-pixel linked lists (TressFX's PPLL): every fragment appended to its pixel's list, the K
nearest sorted at the resolve, the rest blended in arrival order (passes/fragment_lists.py,
gpu_shaders/linked_lists/)."""
from __future__ import annotations

from ..frame_graph import PassSpec
from ..passes import FragmentListBuildPass, FragmentListResolvePass
from . import Technique

HEAD_BYTES = 4      # one r32ui head pointer per pixel


def storage_bytes(settings, width: int, height: int) -> int:
    """The head image and the node pool (the budget; past it the frame is drawn in tiles)."""
    return int(width) * int(height) * HEAD_BYTES + int(settings.node_budget_bytes)


def _sweep(settings, quick: bool) -> list:
    return [("sorted_fragments", str(k), {"sorted_fragments": k}) for k in ((2, 4) if quick else (1, 2, 4, 16))
            if k != settings.sorted_fragments]


TECHNIQUE = Technique(
    name="lists", mode="fragment_lists", label="Linked Lists",
    description="Per-pixel linked lists: every fragment kept, the nearest sorted; memory grows with how many "
                "strands overlap (drawn in tiles past the node budget)",
    drawn_by="fragment lists draw the strands",
    chosen=lambda why, settings: f"{why} needs per-pixel linked lists",
    runs_on=lambda tier: tier.linked_lists,
    missing="linked lists (needs GL 4.3 image atomics and SSBOs)",
    passes=(
        PassSpec("strand_fragment_lists", lambda plan: (True, plan.mode_reason),
                 lambda g, t, p: FragmentListBuildPass(g, t),
                 description="expanded strand quads, shaded with coverage alpha, appended to per-pixel lists"),
        PassSpec("fragment_list_resolve",
                 lambda plan: (True, f"sort the {plan.settings.sorted_fragments} nearest fragments per pixel, "
                                     f"blend the rest"),
                 lambda g, t, p: FragmentListResolvePass(g, t, p.settings.sorted_fragments),
                 cache_key=lambda p: (p.settings.sorted_fragments,),
                 description="K nearest fragments sorted, the rest blended; premultiplied RGBA"),
    ),
    storage_bytes=storage_bytes,
    reports=("fragment_lists", "fragment_shading"),
    sweep=_sweep,
    blender_id="LISTS",
    reference=True,
)
