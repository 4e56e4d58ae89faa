"""The frame graph: which passes a frame needs, run in order, the rest left out -- and the
report that says why for every pass.

The pass list is data (``DEFAULT_PASSES``, immutable): each PassSpec has a ``decide`` and a
``create``; a pass ``over`` raster or volume objects runs once per such object. A pass may say
that last frame's output still holds (``RenderPass.kept``): it is then left out, with that
reason. Passes talk through ``FrameState`` (layers, shadow atlas, stats); what a pass keeps
between frames lives in the pass object or in the hair object's state, both the renderer's.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Optional

import numpy as np

from ..gpu.gl_context import GpuContext, Tier
from .lod import LodChoice
from . import techniques
from .passes import AmbientOcclusionPass, LightDepthPass, LodCompositePass, RaymarchPass, RenderPass, VoxelizePass
from .passes.mesh_light_depth import MeshLightDepthPass
from .passes.mesh_surfaces import MeshSurfacePass
from .passes.light_depth import casters
from .passes.voxelize import describe_voxelize
from .settings import Settings
from .view import View


@dataclass
class Frame:
    """color (H,W,4) float32 linear premultiplied; depth (H,W) camera-space depth of the nearest
    hair (background = Settings.background_depth); coverage (H,W) alpha; aovs: 'shadow'
    (shadow visibility of the nearest fragment, 1 without hair), 'fragments' (fragments per
    pixel), 'ao' (local ambient occlusion of the nearest fragment, 1 without hair; only in
    frames where the ambient_occlusion pass ran); report (see Renderer.render). Row 0 is the
    top of the image. An image the caller did not ask to read is None (aovs: absent)."""

    color: Optional[np.ndarray]
    depth: Optional[np.ndarray]
    coverage: Optional[np.ndarray]
    aovs: dict
    report: dict

    @property
    def alpha(self) -> Optional[np.ndarray]:
        return self.coverage


@dataclass
class FrameObject:
    """One hair object as this frame sees it (the passes' view of the renderer's state)."""

    name: str
    strands: object                  # StrandSet
    state: object                    # renderer.ObjectState
    token: Optional[tuple]           # (version, positions_version); None: unversioned
    lod: LodChoice
    bbox: tuple
    look: object = None              # object_look.ObjectLook: its own, or the frame's Settings'
    hair_color: tuple = (0.0, 0.0, 0.0)
    volume_resolution: int = 0
    volume_stride: int = 1
    ambient_occlusion: object = None  # AmbientOcclusionGrid, once the AO pass ran or kept it
    volume_grid: object = None        # VoxelGrid, once the voxelize pass ran or kept it
    volume_report: Optional[dict] = None
    invisible: bool = False           # every point fully transparent: no pass draws it
    subdivisions: int = 1             # pieces per control segment drawn (curve_subdivision.py)


@dataclass
class FramePlan:
    """What the graph knows before running anything; passes decide from this."""

    view: View
    lights: list
    shaded_lights: list
    shadow_lights: list          # indices into shaded_lights that get a depth map
    settings: Settings
    tier: Tier
    context_tier: Tier
    mode: str                    # the drawing technique's mode (techniques.by_mode) | "none"
    mode_reason: str
    raster: list                 # FrameObjects drawn as strands (band objects included)
    volume: list                 # FrameObjects raymarched, far to near (band objects included)
    objects: list                # every FrameObject, in the caller's order
    bbox: tuple = ()             # of the raster objects (the shadow cameras' fit)
    host: bool = False
    notes: list = field(default_factory=list)
    meshes: list = field(default_factory=list)   # mesh_buffers.FrameMesh: the scene's meshes with triangles


@dataclass
class FrameState:
    """Everything a pass may read or leave for the next ones during one frame."""

    gpu: GpuContext
    plan: FramePlan
    target: object                   # HostTarget or the renderer's own ColorDepthTarget
    target_viewport: tuple
    raster_layer: object             # targets.FrameTargets
    volume_layer: object             # targets.ColorDepthTarget
    fallbacks: object                # fallback_textures.FallbackTextures
    shading_block: object = None     # the frame's shading parameters (gpu.uniforms.UniformBlock, SHADING_BLOCK)
    camera_block: object = None      # the frame's camera (gpu.uniforms.UniformBlock, CAMERA_BLOCK)
    last_volume_rect: Optional[tuple] = None
    volume_rect: Optional[tuple] = None
    composite_rect: tuple = ()
    shadow: Optional[object] = None  # light_depth.ShadowAtlas once the depth maps ran or were kept
    mesh_shadow: Optional[object] = None  # the meshes' ShadowAtlas once mesh_light_depth ran or kept it
    mesh_layer: Optional[object] = None   # targets.MeshLayer of a headless frame with meshes
    storage: dict = field(default_factory=dict)  # what a technique's passes hand on, by technique mode
    uploaded_bytes: int = 0
    stats: dict = field(default_factory=dict)
    slices: Optional[object] = None  # slicing.Slices: strand draws cut into calls (None: whole)


Decision = tuple  # (ran: bool, reason: str)


@dataclass(frozen=True)
class PassSpec:
    name: str
    decide: Callable               # (plan) -> Decision, or (plan, FrameObject | None) for per-object passes
    create: Callable[[GpuContext, Tier, FramePlan], RenderPass]
    over: str = "frame"            # "frame" | "raster" | "volume": once, or once per such object
    cache_key: Callable[[FramePlan], tuple] = lambda plan: ()
    description: str = ""


# ---- decisions -----------------------------------------------------------------------------

def _no_shadow_light(plan: FramePlan) -> str:
    """Why no light of the frame casts a shadow ("" when one does)."""
    if not plan.lights:
        return "no lights: nothing casts a shadow"
    if not plan.settings.shadows:
        return "shadows turned off in Settings"
    return "" if plan.shadow_lights else "no light casts shadows"


def _decide_light_depth(plan: FramePlan) -> Decision:
    if plan.mode == "none":
        return False, "no strands to shadow"
    if _no_shadow_light(plan):
        return False, _no_shadow_light(plan)
    if not casters(plan):
        return False, "no raster object's look casts shadows"
    size = plan.settings.shadow_map_size
    kinds = ", ".join(plan.shaded_lights[i].kind for i in plan.shadow_lights)
    return True, f"ADSM depth map for {len(plan.shadow_lights)} light(s) ({kinds}), {size}x{size} each"


def _decide_mesh_light_depth(plan: FramePlan) -> Decision:
    if not plan.meshes:
        return False, "no meshes in the frame"
    if not plan.settings.meshes_cast_shadows:
        return False, "meshes cast no shadows (Settings.meshes_cast_shadows off)"
    if not plan.raster:
        return False, "no strands for the meshes to shadow"
    if _no_shadow_light(plan):
        return False, _no_shadow_light(plan)
    size = plan.settings.shadow_map_size
    return True, (f"opaque depth of {len(plan.meshes)} mesh(es) for {len(plan.shadow_lights)} light(s), "
                  f"{size}x{size} each, onto the strands")


def _decide_mesh_surfaces(plan: FramePlan) -> Decision:
    if not plan.meshes:
        return False, "no meshes in the frame"
    shadowed = plan.settings.hair_shadow_on_meshes and _decide_light_depth(plan)[0]
    if not plan.settings.meshes_in_image and not plan.host:
        return True, (f"depth of {len(plan.meshes)} mesh(es) (the hair behind them is hidden) and the share of "
                      f"their light the hair's shadow leaves (AOV mesh_shadow), for a host that draws them")
    if plan.host:
        if not shadowed:
            return False, "left out: the host draws its own meshes, and no hair shadow falls on them"
        return True, f"the hair's deep shadow multiplied onto the host's {len(plan.meshes)} mesh(es)"
    triangles = sum(m.mesh.triangle_count for m in plan.meshes)
    shade = ", darkened by the hair's deep shadow" if shadowed else ""
    return True, (f"{len(plan.meshes)} mesh(es), {triangles} triangles: depth first (the hair behind "
                  f"them is hidden), Lambert under {len(plan.shaded_lights)} light(s){shade}")


def _decide_ambient_occlusion(plan: FramePlan, obj) -> Decision:
    if not plan.settings.ambient_occlusion:
        return False, "ambient occlusion not asked"
    if obj is None:
        return False, "no strands to occlude"
    reason = f"local AO from a {plan.settings.ao_resolution}\u00b3 strand density grid"
    if not plan.tier.compute:
        reason += f", voxelized on the CPU (tier {plan.tier.name} has no compute)"
    return True, reason


def left_out(plan: FramePlan) -> str:
    """Why a technique's passes are left out: no strands, or the technique that draws them."""
    if plan.mode == "none":
        return "no strands"
    drawing = techniques.by_mode(plan.mode)
    who = drawing.drawn_by if drawing is not None else f"mode {plan.mode}"
    return f"left out: {who}: {plan.mode_reason}"


def technique_decide(technique, decide: Callable) -> Callable:
    """A technique's pass decision: its own ``decide`` while its mode draws, else left out."""
    def decided(plan: FramePlan) -> Decision:
        if plan.mode != technique.mode:
            return False, left_out(plan)
        return decide(plan)
    decided.technique = technique.name
    return decided


def _no_volume_reason(plan: FramePlan) -> str:
    if not plan.objects:
        return "no hair objects"
    if len(plan.objects) == 1:
        return f"every object drew raster ({plan.objects[0].lod.reason})"
    return "every object drew raster"


def _decide_voxelize(plan: FramePlan, obj) -> Decision:
    if obj is None:
        return False, _no_volume_reason(plan)
    return True, describe_voxelize(plan, obj)


def _decide_raymarch(plan: FramePlan, obj) -> Decision:
    if obj is None:
        return False, _no_volume_reason(plan)
    skipping = ("with min/max mip empty-space skipping" if plan.settings.volume_empty_space_skipping
                and plan.tier.compute else "brute force")
    band = f", in the pixels its strands leave ({obj.lod.raster_weight:.2f} raster)" if obj.lod.lod == "blend" else ""
    return True, f"isosurface march {skipping}{band}"


def _decide_composite(plan: FramePlan) -> Decision:
    layers = int(bool(plan.raster)) + int(bool(plan.volume))
    if plan.host:
        return True, f"depth-sorted over of {layers} layer(s) onto the host's framebuffer, depth-tested"
    if plan.meshes and plan.settings.meshes_in_image:
        return True, f"depth-sorted over of {layers} hair layer(s) onto the mesh layer"
    if layers == 2:
        return True, "depth-sorted over of the strand and volume layers"
    return False, "left out: one layer, nothing to composite (read as drawn)"


_LEADING: tuple = (
    PassSpec("light_depth_maps", _decide_light_depth, lambda g, t, p: LightDepthPass(g, t),
             description="light-space depth of the raster objects per light (approximated deep shadow maps)"),
    PassSpec("mesh_light_depth", _decide_mesh_light_depth, lambda g, t, p: MeshLightDepthPass(g, t),
             description="light-space depth of the scene's meshes per light (their opaque shadow on the strands)"),
    PassSpec("mesh_surfaces", _decide_mesh_surfaces, lambda g, t, p: MeshSurfacePass(g, t),
             description="the scene's meshes, depth-tested and lit, the hair's shadow on them (headless); "
                         "only that shadow over a host's own meshes"),
    PassSpec("ambient_occlusion", _decide_ambient_occlusion, lambda g, t, p: AmbientOcclusionPass(g, t),
             over="raster",
             description="strand density grid per raster object (vertex voxelization, 3^3 mean) for "
                         "local AO on the ambient and diffuse terms; AOV 'ao'"),
)

_TRAILING: tuple = (
    PassSpec("voxelize", _decide_voxelize, lambda g, t, p: VoxelizePass(g, t), over="volume",
             description="strand density and tangents per volume object (far level of detail)"),
    PassSpec("volume_raymarch", _decide_raymarch, lambda g, t, p: RaymarchPass(g, t), over="volume",
             description="isosurface raymarch of each volume object, far to near, into the volume layer"),
    PassSpec("lod_composite", _decide_composite, lambda g, t, p: LodCompositePass(g, t),
             description="strand and volume layers by depth into the frame's target"),
)


def technique_passes() -> tuple:
    """Every registered technique's passes, the fallback's first, each deciding by its technique."""
    ordered = sorted(techniques.REGISTRY.values(), key=lambda t: t.blends)
    return tuple(replace(spec, decide=technique_decide(t, spec.decide)) for t in ordered for spec in t.passes)


_DEFAULT_CACHE: list = [None, None]   # (registry version, pass tuple)


def default_passes() -> tuple:
    """The frame graph's pass list for the registered techniques (the same tuple while the
    registry is unchanged): light depth and AO, the techniques' passes, the volume, the composite."""
    if _DEFAULT_CACHE[0] != techniques.version():
        _DEFAULT_CACHE[:] = [techniques.version(), _LEADING + technique_passes() + _TRAILING]
    return _DEFAULT_CACHE[1]


def __getattr__(name: str):
    if name == "DEFAULT_PASSES":     # the pass list of the techniques registered now
        return default_passes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def with_pass(passes: tuple, spec: PassSpec, before: Optional[str] = None, after: Optional[str] = None) -> tuple:
    """A new pass list with ``spec`` inserted (the given list is not changed)."""
    names = [p.name for p in passes]
    if spec.name in names:
        raise ValueError(f"a pass named {spec.name!r} is already in the graph")
    out = list(passes)
    if before is not None:
        out.insert(names.index(before), spec)
    elif after is not None:
        out.insert(names.index(after) + 1, spec)
    else:
        out.append(spec)
    return tuple(out)


def run_passes(passes: tuple, plan: FramePlan, frame: FrameState, pass_object, timers) -> list:
    """Run what the plan needs; one record per pass (per object for per-object passes)."""
    records = []
    for spec in passes:
        if spec.over == "frame":
            steps = [(None, spec.decide(plan))]
        else:
            objects = plan.raster if spec.over == "raster" else plan.volume
            steps = [(o, spec.decide(plan, o)) for o in objects] or [(None, spec.decide(plan, None))]
        for obj, (ran, reason) in steps:
            gpu_ms = 0.0
            if ran:
                runner = pass_object(spec, plan)
                kept = runner.kept(frame, obj) if plan.settings.keep_outputs else None
                if kept is not None:
                    ran, reason = False, kept
                else:
                    gpu_ms = timers.measure(spec.name, lambda: runner.run(frame, obj))
            record = {"name": spec.name, "ran": bool(ran), "reason": reason, "gpu_ms": float(round(gpu_ms, 4))}
            if obj is not None and spec.over != "frame":
                record["object"] = obj.name
            records.append(record)
    return records
