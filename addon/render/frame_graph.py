"""The frame graph: from StrandSet(s), View, Lights and Settings, decide which passes this
frame needs, run them, leave the rest out, and say why for every pass.

``render_frame`` is the one entry point. The pass list is data (``DEFAULT_PASSES``): a
later pass (voxelize, raymarch, LoD blend, ambient occlusion) is a PassSpec with a
``decide(plan)`` and a ``create(gpu, tier, plan)``, inserted with ``FrameGraph.insert_pass``
or ``register_pass``; passes talk through ``FrameState`` (targets, shadow atlas, stats).
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence, Union

import numpy as np

from ..strands import StrandSet, concatenate
from .gl_context import GpuContext, Tier, as_gpu_context
from .lights import Light
from .passes import (AmbientOcclusionPass, FragmentListBuildPass, FragmentListResolvePass, FrameState, LightDepthPass,
                     OpaqueStrandPass, RenderPass)
from .settings import MAX_LIGHTS, Settings
from .strand_buffers import StrandBuffers
from .targets import FrameTargets
from .lod import choose_lod, composite_layers, dither_mask, projected_size_px
from .view import View
from .volume.layer import render_volume_layer

TIMER_SATURATED = 0xFFFFFFFF  # moderngl reads GL_TIME_ELAPSED as 32 bits: > 4.29 s saturates


@dataclass
class Frame:
    """color (H,W,4) float32 linear premultiplied; depth (H,W) camera-space depth of the nearest
    hair fragment (background = Settings.background_depth); coverage (H,W) alpha; aovs: 'shadow'
    (shadow visibility of the nearest fragment, 1 without hair), 'fragments' (fragments per
    pixel), 'ao' (local ambient occlusion of the nearest fragment, 1 without hair; only in
    frames where the ambient_occlusion pass ran); report (see FrameGraph.render). Row 0 is the
    top of the image."""

    color: np.ndarray
    depth: np.ndarray
    coverage: np.ndarray
    aovs: dict
    report: dict

    @property
    def alpha(self) -> np.ndarray:
        return self.coverage


@dataclass
class FramePlan:
    """What the graph knows before running anything; passes decide from this."""

    strands: StrandSet
    view: View
    lights: list
    shaded_lights: list
    shadow_lights: list          # indices into shaded_lights that get a depth map
    settings: Settings
    tier: Tier
    context_tier: Tier
    mode: str                    # "fragment_lists" | "opaque" | "none"
    mode_reason: str
    lod: str = "raster"
    bbox: tuple = ()
    notes: list = field(default_factory=list)


Decision = tuple  # (ran: bool, reason: str)


@dataclass
class PassSpec:
    name: str
    decide: Callable[[FramePlan], Decision]
    create: Optional[Callable[[GpuContext, Tier, FramePlan], RenderPass]] = None
    cache_key: Callable[[FramePlan], tuple] = lambda plan: ()
    description: str = ""


# ---- decisions -----------------------------------------------------------------------------

def _decide_light_depth(plan: FramePlan) -> Decision:
    if plan.mode == "none":
        return False, "no strands to shadow"
    if not plan.lights:
        return False, "no lights: nothing casts a shadow"
    if not plan.settings.shadows:
        return False, "shadows turned off in Settings"
    if not plan.shadow_lights:
        return False, "no light casts shadows"
    size = plan.settings.shadow_map_size
    kinds = ", ".join(plan.shaded_lights[i].kind for i in plan.shadow_lights)
    return True, f"ADSM depth map for {len(plan.shadow_lights)} light(s) ({kinds}), {size}x{size} each"


def _decide_ambient_occlusion(plan: FramePlan) -> Decision:
    if not plan.settings.ambient_occlusion:
        return False, "ambient occlusion not asked"
    if plan.mode == "none":
        return False, "no strands to occlude"
    reason = f"local AO from a {plan.settings.ao_resolution}\u00b3 strand density grid"
    if not plan.tier.compute:
        reason += f", voxelized on the CPU (tier {plan.tier.name} has no compute)"
    return True, reason


def _create_ambient_occlusion(gpu: GpuContext, tier: Tier, plan: FramePlan) -> RenderPass:
    return AmbientOcclusionPass(gpu, tier)


def _decide_opaque(plan: FramePlan) -> Decision:
    if plan.mode == "opaque":
        return True, plan.mode_reason
    if plan.mode == "none":
        return False, "no strands"
    return False, "fragment lists draw the strands: " + plan.mode_reason


def _decide_list_build(plan: FramePlan) -> Decision:
    if plan.mode == "fragment_lists":
        return True, plan.mode_reason
    if plan.mode == "none":
        return False, "no strands"
    return False, "no linked lists: " + plan.mode_reason


def _decide_list_resolve(plan: FramePlan) -> Decision:
    ran, reason = _decide_list_build(plan)
    if ran:
        return True, f"sort the {plan.settings.sorted_fragments} nearest fragments per pixel, blend the rest"
    return False, reason


DEFAULT_PASSES: list = [
    PassSpec("light_depth_maps", _decide_light_depth, lambda g, t, p: LightDepthPass(g, t),
             description="light-space depth of the hair per light (approximated deep shadow maps)"),
    PassSpec("ambient_occlusion", _decide_ambient_occlusion, _create_ambient_occlusion,
             description="strand density grid (vertex voxelization, 3^3 mean) for local AO on "
                         "the ambient and diffuse terms; AOV 'ao'"),
    PassSpec("opaque_strands", _decide_opaque, lambda g, t, p: OpaqueStrandPass(g, t),
             description="expanded strand quads, Kajiya-Kay + ADSM, depth-tested"),
    PassSpec("strand_fragment_lists", _decide_list_build, lambda g, t, p: FragmentListBuildPass(g, t),
             description="expanded strand quads, shaded with coverage alpha, appended to per-pixel lists"),
    PassSpec("fragment_list_resolve", _decide_list_resolve,
             lambda g, t, p: FragmentListResolvePass(g, t, p.settings.sorted_fragments),
             cache_key=lambda p: (p.settings.sorted_fragments,),
             description="K nearest fragments sorted, the rest blended; premultiplied RGBA"),
]


def register_pass(spec: PassSpec, before: Optional[str] = None, after: Optional[str] = None):
    """Add a pass to every FrameGraph made afterwards."""
    _insert(DEFAULT_PASSES, spec, before, after)


def _insert(passes: list, spec: PassSpec, before, after):
    names = [p.name for p in passes]
    if spec.name in names:
        raise ValueError(f"a pass named {spec.name!r} is already in the graph")
    if before is not None:
        passes.insert(names.index(before), spec)
    elif after is not None:
        passes.insert(names.index(after) + 1, spec)
    else:
        passes.append(spec)


# ---- the graph -----------------------------------------------------------------------------

def _as_objects(strands) -> list:
    """The frame's hair objects: one StrandSet each (empty ones dropped)."""
    sets = [strands] if isinstance(strands, StrandSet) else list(strands)
    return [s for s in sets if s.strand_count] or sets[:1]


def _as_strands(strands) -> StrandSet:
    if isinstance(strands, StrandSet):
        return strands
    sets = list(strands)
    if len(sets) == 1:
        return sets[0]
    return concatenate(sets)


def _is_opaque(strands: StrandSet, settings: Settings) -> bool:
    if settings.opaque is not None:
        return bool(settings.opaque)
    t = strands.transparency
    return t is None or len(t) == 0 or float(np.max(t)) <= settings.opaque_threshold


class FrameGraph:
    """Per-context renderer state: pass objects, strand buffers and targets, reused between
    frames. ``render`` returns a Frame."""

    def __init__(self, gpu: GpuContext, passes: Optional[Sequence[PassSpec]] = None):
        self.gpu = gpu
        self.passes = list(DEFAULT_PASSES if passes is None else passes)
        self._pass_objects: dict = {}
        self._buffers: Optional[StrandBuffers] = None
        self._targets: Optional[FrameTargets] = None
        self._queries: dict = {}
        self._lod_state: dict = {}  # object name → level it drew last frame (hysteresis)

    def insert_pass(self, spec: PassSpec, before: Optional[str] = None, after: Optional[str] = None):
        _insert(self.passes, spec, before, after)

    # -- planning -------------------------------------------------------------------------
    def plan(self, strands: StrandSet, view: View, lights: Sequence[Light], settings: Settings) -> FramePlan:
        tier = self.gpu.effective_tier(settings.force_tier)
        lights = list(lights or [])
        shaded = lights[:MAX_LIGHTS]
        notes = []
        if len(lights) > MAX_LIGHTS:
            notes.append(f"{len(lights) - MAX_LIGHTS} light(s) past the first {MAX_LIGHTS} ignored")
        if tier is not self.gpu.tier:
            notes.append(f"tier forced to {tier.name} (context has {self.gpu.tier.name})")
        shadow_lights = [i for i, l in enumerate(shaded) if l.cast_shadow and l.intensity > 0] \
            if settings.shadows else []
        if strands.strand_count == 0:
            mode, reason = "none", "no strands"
        else:
            opaque = _is_opaque(strands, settings)
            if opaque and not settings.coverage_aa:
                mode, reason = "opaque", "hair fully opaque and coverage AA off: depth test, no linked lists"
            else:
                why = "coverage AA" if opaque else "transparent hair"
                if tier.linked_lists:
                    mode, reason = "fragment_lists", f"{why} needs per-pixel linked lists"
                else:
                    mode = "opaque"
                    reason = (f"tier {tier.name} has no linked lists (needs GL 4.3 image atomics and "
                              f"SSBOs): {why} dropped, strands drawn opaque")
                    notes.append(reason)
        bbox = strands.bbox() if strands.strand_count else (np.zeros(3), np.zeros(3))
        return FramePlan(strands, view, lights, shaded, shadow_lights, settings, tier, self.gpu.tier,
                         mode, reason, "raster", bbox, notes)

    # -- resources ------------------------------------------------------------------------
    def _strand_buffers(self, strands: StrandSet, plan: FramePlan) -> StrandBuffers:
        s = plan.settings
        buf = self._buffers
        if buf is not None and buf.matches(strands, plan.tier, s.default_thickness, s.default_color):
            buf.update(strands, s.default_thickness, s.default_color)
            return buf
        if buf is not None:
            buf.release()
        self._buffers = StrandBuffers(self.gpu, strands, plan.tier, s.default_thickness, s.default_color)
        return self._buffers

    def _frame_targets(self, width: int, height: int) -> FrameTargets:
        if self._targets is None or self._targets.size != (width, height):
            if self._targets is not None:
                self._targets.release()
            self._targets = FrameTargets(self.gpu, width, height)
        return self._targets

    def _pass(self, spec: PassSpec, plan: FramePlan) -> RenderPass:
        key = (spec.name, plan.tier.name, spec.cache_key(plan))
        obj = self._pass_objects.get(key)
        if obj is None:
            obj = self._pass_objects[key] = spec.create(self.gpu, plan.tier, plan)
        return obj

    # -- running --------------------------------------------------------------------------
    def _timed(self, name: str, fn, timing: bool) -> float:
        ctx = self.gpu.ctx
        if not timing:
            fn()
            return 0.0
        query = self._queries.get(name)
        if query is None:  # moderngl queries cannot be released: one is kept per pass name
            query = self._queries[name] = ctx.query(time=True)
        t0 = time.perf_counter()
        with query:
            fn()
        ctx.finish()
        cpu_ms = (time.perf_counter() - t0) * 1e3
        elapsed = query.elapsed
        if elapsed is None or elapsed >= TIMER_SATURATED or elapsed < 0:
            return cpu_ms  # the 32-bit timer overflowed (slow software GL): wall time instead
        return elapsed / 1e6

    def render(self, strands, view: View, lights: Sequence[Light] = (),
               settings: Optional[Settings] = None) -> Frame:
        """Choose each hair object's level of detail, draw the raster objects together,
        each volume object by raymarching, both for objects in the transition band, and
        composite by depth. Every pass of either path is in the report, run or left out."""
        settings = settings or Settings()
        objects = _as_objects(strands)
        bboxes = [obj.bbox() if obj.strand_count else None for obj in objects]
        choices = self._choose_lods(objects, bboxes, view, settings)
        if all(c.lod == "raster" for c in choices):
            frame = self._render_raster(_as_strands(objects), view, lights, settings)
            why = (f"every object drew raster ({choices[0].reason})" if len(choices) == 1
                   else "every object drew raster") if choices else "no hair objects"
            frame.report["passes"] += [
                {"name": name, "ran": False, "reason": why, "gpu_ms": 0.0}
                for name in ("voxelize", "volume_raymarch", "lod_composite")]
            frame.report["objects"] = [c.as_report() for c in choices]
            return frame
        return self._render_mixed(objects, bboxes, choices, view, lights, settings)

    def _choose_lods(self, objects: list, bboxes: list, view: View, settings: Settings) -> list:
        choices = []
        for i, (obj, bbox) in enumerate(zip(objects, bboxes)):
            name = obj.name or f"hair {i}"
            size = projected_size_px(obj, view, bbox) if obj.strand_count else 0.0
            choice = choose_lod(name, size, settings, self._lod_state.get(name), obj.meta.get("lod"))
            self._lod_state[name] = choice.lod if choice.lod != "blend" else self._lod_state.get(name)
            choices.append(choice)
        return choices

    def _render_mixed(self, objects, bboxes, choices, view, lights, settings) -> Frame:
        t0 = time.perf_counter()
        tier = self.gpu.effective_tier(settings.force_tier)
        raster = [o for o, c in zip(objects, choices) if c.lod == "raster"]
        layers, records, shadow = [], [], np.ones((view.height, view.width), np.float32)
        notes, base = [], None
        if raster:
            base = self._render_raster(_as_strands(raster), view, lights, settings)
            layers.append((base.color, base.depth))
            shadow = base.aovs["shadow"]
            records += [dict(r, object="raster objects") for r in base.report["passes"]]
            notes += base.report["notes"]
        for obj, bbox, choice in zip(objects, bboxes, choices):
            if choice.lod == "raster":
                continue
            color, depth, recs = render_volume_layer(self.gpu, obj, view, lights, settings, tier,
                                                      choice.projected_px, bbox)
            records += [dict(r, object=choice.name) for r in recs]
            if choice.lod == "blend":
                near = self._render_raster(obj, view, lights, settings)
                records += [dict(r, object=f"{choice.name} (band)") for r in near.report["passes"]]
                mask = dither_mask(view.width, view.height, choice.raster_weight)
                color = np.where(mask[..., None], near.color, color)
                depth = np.where(mask, near.depth, depth)
            layers.append((color, depth))
        t1 = time.perf_counter()
        if len(layers) == 1:
            color, depth = layers[0]
            records.append({"name": "lod_composite", "ran": False,
                            "reason": "left out: one layer, nothing to composite", "gpu_ms": 0.0})
        else:
            color, depth = composite_layers(layers)
            records.append({"name": "lod_composite", "ran": True,
                            "reason": f"depth-sorted over of {len(layers)} layers",
                            "gpu_ms": round((time.perf_counter() - t1) * 1e3, 4)})
        report = {
            "width": view.width, "height": view.height,
            "strands": int(sum(o.strand_count for o in objects)),
            "segments": int(sum(o.segment_count for o in objects)),
            "lod": "auto" if settings.lod == "auto" else settings.lod,
            "tier": tier.name, "context_tier": self.gpu.tier.name, "lights": len(list(lights or [])),
            "passes": records,
            "total_gpu_ms": float(round(sum(r["gpu_ms"] for r in records), 4)),
            "renderer": self.gpu.renderer, "notes": notes,
            "objects": [c.as_report() for c in choices],
            "mixed_wall_ms": round((time.perf_counter() - t0) * 1e3, 3),
        }
        aovs = {"shadow": shadow}
        if base is not None:
            aovs.update({k: v for k, v in base.aovs.items() if k != "shadow"})
        return Frame(color=color, depth=depth.astype(np.float32), coverage=np.ascontiguousarray(color[..., 3]),
                     aovs=aovs, report=report)

    def _render_raster(self, strands: StrandSet, view: View, lights: Sequence[Light],
                       settings: Settings) -> Frame:
        plan = self.plan(strands, view, lights, settings)
        buffers = self._strand_buffers(strands, plan) if plan.mode != "none" else None
        targets = self._frame_targets(view.width, view.height)
        frame = FrameState(self.gpu, plan.tier, plan, buffers, targets)
        ctx = self.gpu.ctx
        previous_fbo = ctx.fbo
        records = []
        clear_ms = self._timed("clear", targets.clear, settings.timing)
        for spec in self.passes:
            ran, reason = spec.decide(plan)
            gpu_ms = 0.0
            if ran and spec.create is not None:
                obj = self._pass(spec, plan)
                gpu_ms = self._timed(spec.name, lambda: obj.run(frame), settings.timing)
            elif ran:
                ran, reason = False, f"{reason} (no implementation registered)"
            records.append({"name": spec.name, "ran": bool(ran), "reason": reason,
                            "gpu_ms": float(round(gpu_ms, 4))})
        images = targets.read(settings.background_depth)
        _restore_framebuffer(previous_fbo)
        report = {
            "width": view.width, "height": view.height,
            "strands": int(strands.strand_count), "segments": int(strands.segment_count),
            "lod": plan.lod, "tier": plan.tier.name, "context_tier": self.gpu.tier.name,
            "mode": plan.mode, "lights": len(plan.shaded_lights),
            "passes": records,
            "total_gpu_ms": float(round(clear_ms + sum(r["gpu_ms"] for r in records), 4)),
            "clear_gpu_ms": float(round(clear_ms, 4)),
            "renderer": self.gpu.renderer,
            "notes": list(plan.notes),
        }
        report.update(frame.stats)
        return Frame(color=images["color"], depth=images["depth"], coverage=images["coverage"],
                     aovs={k: images[k] for k in ("shadow", "fragments", "ao") if k in images},
                     report=report)

    def release(self):
        for obj in self._pass_objects.values():
            obj.release()
        self._pass_objects.clear()
        for res in (self._buffers, self._targets):
            if res is not None:
                res.release()
        self._buffers = self._targets = None


def _restore_framebuffer(fbo):
    """Bind again the framebuffer that was bound before the frame (the viewport's, in Blender),
    unless it is gone (a released one of ours)."""
    if fbo is None or type(getattr(fbo, "mglo", None)).__name__ == "InvalidObject":
        return
    with contextlib.suppress(Exception):  # a framebuffer released elsewhere: nothing to restore
        fbo.use()


def frame_graph_for(ctx=None) -> FrameGraph:
    """The FrameGraph cached on a context (GpuContext, moderngl.Context or None = headless)."""
    gpu = as_gpu_context(ctx)
    graph = gpu.cache.get("frame_graph")
    if graph is None:
        graph = gpu.cache["frame_graph"] = FrameGraph(gpu)
    return graph


def render_frame(strands: Union[StrandSet, Sequence[StrandSet]], view: View,
                 lights: Sequence[Light] = (), settings: Optional[Settings] = None, ctx=None) -> Frame:
    """Render one frame of strand hair. ``ctx``: a GpuContext, a moderngl.Context (e.g. from
    ``moderngl.create_context()`` in a viewport draw handler), or None for a shared headless
    EGL context."""
    graph = frame_graph_for(ctx)
    graph.gpu.make_current()
    return graph.render(strands, view, lights, settings)
