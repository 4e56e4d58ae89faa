"""The renderer: kept by its caller (the CLI for one frame, the viewport for a session, a
regression run for all its frames), it owns every GPU resource a frame needs -- per hair
object under a stable key its strand buffers, AO and volume grids and LoD state, and the
pass objects, layers and targets of the frame graph -- and releases them in ``release``.

The caller says when hair changed: a HairObject's ``version`` (bump it when the topology or
the attributes change: that object is rebuilt) and ``positions_version`` (bump it when only
the points moved: positions and tangents are rewritten in place). Nothing is compared array
by array; an unchanged object costs no upload. A plain StrandSet has no version and is
rebuilt every frame. A HairObject's ``look`` (object_look.ObjectLook) sets what may differ per
object -- colours, highlights, width, LoD, grid size, shadows; None takes the frame's Settings.
A new look re-sends nothing but, when its base colour, strand diameter or tier changed, that
object's strand buffers (both are baked into them).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Sequence

import numpy as np

from ..gpu import gl_state
from ..gpu.gl_context import GpuContext, as_gpu_context
from ..gpu.timers import TimerPool
from ..gpu.uniforms import UniformBlock
from ..strands import StrandSet
from .frame_graph import Frame, FrameObject, FramePlan, FrameState, PassSpec, default_passes, run_passes, with_pass
from .fallback_textures import FallbackTextures
from .lights import Light
from .passes.strand_shading import drawn_segments
from .lod import choose_lod, projected_size_px, strand_width_px, with_share
from .curve_subdivision import longest_segment, subdivisions
from .thinning import groom_depth
from .object_look import ObjectLook, volume_colour
from .hand_over import leanly_read
from .passes.voxelize import grid_resolution, strand_stride
from .settings import MAX_LIGHTS, Settings, SettingsError
from .passes.frame_camera import camera_values
from .shader_interface import CAMERA_BLOCK, CAMERA_BLOCK_NAME, SHADING_BLOCK, SHADING_BLOCK_NAME, UBO
from .strand_buffers import StrandBuffers
from .strand_mode import frame_mode, is_invisible
from .mesh_buffers import MeshPool
from .targets import ColorDepthTarget, FrameTargets, HostTarget, MeshLayer, Readback
from .view import View, ViewError
from .volume.object_grid import ObjectGrid
from .volume.voxelize import accumulator_bytes, largest_resolution

READABLE = ("color", "depth", "coverage", "shadow", "fragments", "ao")
MESH_AOVS = ("mesh_shadow", "mesh_depth")   # frames whose meshes are not in the image (a host draws them)


@dataclass(frozen=True)
class HairObject:
    """One hair object of a frame under a stable ``key`` (its name in the report)."""

    key: str
    strands: StrandSet
    version: Optional[int] = None     # None: unversioned, rebuilt every frame
    positions_version: int = 0
    look: Optional[ObjectLook] = None  # None: the frame's Settings

    @property
    def token(self) -> Optional[tuple]:
        return None if self.version is None else (self.version, self.positions_version)


def gpu_state_change(previous: Optional[tuple], token: Optional[tuple], first: bool) -> str:
    """What an object's GPU state needs this frame, from the versions alone."""
    if first:
        return "built"
    if token is None or previous is None:
        return "rebuilt"
    if token == previous:
        return "reused"
    return "positions updated" if token[0] == previous[0] else "rebuilt"


class ObjectState:
    """One hair object's GPU state, kept between frames."""

    def __init__(self, gpu: GpuContext):
        self.gpu = gpu
        self.token: Optional[tuple] = None
        self.buffers: Optional[StrandBuffers] = None
        self._buffers_for = None
        self.ao = ObjectGrid(gpu, tangents=False)
        self.ao_grid = None
        self.ao_stats: dict = {}
        self.volume = ObjectGrid(gpu, tangents=True)
        self.lod_previous: Optional[str] = None
        self.volume_choice: Optional[tuple] = None  # (look's resolution, grid, stride) last used
        self._memo: dict = {}

    def memo(self, name: str, key: tuple, compute):
        """``compute()`` once per key (a key led by None, unversioned hair: every call)."""
        if key[0] is None:
            return compute()
        hit = self._memo.get(name)
        if hit is None or hit[0] != key:
            hit = self._memo[name] = (key, compute())
        return hit[1]

    def sync_buffers(self, hair: HairObject, change: str, tier, look: ObjectLook) -> tuple:
        """Bring the strand buffers to this frame's hair and look; returns (bytes uploaded,
        whether they were rebuilt)."""
        defaults = (look.strand_diameter, look.base_color)
        build_for = (hair.version, tier.name, *defaults)
        buffers = self.buffers
        if (buffers is None or change in ("built", "rebuilt") or build_for != self._buffers_for
                or not buffers.matches(hair.strands, tier, *defaults)):
            if buffers is not None:
                buffers.release()
            self.buffers = StrandBuffers(self.gpu, hair.strands, tier, *defaults)
            self._buffers_for = build_for
            return self.buffers.uploaded_bytes, True
        if change == "positions updated":
            before = buffers.uploaded_bytes
            buffers.write_positions(hair.strands)
            return buffers.uploaded_bytes - before, False
        return 0, False

    def release(self):
        if self.buffers is not None:
            self.buffers.release()
            self.buffers = None
        self.ao.release()
        self.volume.release()


def _union_bbox(objects: list) -> tuple:
    if not objects:
        return np.zeros(3), np.zeros(3)
    lo = np.min([o.bbox[0] for o in objects], axis=0)
    hi = np.max([o.bbox[1] for o in objects], axis=0)
    return lo, hi


def _camera_depth(view: View, bbox: tuple) -> float:
    centre = (np.asarray(bbox[0], np.float64) + bbox[1]) / 2.0
    return float(-(view.view_matrix @ np.append(centre, 1.0))[2])


class Renderer:
    """``render(objects, view, lights, settings, target=None, read=())`` returns the Frame."""

    def __init__(self, ctx=None, passes: Optional[Sequence[PassSpec]] = None):
        self.gpu = as_gpu_context(ctx)
        self.passes = tuple(default_passes() if passes is None else passes)
        self.timers = TimerPool(self.gpu.ctx, wall=self.gpu.software)
        self.fallbacks = FallbackTextures(self.gpu.ctx)
        self._shading_block: Optional[UniformBlock] = None      # made in the first frame (context current)
        self._camera_block: Optional[UniformBlock] = None       # likewise
        self._states: dict = {}
        self._meshes = MeshPool(self.gpu)
        self._pass_objects: dict = {}
        self._layers: dict = {}
        self._last_rects: dict = {}
        self._last_host: Optional[tuple] = None   # (FrameState, report) of the last frame drawn into a HostTarget
        self.slices = None       # slicing.Slices for the frames drawn now (a worker's refinement), else None

    def insert_pass(self, spec: PassSpec, before: Optional[str] = None, after: Optional[str] = None):
        self.passes = with_pass(self.passes, spec, before, after)

    def forget(self, key: str) -> None:
        """Release the state of a hair object that is gone (deleted in the scene)."""
        state = self._states.pop(key, None)
        self._last_host = None
        if state is not None:
            state.release()

    # -- a frame ----------------------------------------------------------------------------
    def render(self, objects, view: View, lights: Sequence[Light] = (), settings: Optional[Settings] = None,
               target: Optional[HostTarget] = None, read: Sequence[str] = (), meshes: Sequence = (),
               hand_over: bool = False) -> Frame:
        """Draw the hair objects (HairObjects, or StrandSets: unversioned) into ``target`` (the
        host's framebuffer; None: the renderer's own) and read back the images ``read`` names
        (color, depth, coverage, shadow, fragments, ao). ``meshes`` (meshes.SceneMesh): the
        scene's meshes, drawn with the hair (they hide it, shadow it and take its shadow) --
        into a host target only their share of the hair's shadow, the host draws them. The
        colour, coverage and depth hold hair and meshes; the AOVs stay the hair's. The report
        lists every pass, run or left out with the reason, each object's LoD and GPU state, the
        meshes drawn, and the bytes uploaded and read back. ``hand_over``: the hair's rectangle only,
        colour as half floats, where the frame allows (hand_over.py; the report's ``hand_over_rect``)."""
        settings = settings if settings is not None else Settings()
        if not isinstance(settings, Settings):
            raise SettingsError(f"expected Settings, got {type(settings).__name__}")
        if not isinstance(view, View):
            raise ViewError(f"expected a View, got {type(view).__name__}")
        limit = self.gpu.max_texture_size
        if max(view.width, view.height) > limit:
            # Every layer is a texture of the view's size: past the limit GL makes an incomplete
            # framebuffer, and moderngl's "framebuffer is not complete" names neither the size nor why.
            raise ViewError(f"view size {view.width}x{view.height} is larger than this GPU draws: "
                            f"at most {limit} pixels a side (GL_MAX_TEXTURE_SIZE)")
        read = tuple(read)
        unknown = sorted(set(read) - set(READABLE) - set(MESH_AOVS))
        if unknown:
            raise SettingsError(f"cannot read {', '.join(unknown)}: choose from {', '.join(READABLE + MESH_AOVS)}")
        if read and target is not None:
            raise SettingsError("a frame drawn into a HostTarget is the host's: read nothing back")
        hair = self._hair_objects(objects)
        self.gpu.make_current()
        self._last_host = None
        with gl_state.preserved():
            frame, records, changes = self._draw(hair, view, list(lights or []), settings, target, read, meshes)
            if self.slices is not None:
                self.slices.settle()
            readback = Readback()
            images = (leanly_read(frame, read, readback) if hand_over else None) or self._read(frame, read, readback)
        result = self._frame(frame, records, changes, images, readback.bytes, target)
        result.report.update({"hand_over_rect": images["rect"]} if "rect" in images else {})
        if target is not None:
            self._last_host = (frame, result.report)
        return result

    def composite_again(self, target: HostTarget) -> Optional[dict]:
        """The last frame's layers composited again onto ``target``, nothing drawn: for a host
        that redraws while nothing changed (the caller knows; the renderer compares nothing).
        Its report, with ``composited_again`` and that pass's time; None when the last frame was
        not drawn into a host target of this size (or an object was forgotten since)."""
        if self._last_host is None:
            return None
        frame, report = self._last_host
        if target.size != (frame.plan.view.width, frame.plan.view.height):
            return None
        spec = next(s for s in self.passes if s.name == "lod_composite")
        again = replace(frame, target=target, target_viewport=tuple(target.viewport or target.framebuffer.viewport))
        self.gpu.make_current()
        with gl_state.preserved():
            ms = self.timers.measure(spec.name, lambda: self._pass(spec, frame.plan).run(again))
        return dict(report, composited_again=True, composite_again_gpu_ms=float(round(ms, 4)))

    def _hair_objects(self, objects) -> list:
        if isinstance(objects, (StrandSet, HairObject)):
            objects = [objects]
        out, keys = [], set()
        for i, obj in enumerate(objects):
            if isinstance(obj, StrandSet):
                obj = HairObject(obj.name or f"hair {i}", obj)
            if not isinstance(obj, HairObject):
                raise SettingsError(f"hair object {i}: expected a HairObject or StrandSet, got {type(obj).__name__}")
            if obj.key in keys:
                raise SettingsError(f"two hair objects share the key {obj.key!r}")
            if obj.look is not None and not isinstance(obj.look, ObjectLook):
                raise SettingsError(f"hair object {obj.key!r}: expected an ObjectLook, got {type(obj.look).__name__}")
            keys.add(obj.key)
            out.append(obj)
        return out

    def _draw(self, hair: list, view: View, lights: list, settings: Settings, target, read: tuple,
              meshes) -> tuple:
        tier = self.gpu.effective_tier(settings.force_tier)
        self.timers.enabled = settings.timing
        plan, changes, uploaded = self._plan(hair, view, lights, settings, tier, target)
        plan.meshes, sent = self._meshes.frame_meshes(meshes)
        uploaded += sent
        frame = self._frame_state(plan, target, read)
        frame.uploaded_bytes = uploaded
        clear_ms = self.timers.measure("clear", lambda: self._clear_layers(frame))
        records = run_passes(self.passes, plan, frame, self._pass, self.timers)
        self._last_rects["volume"] = frame.volume_rect
        frame.stats["clear_gpu_ms"] = float(round(clear_ms, 4))
        return frame, records, changes

    def _plan(self, hair: list, view: View, lights: list, settings: Settings, tier, target) -> tuple:
        notes = []
        if len(lights) > MAX_LIGHTS:
            notes.append(f"{len(lights) - MAX_LIGHTS} light(s) past the first {MAX_LIGHTS} ignored")
        if tier is not self.gpu.tier:
            notes.append(f"tier forced to {tier.name} (context has {self.gpu.tier.name})")
        if self.gpu.tier.missing():
            code = self.gpu.ctx.version_code
            notes.append(f"OpenGL {code // 100}.{code // 10 % 10} (tier {self.gpu.tier.name}, macOS stops at 4.1): "
                         f"no {', no '.join(self.gpu.tier.missing())}")
        shaded = lights[:MAX_LIGHTS]
        shadow_lights = [i for i, l in enumerate(shaded) if l.cast_shadow and l.intensity > 0] \
            if settings.shadows else []
        frame_objects, changes, uploaded = [], {}, 0
        frame_look = ObjectLook.of(settings)
        for obj in hair:
            fo, change, sent = self._frame_object(obj, obj.look or frame_look, view, settings, tier, notes)
            frame_objects.append(fo)
            changes[obj.key] = change
            uploaded += sent
        drawn = [o for o in frame_objects if o.strands.strand_count and not o.invisible]
        raster = [o for o in drawn if o.lod.lod in ("raster", "blend")]
        volume = sorted((o for o in drawn if o.lod.lod in ("volume", "blend")),
                        key=lambda o: -_camera_depth(view, o.bbox))
        mode, reason = frame_mode(raster, tier, settings, notes)
        plan = FramePlan(view, lights, shaded, shadow_lights, settings, tier, self.gpu.tier, mode, reason,
                         raster, volume, frame_objects, _union_bbox(raster), target is not None, notes)
        return plan, changes, uploaded

    def _frame_object(self, obj: HairObject, look: ObjectLook, view: View, settings: Settings, tier,
                      notes: list) -> tuple:
        first = obj.key not in self._states
        state = self._states.get(obj.key) or self._states.setdefault(obj.key, ObjectState(self.gpu))
        token = obj.token
        change = gpu_state_change(state.token, token, first)
        state.token = token
        strands = obj.strands
        override = look.lod if look.lod != "auto" else strands.meta.get("lod")
        if not strands.strand_count:
            lod = choose_lod(obj.key, 0.0, settings, state.lod_previous, override, look)
            return FrameObject(obj.key, strands, state, token, lod, (np.zeros(3), np.zeros(3)), look), change, 0
        bbox = state.memo("bbox", (token,), strands.bbox)
        size = projected_size_px(strands, view, bbox)
        lod = choose_lod(obj.key, size, settings, state.lod_previous, override, look)
        if lod.lod != "blend":
            state.lod_previous = lod.lod
        diameter, layers = state.memo("thickness", (token, look.strand_diameter), lambda: groom_depth(strands, look.strand_diameter, bbox))
        lod = with_share(lod, strand_width_px(size, diameter, bbox),
                         strand_width_px(settings.shadow_map_size, diameter, bbox), layers, settings, look)
        fo = FrameObject(obj.key, strands, state, token, lod, bbox, look)
        fo.subdivisions = subdivisions(strands, view, bbox, state.memo("longest", (token,), lambda: longest_segment(strands)))
        if state.memo("invisible", (token, settings.opaque_threshold), lambda: is_invisible(strands, settings)):
            # Lists and ShortCut would composite nothing of it, but forced-opaque strands (and the
            # 3.3 tier's) and the volume ignore transparency and would draw it solid.
            fo.invisible = True
            notes.append(f"{obj.key}: every point is fully transparent (transparency 1): not drawn")
            return fo, change, 0
        sent = 0
        if lod.lod in ("raster", "blend"):
            sent, rebuilt = state.sync_buffers(obj, change, tier, look)
            if rebuilt and change in ("reused", "positions updated"):
                change = "rebuilt (its base colour, strand diameter or tier changed)"
        if lod.lod in ("volume", "blend"):
            fo.hair_color = state.memo("hair_color", (token, look.base_color),
                                       lambda: volume_colour(strands, look))
            held = state.volume_choice
            if settings.hold_volume_grids and held is not None and held[0] == look.volume_resolution:
                fo.volume_resolution, fo.volume_stride = held[1:]
            else:
                fo.volume_resolution = grid_resolution(look, size)
                largest = largest_resolution(tangents=True)
                if tier.compute and fo.volume_resolution > largest:
                    # the GPU accumulators of a finer grid do not fit one buffer (volume/voxelize.py)
                    notes.append(f"{obj.key}: a {fo.volume_resolution}\u00b3 volume grid needs "
                                 f"{accumulator_bytes(fo.volume_resolution, True) / 2 ** 30:.1f} GiB of GPU "
                                 f"accumulators, more than one buffer holds (2 GiB): {largest}\u00b3 used")
                    fo.volume_resolution = largest
                fo.volume_stride = strand_stride(settings, strands, fo.volume_resolution, size)
            state.volume_choice = (look.volume_resolution, fo.volume_resolution, fo.volume_stride)
        return fo, change, sent

    # -- layers and targets -----------------------------------------------------------------
    def _layer(self, name: str, make, size: tuple, kind=None):
        layer = self._layers.get(name)
        if layer is None or layer.size != size or getattr(layer, "kind", None) != kind:
            if layer is not None:
                layer.release()
            layer = self._layers[name] = make(self.gpu, *size)
            self._last_rects.pop(name, None)
        return layer

    def _frame_state(self, plan: FramePlan, target, read: tuple) -> FrameState:
        size = (plan.view.width, plan.view.height)
        aovs = bool({"shadow", "fragments"} & set(read))
        raster_layer = None
        if plan.raster or not plan.volume:
            raster_layer = self._layer("raster", lambda gpu, w, h: FrameTargets(gpu, w, h, aovs), size,
                                       "aovs" if aovs else "depth")
        volume_layer = self._layer("volume", ColorDepthTarget, size) if plan.volume else None
        mesh_layer = self._layer("meshes", MeshLayer, size) if plan.meshes and target is None else None
        if target is not None:
            if target.size != size:
                raise ViewError(f"the host target is {target.size[0]}x{target.size[1]}, the view "
                                f"{size[0]}x{size[1]}: they must match")
            viewport = tuple(target.viewport or target.framebuffer.viewport)
        else:
            viewport = (0, 0, *size)
            if (plan.raster and plan.volume) or (mesh_layer is not None and plan.settings.meshes_in_image):
                target = self._layer("target", ColorDepthTarget, size)
        if self._shading_block is None:
            self._shading_block = UniformBlock(self.gpu.ctx, SHADING_BLOCK_NAME, SHADING_BLOCK, UBO["SHADING"])
            self._camera_block = UniformBlock(self.gpu.ctx, CAMERA_BLOCK_NAME, CAMERA_BLOCK, UBO["CAMERA"])
        self._camera_block.write(camera_values(plan.view))       # uploaded when the bytes changed
        return FrameState(self.gpu, plan, target, viewport, raster_layer, volume_layer, self.fallbacks,
                          shading_block=self._shading_block, camera_block=self._camera_block,
                          last_volume_rect=self._last_rects.get("volume"), composite_rect=(0, 0, *size),
                          mesh_layer=mesh_layer, slices=self.slices)

    def _clear_layers(self, frame: FrameState) -> None:
        """The strand layer is cleared whole; the volume layer is cleared by the raymarch pass,
        once the grids say which rect it covers."""
        if frame.raster_layer is not None:
            frame.raster_layer.clear()

    def _pass(self, spec: PassSpec, plan: FramePlan):
        key = (spec.name, plan.tier.name, spec.cache_key(plan))
        obj = self._pass_objects.get(key)
        if obj is None:
            obj = self._pass_objects[key] = spec.create(self.gpu, plan.tier, plan)
        return obj

    # -- readback and report ----------------------------------------------------------------
    def _read(self, frame: FrameState, read: tuple, readback: Readback) -> dict:
        if not read:
            return {}
        plan, bg = frame.plan, frame.plan.settings.background_depth
        images = {}
        in_image = frame.mesh_layer is not None and plan.settings.meshes_in_image
        if frame.raster_layer is not None:       # with meshes in the image its colour comes from the target
            own = tuple(n for n in read if not (in_image and n in ("color", "coverage")))
            images = frame.raster_layer.read(own, bg, readback)
        if in_image:                         # hair over meshes: the composite's target
            images.update(frame.target.read(read, bg, readback))
        elif plan.volume:
            source = frame.volume_layer if not plan.raster else frame.target
            rect = frame.volume_rect if not plan.raster else None
            images.update(source.read(read, bg, readback, rect))
        h, w = plan.view.height, plan.view.width
        if set(MESH_AOVS) & set(read):
            images.update(_mesh_aovs(frame, readback))
        images.setdefault("shadow", np.ones((h, w), np.float32))
        images.setdefault("fragments", np.zeros((h, w), np.float32))
        return {k: v for k, v in images.items() if k in read or (k == "coverage" and "color" in read)}

    def _frame(self, frame: FrameState, records: list, changes: dict, images: dict, read_bytes: int,
               target) -> Frame:
        plan = frame.plan
        clear_ms = frame.stats.pop("clear_gpu_ms")
        objects = []
        for fo in plan.objects:
            entry = dict(fo.lod.as_report(), gpu_state=changes[fo.name])
            if any(fo is drawn for drawn in plan.raster):
                entry.update(drawn_segments=drawn_segments(fo), curve_pieces=fo.subdivisions)
            if fo.volume_resolution:
                entry.update(grid=fo.volume_resolution, strand_stride=fo.volume_stride)
            objects.append(entry)
        report = {
            "width": plan.view.width, "height": plan.view.height,
            "strands": int(sum(o.strands.strand_count for o in plan.objects)),
            "segments": int(sum(o.strands.segment_count for o in plan.objects)),
            "drawn_segments": int(sum(o.get("drawn_segments", 0) for o in objects)),
            "lod": plan.settings.lod, "tier": plan.tier.name, "context_tier": self.gpu.tier.name,
            "mode": plan.mode, "lights": len(plan.shaded_lights),
            "passes": records,
            "total_gpu_ms": float(round(clear_ms + sum(r["gpu_ms"] for r in records), 4)),
            "clear_gpu_ms": clear_ms,
            "renderer": self.gpu.renderer, "notes": list(plan.notes), "objects": objects,
            "meshes": [{"name": m.name, "triangles": m.mesh.triangle_count, "gpu_state": m.gpu_state}
                       for m in plan.meshes],
            "target": "host framebuffer" if target is not None else "offscreen",
            "uploaded_bytes": int(frame.uploaded_bytes), "read_back_bytes": int(read_bytes),
        }
        report.update(frame.stats)
        aovs = {k: images[k] for k in ("shadow", "fragments", "ao", *MESH_AOVS) if k in images}
        return Frame(color=images.get("color"), depth=images.get("depth"), coverage=images.get("coverage"),
                     aovs=aovs, report=report)

    def release(self) -> None:
        """Free every GPU resource the renderer holds (objects, passes, layers, fallbacks)."""
        for state in self._states.values():
            state.release()
        self._states.clear()
        self._meshes.release()
        for obj in self._pass_objects.values():
            obj.release()
        self._pass_objects.clear()
        for layer in self._layers.values():
            layer.release()
        self._layers.clear()
        self._last_rects.clear()
        self._last_host = None
        self.fallbacks.release()
        if self._shading_block is not None:
            self._shading_block.release()
            self._shading_block = None
        if self._camera_block is not None:
            self._camera_block.release()
            self._camera_block = None


def _mesh_aovs(frame: FrameState, readback: Readback) -> dict:
    """mesh_shadow (the share of a mesh pixel's light the hair's shadow leaves, 1 without a mesh)
    and mesh_depth (the meshes' camera depth, the background without one) of a frame whose
    meshes are not in the image."""
    plan = frame.plan
    if frame.mesh_layer is None or plan.settings.meshes_in_image:
        raise SettingsError("mesh_shadow and mesh_depth are the AOVs of frames with meshes that are not in the "
                            "image (Settings.meshes_in_image off)")
    bg = plan.settings.background_depth
    layer = frame.mesh_layer.read(("color", "depth"), bg, readback)
    mesh = layer["color"][..., 3] > 0.5
    return {"mesh_shadow": np.where(mesh, layer["color"][..., 0], 1.0).astype(np.float32),
            "mesh_depth": layer["depth"]}


def render_frame(strands, view: View, lights: Sequence[Light] = (), settings: Optional[Settings] = None,
                 ctx=None, meshes: Sequence = ()) -> Frame:
    """One frame, everything read back, in a renderer made for it and released after. ``ctx``:
    a GpuContext, a moderngl.Context, or None for the process's headless EGL context;
    ``meshes``: the scene's, drawn with the hair."""
    renderer = Renderer(ctx)
    try:
        return renderer.render(strands, view, lights, settings, read=READABLE, meshes=meshes)
    finally:
        renderer.release()
