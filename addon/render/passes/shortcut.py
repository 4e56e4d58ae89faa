"""ShortCut transparency (TressFX 3's bounded-memory order-independent transparency; GL 4.3
tier): fixed memory, W x H x (4 (K + 2) + 56) bytes whatever the hair, no node pool, nothing
to overflow. Three passes over every raster object:

1. nearest depths: the K nearest fragment keys per pixel (camera depth bits with the alpha in
   the low byte) by an atomic-min chain into a (K + 2)-layer r32ui image, the pixel's fragment
   count and farthest key in its last two, and the product of (1 - alpha) over all fragments by
   multiplicative blending; no shading;
2. shaded accumulation: a fullscreen gate writes each pixel's cut depth (the K-th where the near
   layers hide the rest, else where the tail estimate below falls under 1/256) into a depth
   buffer, then the strands drawn against it (LEQUAL, no depth writes) are shaded once each and
   summed by additive blending: the K nearest
   with the frame's PCF, each weighted by its alpha and the near alphas in front of it (their
   exact "over"); the tail behind them with one shadow tap, weighted by its own alpha and the
   tail's transmittance in front of it as estimated from its depth (TressFX's fill pass keeps an
   alpha-weighted colour of the fragments it shades; here the tail is shaded too, so dense,
   low-alpha hair, where most of a pixel's colour comes from behind the K-th, is neither a guess
   from the near layers' colour nor darkened by a shadow lookup at one point);
3. resolve: the near layers' sum over the tail's weighted mean colour, laid under the coverage
   the near layers leave (shortcut/resolve.frag has the formula), into the raster layer's colour
   and aux as the linked-list resolve writes them.

With at most K fragments in a pixel the image is the exact sorted "over" of its fragments; the
tail's error is that of its order, which a weighted mean does not keep (measured:
tests/bench/bench_shortcut.py, the report's ShortCut rows). The storage belongs to the depth
pass; the other two read it from ``frame.storage["shortcut"]``."""
from __future__ import annotations

import moderngl

from ...gpu.dispatch import grid_groups
from ..shader_interface import GROUP, IMAGE, SHORTCUT_SLOTS, TEXTURE, render_defines
from ..slicing import draw_segments
from .base import ProgramVariants, RenderPass, set_uniforms
from .lod_composite import depth_projection
from .strand_shading import EXPANSION_VERTEX, bind_strand_program, drawn_pieces, scene_defines, strand_uniforms

DEPTH_IMAGE_UNIT = IMAGE["SHORTCUT_DEPTHS"]
CLEAR_GROUP = GROUP["SHORTCUT_CLEAR"]   # shortcut/nearest_depths_clear.comp's local size (x and y)
ACCUMULATION_TARGETS = ("near", "nearest", "tail")   # RGBA32F each, pass 2's attachments
TARGET_BYTES_PER_PIXEL = 4 + 16 * len(ACCUMULATION_TARGETS) + 4   # transmittance R32F, those, the gate's depth
EXTRA_LAYERS = len(SHORTCUT_SLOTS)   # after the K nearest: the fragment count and the farthest key


def shortcut_bytes(width: int, height: int, layers: int) -> dict:
    """What ShortCut holds for a frame: the key image (K nearest and the farthest) and the
    accumulation targets."""
    pixels = int(width) * int(height)
    key_bytes = pixels * (int(layers) + EXTRA_LAYERS) * 4
    return {"layers": int(layers), "layer_bytes": key_bytes, "bytes": key_bytes + pixels * TARGET_BYTES_PER_PIXEL}


class ShortCutStorage:
    """The key image (K nearest, then the count and the farthest), the transmittance target
    (pass 1) and the near, nearest and tail accumulation targets (pass 2), made for one size and layer count and
    kept across frames."""

    def __init__(self, gpu, tier, layers: int):
        self.gpu = gpu
        self.layers = int(layers)
        self.size = None
        self.depths = self.transmittance = self.transmittance_fbo = self.accumulation_fbo = self.gate = None
        self.targets: dict = {}
        self._clear = gpu.programs.compute("shortcut/nearest_depths_clear.comp", tier,
                                           render_defines({"HP_SHORTCUT_LAYERS": self.layers}))

    def prepare(self, width: int, height: int) -> None:
        """Size the storage to the frame, empty the key layers (compute) and clear the targets."""
        if self.size != (width, height):
            self._release_targets()
            ctx = self.gpu.ctx
            self.depths = ctx.texture_array((width, height, self.layers + EXTRA_LAYERS), 1, dtype="u4")
            self.depths.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.transmittance = ctx.texture((width, height), 1, dtype="f4")
            self.targets = {name: ctx.texture((width, height), 4, dtype="f4") for name in ACCUMULATION_TARGETS}
            for tex in (self.transmittance, *self.targets.values()):
                tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.transmittance_fbo = ctx.framebuffer(color_attachments=[self.transmittance])
            self.gate = ctx.depth_renderbuffer((width, height))
            self.accumulation_fbo = ctx.framebuffer(
                color_attachments=[self.targets[name] for name in ACCUMULATION_TARGETS], depth_attachment=self.gate)
            self.size = (width, height)
        self.depths.bind_to_image(DEPTH_IMAGE_UNIT, read=False, write=True)
        set_uniforms(self._clear, {"hp_layer_size": (width, height)})
        self._clear.run(*grid_groups((width, height), CLEAR_GROUP))
        self.transmittance_fbo.clear(1.0, 1.0, 1.0, 1.0)
        self.accumulation_fbo.clear(0.0, 0.0, 0.0, 0.0)
        self.gpu.ctx.memory_barrier(moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)

    def bind_depths(self, write: bool) -> None:
        self.depths.bind_to_image(DEPTH_IMAGE_UNIT, read=True, write=write)

    def bind_transmittance(self, program) -> None:
        """Pass 1's product of (1 - alpha), a sampler of pass 2 and the resolve."""
        self.transmittance.use(TEXTURE["SHORTCUT_TRANSMITTANCE"])
        set_uniforms(program, {"hp_shortcut_transmittance": TEXTURE["SHORTCUT_TRANSMITTANCE"]})

    def bind_targets(self, program) -> None:
        """The resolve's samplers: the accumulation targets and the transmittance."""
        units = {"near": TEXTURE["SHORTCUT_NEAR"], "nearest": TEXTURE["SHORTCUT_NEAREST"],
                 "tail": TEXTURE["SHORTCUT_TAIL"]}
        for name, unit in units.items():
            self.targets[name].use(unit)
        set_uniforms(program, {f"hp_shortcut_{name}": unit for name, unit in units.items()})
        self.bind_transmittance(program)

    @property
    def stats(self) -> dict:
        return shortcut_bytes(*self.size, self.layers)

    def _release_targets(self) -> None:
        for res in (self.transmittance_fbo, self.accumulation_fbo, self.gate, self.depths, self.transmittance,
                    *self.targets.values()):
            if res is not None:
                res.release()
        self.targets = {}

    def release(self) -> None:
        self._release_targets()


def _draw_strands(frame, programs: ProgramVariants, values: dict, bind=None, shaded: bool = True,
                  **defines) -> None:
    """Every raster object with its variant of ``programs``; ``bind(program)`` adds the pass's own;
    ``shaded``: bind_strand_program's."""
    defines.update(scene_defines(frame, shaded=shaded))
    for hair in frame.plan.raster:
        program, vao = programs.for_object(hair, **defines)
        bind_strand_program(frame, hair, program, values, shaded)
        if bind is not None:
            bind(program)
        draw_segments(frame, vao, moderngl.TRIANGLES, 6, drawn_pieces(hair))


class ShortCutNearestDepthsPass(RenderPass):
    name = "shortcut_nearest_depths"

    def __init__(self, gpu, tier, layers: int):
        super().__init__(gpu, tier)
        defines = {"HP_SHORTCUT_LAYERS": int(layers)}
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "shortcut/nearest_depths.frag", defines)
        self.programs.get()
        self.storage = ShortCutStorage(gpu, tier, layers)

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        size = frame.raster_layer.size
        self.storage.prepare(*size)
        fbo = self.storage.transmittance_fbo
        fbo.use()
        fbo.viewport = (0, 0, *size)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ZERO, moderngl.SRC_COLOR      # transmittance *= 1 - alpha
        self.storage.bind_depths(write=True)
        _draw_strands(frame, self.programs, strand_uniforms(frame, aa=frame.plan.settings.coverage_aa, shaded=False),
                      shaded=False)
        ctx.disable(moderngl.BLEND)
        ctx.memory_barrier(moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        frame.storage["shortcut"] = self.storage
        frame.stats["shortcut"] = self.storage.stats

    def release(self):
        self.programs.release()
        self.storage.release()


class ShortCutAccumulationPass(RenderPass):
    name = "shortcut_shaded_accumulation"

    def __init__(self, gpu, tier, layers: int):
        super().__init__(gpu, tier)
        defines = {"HP_SHORTCUT_LAYERS": int(layers)}
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "shortcut/shaded_accumulation.frag", defines)
        self.gate = ProgramVariants(gpu, tier, "common/fullscreen.vert", "shortcut/tail_cut_gate.frag", defines)

    def run(self, frame, obj=None) -> None:
        """The gate (each pixel's cut depth into the depth buffer), then the strands against it,
        near and tail summed into their targets."""
        ctx = self.gpu.ctx
        storage = frame.storage["shortcut"]
        fbo = storage.accumulation_fbo
        fbo.use()
        fbo.viewport = (0, 0, *storage.size)
        storage.bind_depths(write=False)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "1"                                    # always: every pixel gets its gate
        mask = fbo.color_mask
        fbo.color_mask = tuple((False,) * 4 for _ in mask)
        program, vao = self.gate.get()
        storage.bind_transmittance(program)
        set_uniforms(program, {"hp_depth_projection": depth_projection(frame.plan.view.projection)})
        vao.render(moderngl.TRIANGLES, vertices=3)
        fbo.color_mask = mask
        fbo.depth_mask = False
        ctx.depth_func = "<="
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        values = strand_uniforms(frame, aa=frame.plan.settings.coverage_aa)
        _draw_strands(frame, self.programs, values, bind=storage.bind_transmittance,
                      HP_PCF_RADIUS=frame.plan.settings.pcf_radius)
        fbo.depth_mask = True
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)

    def release(self):
        self.programs.release()
        self.gate.release()


class ShortCutResolvePass(RenderPass):
    name = "shortcut_resolve"

    def __init__(self, gpu, tier, layers: int):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, "common/fullscreen.vert", "shortcut/resolve.frag",
                                        {"HP_SHORTCUT_LAYERS": int(layers)})
        self.programs.get()

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        targets = frame.raster_layer
        with_ao = any(o.ambient_occlusion is not None for o in frame.plan.raster)
        defines = scene_defines(frame, strands=False)
        program, vao = self.programs.get(HP_AO=1, **defines) if with_ao else self.programs.get(**defines)
        fbo = targets.ao_framebuffer(depth=False) if with_ao else targets.fbo_no_depth
        fbo.use()
        fbo.viewport = (0, 0, *targets.size)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        frame.storage["shortcut"].bind_depths(write=False)
        frame.storage["shortcut"].bind_targets(program)
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self):
        self.programs.release()
