"""Per-pixel linked lists (GL 4.3 tier): build (append shaded strand fragments of every
raster object, each from its own buffers) and resolve (K nearest sorted, the rest blended in
list order; premultiplied RGBA out). The storage (head image, node pool, counter) belongs to
the build pass; the resolve reads the build's. A frame whose fragments do not fit the pool is
drawn in screen tiles that each fit (built and resolved one after the other): none is lost.

With the ambient occlusion pass, HP_AO variants shade with AO (build) and write the AO AOV of
the nearest fragment (resolve: sampled again at the point its depth reconstructs, since a
16-byte node has no room left for it; a node does not say its object, so the first raster
object's grid gives the AOV of every pixel)."""
from __future__ import annotations

import moderngl
import numpy as np

from ...gpu.dispatch import grid_groups
from ..settings import DEFERRED_NODE_BYTES, NODE_BYTES, Settings
from ..shader_interface import GROUP, IMAGE, LIST_END, SSBO, render_defines
from ..slicing import draw_segments, settle
from .ambient_occlusion import bind_ambient_occlusion
from .base import ProgramVariants, RenderPass, mat4_bytes, set_uniforms
from .frame_camera import bind_camera
from .strand_shading import (EXPANSION_VERTEX, bind_shading, bind_strand_program, drawn_pieces, look_arrays,
                             scene_defines,
                             shading_uniforms, strand_uniforms)

NODE_BINDING, COUNTER_BINDING = SSBO["FRAGMENT_NODES"], SSBO["FRAGMENT_COUNTER"]
HEAD_IMAGE_UNIT = IMAGE["FRAGMENT_HEADS"]
EMPTY_HEADS_GROUP = GROUP["LIST_CLEAR"]   # linked_lists/fragment_list_clear.comp's local size (x and y)
MAX_TILES = 64                 # more would redraw the geometry too often: the pool grows instead
DEFERRED_OBJECTS = 16          # raster objects whose looks the deferred resolve holds (more: shaded at build)


class FragmentListStorage:
    """Head-pointer image (r32ui), node pool SSBO and atomic counter, shared by build and
    resolve. The pool holds min(budget // 16, GL max block size // 16) nodes, more when one
    pixel alone needs more (``grow``)."""

    def __init__(self, gpu, tier):
        self.gpu = gpu
        self.heads = self.nodes = None
        self.counter = gpu.ctx.buffer(reserve=4)
        self.capacity = 0
        self.node_bytes = NODE_BYTES
        self._head_size = None
        self._clear = gpu.programs.compute("linked_lists/fragment_list_clear.comp", tier, render_defines())

    def reserve(self, capacity: int, node_bytes: int) -> int:
        """A pool of ``capacity`` nodes of ``node_bytes`` (at most the GL block size)."""
        limit = min(max(self.gpu.max_storage_block_bytes // node_bytes, 1), 2 ** 31)
        capacity = min(int(capacity), limit)
        if self.nodes is None or (capacity, node_bytes) != (self.capacity, self.node_bytes):
            if self.nodes is not None:
                self.nodes.release()
            self.nodes = self.gpu.ctx.buffer(reserve=max(capacity, 1) * node_bytes)
            self.capacity, self.node_bytes = capacity, node_bytes
        return capacity

    def prepare(self, width: int, height: int, head_clear: int = LIST_END) -> None:
        """Empty lists (or zeroed counts: ``head_clear=0``) for a ``width`` x ``height`` frame."""
        if self._head_size != (width, height):
            if self.heads is not None:
                self.heads.release()
            self.heads = self.gpu.ctx.texture((width, height), 1, dtype="u4")
            self.heads.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._head_size = (width, height)
        self.heads.bind_to_image(HEAD_IMAGE_UNIT, read=False, write=True)
        self.counter.bind_to_storage_buffer(COUNTER_BINDING)
        set_uniforms(self._clear, {"hp_head_size": (width, height), "hp_head_clear": int(head_clear)})
        self._clear.run(*grid_groups((width, height), EMPTY_HEADS_GROUP))
        self.gpu.ctx.memory_barrier(moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT | moderngl.SHADER_STORAGE_BARRIER_BIT)

    def bind(self, program):
        self.heads.bind_to_image(HEAD_IMAGE_UNIT, read=True, write=True)
        self.nodes.bind_to_storage_buffer(NODE_BINDING)
        self.counter.bind_to_storage_buffer(COUNTER_BINDING)
        set_uniforms(program, {"hp_node_capacity": self.capacity})

    def fragments_offered(self) -> int:
        return int(np.frombuffer(self.counter.read(), np.uint32)[0])

    def counts(self) -> np.ndarray:
        """Fragments per pixel after a count pass, (H, W), row 0 at the bottom (GL's)."""
        width, height = self._head_size
        return np.frombuffer(self.heads.read(), np.uint32).reshape(height, width)

    def release(self):
        for res in (self.heads, self.nodes, self.counter):
            if res is not None:
                res.release()


def plan_tiles(counts: np.ndarray, capacity: int, max_tiles: int = MAX_TILES) -> tuple:
    """Screen rectangles (x, y, w, h), GL rows, that each hold at most ``capacity`` fragments,
    and the capacity that makes that possible: bands of whole rows, a row too deep for the pool
    split into runs of columns; when more than ``max_tiles`` would be needed, or one pixel alone
    is deeper than the pool, the capacity grows (to total / max_tiles, to the deepest pixel).
    Empty bands are left out (the layer is cleared)."""
    counts = np.asarray(counts, np.int64)
    capacity = max(int(capacity), int(counts.max(initial=0)), -(-int(counts.sum()) // max_tiles), 1)
    while True:
        tiles = _tiles_within(counts, capacity)
        if len(tiles) <= max_tiles:
            return tiles, capacity
        capacity = -(-capacity * len(tiles) // max_tiles)


def _tiles_within(counts: np.ndarray, capacity: int) -> list:
    height, width = counts.shape
    rows = np.concatenate(([0], np.cumsum(counts.sum(axis=1))))
    tiles = []
    y = 0
    while y < height:
        end = int(np.searchsorted(rows, rows[y] + capacity, side="right")) - 1
        if end > y:
            if rows[end] > rows[y]:
                tiles.append((0, y, width, end - y))
            y = end
            continue
        columns = np.concatenate(([0], np.cumsum(counts[y])))
        x = 0
        while x < width:
            stop = max(int(np.searchsorted(columns, columns[x] + capacity, side="right")) - 1, x + 1)
            tiles.append((x, y, stop - x, 1))
            x = stop
        y += 1
    return tiles


class TiledFragmentLists:
    """What the build leaves for the resolve: the storage, the tiles the frame needs and which
    one the storage holds now; ``build(tile)`` fills it with that tile's lists."""

    def __init__(self, storage: FragmentListStorage, tiles: list, held, build, deferred: bool):
        self.storage, self.tiles, self.held, self._build = storage, tiles, held, build
        self.deferred = deferred

    def hold(self, tile) -> None:
        if self.held != tile:
            self._build(tile)
            self.held = tile

    def bind(self, program):
        self.storage.bind(program)


def deferred_shading(plan) -> tuple:
    """Whether the build stores fragments unshaded for the resolve, and the report's line."""
    k = plan.settings.sorted_fragments
    if not plan.settings.deferred_shading:
        return False, "every fragment shaded at build (PCF): deferred shading off in Settings"
    if len(plan.raster) > DEFERRED_OBJECTS:
        return False, f"every fragment shaded at build (PCF): more than {DEFERRED_OBJECTS} raster objects"
    if sum(o.ambient_occlusion is not None for o in plan.raster) > 1:
        return False, "every fragment shaded at build (PCF): several objects' AO grids"
    return True, f"deferred: the {k} nearest per pixel shaded in the resolve with PCF, the rest with one shadow tap"


class FragmentListBuildPass(RenderPass):
    """Builds the lists of the whole frame when they fit the pool; when they do not, counts each
    pixel's fragments and splits the frame into tiles that each fit (plan_tiles), built one at a
    time by the resolve. No fragment is dropped. After a frame that needed tiles, the next one
    of that size counts first instead of building in vain."""

    name = "strand_fragment_lists"

    def __init__(self, gpu, tier):
        super().__init__(gpu, tier)
        self.programs = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "linked_lists/fragment_list_build.frag")
        self.counting = ProgramVariants(gpu, tier, EXPANSION_VERTEX, "linked_lists/fragment_list_build.frag",
                                        {"HP_COUNT_ONLY": 1})
        self.programs.get(HP_PCF_RADIUS=Settings.pcf_radius)     # built now: the default kernel
        self.storage = FragmentListStorage(gpu, tier)
        self._tiled_size = None
        self.deferred = False

    def run(self, frame, obj=None) -> None:
        plan = frame.plan
        size = frame.raster_layer.size
        self.deferred, why = deferred_shading(plan)
        node_bytes = DEFERRED_NODE_BYTES if self.deferred else NODE_BYTES
        budget = self.storage.reserve(plan.settings.node_budget_bytes // node_bytes, node_bytes)
        frame.stats["fragment_shading"] = why
        offered, rebuilt = 0, False
        if self._tiled_size != size:
            offered = self._draw(frame, self.programs, None)
            if offered <= self.storage.capacity:
                self._tiled_size = None
                self._publish(frame, [None], None, offered, budget, rebuilt)
                return
            rebuilt = True
        self._draw(frame, self.counting, None, head_clear=0)
        counts = self.storage.counts()
        tiles, capacity = plan_tiles(counts, self.storage.capacity)
        self.storage.reserve(capacity, node_bytes)
        self._tiled_size = size if len(tiles) > 1 else None
        self._publish(frame, tiles, "counted", int(counts.sum()), budget, rebuilt)

    def _draw(self, frame, programs, tile, head_clear: int = LIST_END) -> int:
        """One build (or count) over the frame or a tile of it; the fragments offered."""
        ctx = self.gpu.ctx
        plan = frame.plan
        targets = frame.raster_layer
        self.storage.prepare(*targets.size, head_clear)
        fbo = targets.fbo_no_depth
        fbo.use()
        fbo.viewport = (0, 0, *targets.size)
        fbo.color_mask = ((False,) * 4, (False,) * 4)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        ctx.scissor = tile
        values = strand_uniforms(frame, aa=plan.settings.coverage_aa)
        extra = {"HP_DEFERRED": 1} if self.deferred and programs is self.programs else {}
        for index, hair in enumerate(plan.raster):
            program, vao = programs.for_object(hair, HP_PCF_RADIUS=plan.settings.pcf_radius, **extra,
                                               **scene_defines(frame))
            bind_strand_program(frame, hair, program, values)
            if extra:                                   # HP_DEFERRED: the node holds the object's index
                set_uniforms(program, {"hp_object_index": index})
            self.storage.bind(program)
            draw_segments(frame, vao, moderngl.TRIANGLES, 6, drawn_pieces(hair))
        ctx.scissor = None
        ctx.memory_barrier(moderngl.SHADER_STORAGE_BARRIER_BIT | moderngl.SHADER_IMAGE_ACCESS_BARRIER_BIT)
        fbo.color_mask = ((True,) * 4, (True,) * 4)
        return self.storage.fragments_offered()

    def _publish(self, frame, tiles, held, fragments: int, budget: int, rebuilt: bool) -> None:
        frame.storage["fragment_lists"] = TiledFragmentLists(self.storage, tiles, held,
                                                  lambda tile: self._draw(frame, self.programs, tile), self.deferred)
        frame.stats["fragment_lists"] = {
            "node_capacity": self.storage.capacity, "budget_nodes": budget,
            "budget_bytes": int(frame.plan.settings.node_budget_bytes), "fragments": int(fragments),
            "stored": int(fragments), "dropped": 0, "tiles": len(tiles),
            "whole_frame_build_overflowed": rebuilt, "node_bytes": self.storage.node_bytes}

    def release(self):
        self.programs.release()
        self.counting.release()
        self.storage.release()


class FragmentListResolvePass(RenderPass):
    name = "fragment_list_resolve"

    def __init__(self, gpu, tier, sorted_fragments: int):
        super().__init__(gpu, tier)
        self.sorted_fragments = int(sorted_fragments)
        self.programs = ProgramVariants(gpu, tier, "common/fullscreen.vert",
                                        "linked_lists/fragment_list_resolve.frag",
                                        {"HP_SORTED_FRAGMENTS": self.sorted_fragments})
        self.deferred = ProgramVariants(gpu, tier, "common/fullscreen.vert", "linked_lists/deferred_resolve.frag",
                                        {"HP_SORTED_FRAGMENTS": self.sorted_fragments, "HP_DEFERRED": 1,
                                         "HP_DEFERRED_OBJECTS": DEFERRED_OBJECTS})
        self.programs.get()

    def run(self, frame, obj=None) -> None:
        ctx = self.gpu.ctx
        plan = frame.plan
        targets = frame.raster_layer
        lists = frame.storage["fragment_lists"]
        ao = next((o.ambient_occlusion for o in plan.raster if o.ambient_occlusion is not None), None)
        extra = {"HP_AO": 1} if ao is not None else {}
        view = plan.view
        inv = np.linalg.inv(np.asarray(view.projection, np.float64) @ np.asarray(view.view_matrix, np.float64))
        values = {"hp_background_depth": plan.settings.background_depth}
        pixel_ray = {"hp_inv_view_projection": mat4_bytes(inv)}     # linked_lists/pixel_ray.glsl
        if lists.deferred:
            program, vao = self.deferred.get(HP_PCF_RADIUS=plan.settings.pcf_radius, **extra,
                                             **scene_defines(frame, strands=False))
            values.update(pixel_ray)
            values.update(shading_uniforms(frame))
            values.update(look_arrays(plan.raster, DEFERRED_OBJECTS))
        else:
            program, vao = self.programs.get(**extra)
            if ao is not None:                          # the AO AOV samples at the nearest's point
                values.update(pixel_ray)
        fbo = targets.ao_framebuffer(depth=False) if ao is not None else targets.fbo_no_depth
        for tile in lists.tiles:
            lists.hold(tile)
            fbo.use()
            fbo.viewport = (0, 0, *targets.size)
            ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
            ctx.scissor = tile
            set_uniforms(program, values)
            if lists.deferred or ao is not None:        # they read the camera (pixel_ray.glsl)
                bind_camera(frame, program)
            if lists.deferred:
                bind_shading(frame, program)
            if ao is not None:
                bind_ambient_occlusion(ao, program)
            lists.bind(program)
            vao.render(moderngl.TRIANGLES, vertices=3)
            settle(frame)
        ctx.scissor = None

    def release(self):
        self.programs.release()
        self.deferred.release()
