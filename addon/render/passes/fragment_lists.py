"""Per-pixel linked lists (GL 4.3 tier): build (append shaded strand fragments of every
raster object, each from its own buffers) and resolve (K nearest sorted, the rest blended in
list order; premultiplied RGBA out). The storage (head image, node pool, counter) belongs to
the build pass; the resolve reads the build's.

With the ambient occlusion pass, HP_AO variants shade with AO (build) and write the AO AOV of
the nearest fragment (resolve: sampled again at the point its depth reconstructs, since a
16-byte node has no room left for it; a node does not say its object, so the first raster
object's grid gives the AOV of every pixel)."""
from __future__ import annotations

import moderngl
import numpy as np

from ..settings import NODE_BYTES
from ..shader_interface import IMAGE, SSBO
from .ambient_occlusion import bind_ambient_occlusion
from .base import ProgramVariants, RenderPass, mat4_bytes, set_uniforms
from .strand_shading import EXPANSION_VERTEX, bind_strand_program, strand_uniforms

NODE_BINDING, COUNTER_BINDING = SSBO["FRAGMENT_NODES"], SSBO["FRAGMENT_COUNTER"]
HEAD_IMAGE_UNIT = IMAGE["FRAGMENT_HEADS"]
EMPTY_HEADS_GROUP = 8          # transparency/fragment_list_clear.comp's local size


class FragmentListStorage:
    """Head-pointer image (r32ui), node pool SSBO and atomic counter, shared by build and
    resolve. The pool holds min(budget // 16, GL max block size // 16) nodes."""

    def __init__(self, gpu, tier):
        self.gpu = gpu
        self.heads = self.nodes = None
        self.counter = gpu.ctx.buffer(reserve=4)
        self.capacity = 0
        self._head_size = None
        self._clear = gpu.programs.compute("transparency/fragment_list_clear.comp", tier)

    def prepare(self, width: int, height: int, budget_bytes: int) -> int:
        ctx = self.gpu.ctx
        capacity = int(budget_bytes) // NODE_BYTES
        limit = max(self.gpu.max_storage_block_bytes // NODE_BYTES, 1)
        capacity = min(capacity, limit, 2 ** 31)
        if self.nodes is None or capacity != self.capacity:
            if self.nodes is not None:
                self.nodes.release()
            self.nodes = ctx.buffer(reserve=max(capacity, 1) * NODE_BYTES)
            self.capacity = capacity
        if self._head_size != (width, height):
            if self.heads is not None:
                self.heads.release()
            self.heads = ctx.texture((width, height), 1, dtype="u4")
            self.heads.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._head_size = (width, height)
        self.heads.bind_to_image(HEAD_IMAGE_UNIT, read=False, write=True)
        self.counter.bind_to_storage_buffer(COUNTER_BINDING)
        set_uniforms(self._clear, {"hp_head_size": (width, height)})
        self._clear.run(-(-width // EMPTY_HEADS_GROUP), -(-height // EMPTY_HEADS_GROUP), 1)
        self.gpu.ctx.memory_barrier(moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT | moderngl.SHADER_STORAGE_BARRIER_BIT)
        return capacity

    def bind(self, program):
        self.heads.bind_to_image(HEAD_IMAGE_UNIT, read=True, write=True)
        self.nodes.bind_to_storage_buffer(NODE_BINDING)
        self.counter.bind_to_storage_buffer(COUNTER_BINDING)
        set_uniforms(program, {"hp_node_capacity": self.capacity})

    def fragments_offered(self) -> int:
        return int(np.frombuffer(self.counter.read(), np.uint32)[0])

    def release(self):
        for res in (self.heads, self.nodes, self.counter):
            if res is not None:
                res.release()


class FragmentListBuildPass(RenderPass):
    name = "strand_fragment_lists"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "transparency/fragment_list_build.frag")
        self.programs.get()
        self.storage = FragmentListStorage(gpu, tier)

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        plan = frame.plan
        targets = frame.raster_layer
        capacity = self.storage.prepare(*targets.size, plan.settings.node_budget_bytes)
        targets.fbo_no_depth.use()
        targets.fbo_no_depth.viewport = (0, 0, *targets.size)
        targets.fbo_no_depth.color_mask = ((False,) * 4, (False,) * 4)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        values = strand_uniforms(frame, aa=plan.settings.coverage_aa)
        for hair in plan.raster:
            program, vao = self.programs.for_object(hair, HP_PCF_RADIUS=plan.settings.pcf_radius)
            bind_strand_program(frame, hair, program, values)
            self.storage.bind(program)
            vao.render(moderngl.TRIANGLES, vertices=6 * hair.state.buffers.segment_count)
        ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        targets.fbo_no_depth.color_mask = ((True,) * 4, (True,) * 4)
        frame.fragment_lists = self.storage
        offered = self.storage.fragments_offered()
        frame.stats["fragment_lists"] = {
            "node_capacity": capacity, "budget_bytes": int(plan.settings.node_budget_bytes),
            "fragments": offered, "stored": min(offered, capacity),
            "dropped": max(offered - capacity, 0)}

    def release(self):
        self.programs.release()
        self.storage.release()


class FragmentListResolvePass(RenderPass):
    name = "fragment_list_resolve"

    def __init__(self, gpu, tier, sorted_fragments: int):
        super().__init__(gpu, tier)
        self.sorted_fragments = int(sorted_fragments)
        self.programs = ProgramVariants(gpu, tier, "common/fullscreen.vert",
                                        "transparency/fragment_list_resolve.frag",
                                        {"HP_SORTED_FRAGMENTS": self.sorted_fragments})
        self.programs.get()

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        targets = frame.raster_layer
        ao = next((o.ambient_occlusion for o in frame.plan.raster if o.ambient_occlusion is not None), None)
        program, vao = self.programs.get(HP_AO=1) if ao is not None else self.programs.get()
        fbo = targets.ao_framebuffer(depth=False) if ao is not None else targets.fbo_no_depth
        fbo.use()
        fbo.viewport = (0, 0, *targets.size)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        frame.fragment_lists.bind(program)
        set_uniforms(program, {"hp_background_depth": frame.plan.settings.background_depth})
        if ao is not None:
            view = frame.plan.view
            inv = np.linalg.inv(np.asarray(view.projection, np.float64) @ np.asarray(view.view_matrix, np.float64))
            set_uniforms(program, {"hp_inv_view_projection": mat4_bytes(inv),
                                   "hp_view": mat4_bytes(view.view_matrix),
                                   "hp_viewport": (float(view.width), float(view.height))})
            bind_ambient_occlusion(ao, program)
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self):
        self.programs.release()
