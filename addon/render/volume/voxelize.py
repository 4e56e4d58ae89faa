"""Strand voxelization on the GPU (compute, GL 4.3): density, tangents, filter, min/max mips.

One :class:`Voxelizer` per context and hair object. It keeps its textures between frames while
the resolution stays the same, so an animated groom costs per frame: the upload of what changed
(positions; the topology only when the strands do), a clear pass, the voxelize pass, the
tangent resolve, the 3^3 filter and the mip chain -- each timed with a GPU timer query. A run
whose strands and grid equal the last run's rebuilds nothing (``VoxelGrid.rebuilt`` is False):
a still groom in the viewport costs only the comparison of its points.

Rebuild cost follows the hair, not the grid: the voxelize pass appends every voxel it touches
first to an occupied-voxel list (volume/voxel_list.glsl), and the clear (of the previous
frame's voxels), the tangent resolve and the unfiltered copy walk that list by indirect
dispatch -- no host readback. The hair fills a few percent of its box, so those passes skip
the rest; a full list (more occupied voxels than ``list_capacity``) makes them walk every
voxel, with the same result. The mean/max filters and the mip chain still touch every voxel.
Tangents are derived from the positions on the GPU unless the strands carry their own.

Tangents: every strand sample adds its unit tangent's outer product t t^T to the voxel (fixed
point, scale 1024; zz follows from the count because the trace is 1). The count and the five
tensor components sit side by side per voxel in one SSBO of ints (volume_common.glsl). The
outer product is the same for t and -t, so strands running either way through a voxel
reinforce instead of cancelling and the result does not depend on the atomic order; a
resolve pass takes the principal eigenvector (closed form). Memory at N^3: 4 B density +
20 B tensor + 8 B tangent + 2 B filtered per voxel, plus 4 B per occupied voxel for the list
(~600 MiB at 256^3); tangents=False skips the 28 B of tangent state when only density is
needed.
"""
from __future__ import annotations

import struct
from dataclasses import replace
from typing import Optional

import moderngl
import numpy as np

from ...gpu.dispatch import dispatch_groups
from ...gpu.gl_context import TIER_43, as_gpu_context
from ...gpu.timers import TimerPool
from ...gpu.uniforms import set_uniforms
from ...strands import StrandSet, segment_starts
from ..shader_interface import (ACCUMULATOR_COMPONENTS, FILTER_MODES, GROUP, IMAGE, POINT_END_BITS,
                                POINTS_PER_END_WORD, SSBO, VOXEL_LIST_HEADER,
                                render_defines)
from .grid import (DEFAULT_PADDING, DEFAULT_RESOLUTION, MAX_RESOLUTION, VolumeError, VoxelGrid, check_method,
                   check_strand_stride,
                   check_resolution, fit_grid, grid_from_bounds, resolve_filter)
from .mip import FILTERED_IMAGE_BINDING, MinMaxMip

TANGENT_BINDING = IMAGE["VOLUME_TANGENT"]
ACCUMULATOR_SSBO = SSBO["ACCUMULATORS"]
POSITION_SSBO, TANGENT_SSBO, SEGMENT_SSBO = SSBO["STRAND_POSITIONS"], SSBO["STRAND_TANGENTS"], SSBO["STRAND_SEGMENTS"]
VOXEL_LIST_SSBO = SSBO["VOXEL_LIST"]
POINT_ENDS_SSBO = SSBO["POINT_ENDS"]
LIST_HEADER_BYTES = VOXEL_LIST_HEADER.size              # uint groups[3], uint count
LIST_COUNT_OFFSET = VOXEL_LIST_HEADER.offsets["hp_list_count"]
VOLUME_GROUP = GROUP["VOLUME"]                          # invocations per work group of the volume kernels
MAX_LIST_CAPACITY = 1 << 24                             # 64 MiB of voxel indices
CHANGE_SAMPLE_STRIDE = 997                              # rows compared first for a change
# Consecutive segments per voxelize invocation: samples in the same voxel merge into one atomic
# add (volume_common.glsl's runs). Measured on llvmpipe (ponytail, 128^3): 4 -> 8 -> 16 saves
# less each time (4 and 8 within noise), and GPUs want enough invocations to fill their cores.
SEGMENTS_PER_INVOCATION = 4
# The accumulators are one SSBO, and buffer byte offsets past 2^31 are not safe: llvmpipe's wrap
# (measured with tangents: 456^3 and up segfault, 448^3 writes 10 MB outside its buffer unseen),
# and drivers commonly cap a buffer binding at 2 GiB. A 512^3 grid with tangents needs 3 GiB.
MAX_ACCUMULATOR_BYTES = (1 << 31) - 1


def accumulator_bytes(resolution: int, tangents: bool) -> int:
    return 4 * (ACCUMULATOR_COMPONENTS if tangents else 1) * int(resolution) ** 3


def largest_resolution(tangents: bool) -> int:
    """The finest grid whose accumulators fit MAX_ACCUMULATOR_BYTES (447 with tangents, 512 without)."""
    n = MAX_RESOLUTION
    while accumulator_bytes(n, tangents) > MAX_ACCUMULATOR_BYTES:
        n -= 1
    return n


def point_end_bits(offsets: np.ndarray, point_count: int) -> np.ndarray:
    """volume/strand_tangent.glsl's topology: POINT_END_BITS per point (1 root, 2 tip),
    POINTS_PER_END_WORD points a uint."""
    per = POINTS_PER_END_WORD
    bits = np.zeros(-(-max(point_count, 1) // per) * per, np.uint32)
    if point_count:
        bits[offsets[:-1]] |= 1
        bits[offsets[1:] - 1] |= 2
    shifts = (POINT_END_BITS * np.arange(per, dtype=np.uint32))[None, :]
    return np.bitwise_or.reduce(bits.reshape(-1, per) << shifts, axis=1).astype(np.uint32)


class Voxelizer:
    """GPU voxelization pass. ``run`` returns a :class:`VoxelGrid` whose textures belong to
    this object: they stay valid (and are rewritten) until the next ``run`` or ``release``."""

    name = "volume_voxelize"

    def __init__(self, gpu=None, tangents: bool = True, timing: bool = True,
                 wall_clock: Optional[bool] = None, list_capacity: Optional[int] = None):
        self.gpu = as_gpu_context(gpu)
        if not self.gpu.tier.compute:
            raise VolumeError("GPU voxelization needs GL 4.3 compute; use voxelize_cpu() and "
                              "VoxelGrid upload on this context")
        self.tangents = bool(tangents)
        # Per-step times (timer queries; wall clock around ctx.finish on software GL, whose
        # queries read ~0 for compute). Off inside the frame graph, which times the whole pass.
        self.wall_clock = self.gpu.software if wall_clock is None else bool(wall_clock)
        self.timers = TimerPool(self.gpu.ctx, bool(timing), self.wall_clock)
        self._timings: dict = {}
        self.uploaded_bytes = 0
        self.resolution = 0
        self.accumulators = None          # SSBO of int32, components per voxel side by side
        self.accumulator_stride = ACCUMULATOR_COMPONENTS if self.tangents else 1
        self.tangent_texture = None
        self.filtered_texture = None
        self.mip = MinMaxMip(self.gpu)
        self.requested_list_capacity = list_capacity
        self.list_capacity = 0
        self.voxel_list = None
        self._filtered_outside_list = False
        self._buffers: dict = {}
        self._uploaded_offsets: Optional[np.ndarray] = None
        self._uploaded: dict = {}          # key -> the rows last written to that SSBO
        self._uploaded_topology: tuple = ()
        self._segment_count = 0
        self._point_subset: Optional[np.ndarray] = None   # the points of the strands voxelized
        self._inputs_changed = True       # set by any upload; cleared by a rebuild
        self._last_build: Optional[tuple] = None
        self._last_grid: Optional[VoxelGrid] = None

    # -- resources -----------------------------------------------------------------------
    def _ensure_textures(self, n: int):
        if self.resolution == n and self.accumulators is not None:
            return
        if accumulator_bytes(n, self.tangents) > MAX_ACCUMULATOR_BYTES:
            raise VolumeError(f"a {n}\u00b3 grid{' with tangents' if self.tangents else ''} needs "
                              f"{accumulator_bytes(n, self.tangents) / 2 ** 30:.1f} GiB of accumulators, more than "
                              f"one GPU buffer safely holds (2 GiB): use at most "
                              f"{largest_resolution(self.tangents)}\u00b3")
        self._release_textures()
        ctx = self.gpu.ctx
        shape = (n, n, n)
        self.accumulators = ctx.buffer(reserve=4 * self.accumulator_stride * n ** 3)
        if self.tangents:
            self.tangent_texture = ctx.texture3d(shape, 4, dtype="f2")
            self.tangent_texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.filtered_texture = ctx.texture3d(shape, 1, dtype="f2")
        self.filtered_texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        for tex in (self.tangent_texture, self.filtered_texture):
            if tex is not None:
                tex.repeat_x = tex.repeat_y = tex.repeat_z = False
        cap = self.requested_list_capacity
        self.list_capacity = int(min(n ** 3, MAX_LIST_CAPACITY if cap is None else max(int(cap), 1)))
        self.voxel_list = ctx.buffer(reserve=LIST_HEADER_BYTES + 4 * self.list_capacity)
        # New buffers hold garbage: a "full" list makes the first clear walk every voxel.
        self.voxel_list.write(VOXEL_LIST_HEADER.pack({"hp_list_groups": dispatch_groups(n ** 3, VOLUME_GROUP),
                                                      "hp_list_count": 0xFFFFFFFF}))
        self._filtered_outside_list = False
        self._inputs_changed = True
        self.resolution = n

    def _upload(self, key: str, data: np.ndarray):
        """Write an array (C order) into the SSBO ``key``, grown when it is too small."""
        size = max(data.nbytes, 16)
        buf = self._buffers.get(key)
        if buf is None or buf.size < size:
            if buf is not None:
                buf.release()
            buf = self.gpu.ctx.buffer(reserve=size)
            self._buffers[key] = buf
        if data.nbytes:
            buf.write(np.ascontiguousarray(data))
            self.uploaded_bytes += data.nbytes
        return buf

    def _upload_topology(self, strands: StrandSet, strand_stride: int) -> int:
        """Bind the segment list and the root/tip bits of the strands voxelized -- every
        ``strand_stride``-th one -- written only when the offsets or the stride change.
        Returns the segment count."""
        key = (strand_stride, strands.point_count)
        if (self._uploaded_offsets is None or self._uploaded_topology != key
                or not np.array_equal(self._uploaded_offsets, strands.offsets)):
            if strand_stride > 1:
                chosen = np.arange(0, strands.strand_count, strand_stride)
                self._point_subset = strands.point_indices(chosen)
                offsets = np.concatenate([[0], np.cumsum(strands.points_per_strand[chosen])])
            else:
                self._point_subset = None
                offsets = strands.offsets
            segments = segment_starts(offsets) if len(offsets) > 1 else np.zeros(0, np.uint32)
            self._upload("segments", segments)
            self._segment_count = len(segments)
            self._upload("point_ends", point_end_bits(offsets, int(offsets[-1])))
            self._uploaded_offsets = strands.offsets.copy()
            self._uploaded_topology = key
            self._uploaded.clear()
            self._inputs_changed = True
        self._buffers["segments"].bind_to_storage_buffer(SEGMENT_SSBO)
        self._buffers["point_ends"].bind_to_storage_buffer(POINT_ENDS_SSBO)
        return self._segment_count

    def _upload_points_array(self, key: str, source: np.ndarray, changed: Optional[bool]):
        """Write the voxelized strands' rows of a per-point xyz array as the packed SSBO
        ``key`` (HP_PACKED_POINTS). ``changed`` None: unless they equal the last upload;
        True: the caller knows they changed (its version moved), write without comparing."""
        if self._point_subset is None:
            rows = np.ascontiguousarray(source, dtype=np.float32)
        else:
            rows = np.take(source, self._point_subset, axis=0).astype(np.float32, copy=False)
        if changed:
            self._upload(key, rows)
            self._uploaded.pop(key, None)
            self._inputs_changed = True
            return
        last = self._uploaded.get(key)
        if last is not None and last.shape == rows.shape:
            # A moving groom differs almost everywhere: a sparse sample says so at once, and
            # only a sample that matches pays for the full comparison.
            sample = slice(None, None, CHANGE_SAMPLE_STRIDE)
            if np.array_equal(last[sample], rows[sample]) and np.array_equal(last, rows):
                return
            np.copyto(last, rows)            # into the kept copy: no new pages each frame
        else:
            self._uploaded[key] = rows.copy()
        self._upload(key, rows)
        self._inputs_changed = True

    def _upload_points(self, strands: StrandSet, changed: Optional[bool]) -> bool:
        """Bind the strands' positions (and the tangents they carry), written only when they
        changed. Returns whether the tangents come from the strands (else the shader derives
        them)."""
        self._upload_points_array("positions", strands.points, changed)
        self._buffers["positions"].bind_to_storage_buffer(POSITION_SSBO)
        explicit = strands.tangents is not None
        if explicit:
            self._upload_points_array("tangents", strands.tangents, changed)
            self._buffers["tangents"].bind_to_storage_buffer(TANGENT_SSBO)
        return explicit

    def _bind_grid(self):
        self.accumulators.bind_to_storage_buffer(ACCUMULATOR_SSBO)
        if self.tangent_texture is not None:
            self.tangent_texture.bind_to_image(TANGENT_BINDING, read=False, write=True)
        self.filtered_texture.bind_to_image(FILTERED_IMAGE_BINDING, read=False, write=True)
        self.voxel_list.bind_to_storage_buffer(VOXEL_LIST_SSBO)

    def _walk(self, prog, uniforms: dict, every_voxel: bool = False):
        """Run a list-walking pass over the occupied-voxel list (indirect), or every voxel."""
        set_uniforms(prog, {**uniforms, "hp_list_capacity": self.list_capacity,
                                    "hp_list_dense": int(every_voxel)})
        if every_voxel:
            prog.run(*dispatch_groups(self.resolution ** 3, VOLUME_GROUP))
        else:
            prog.run_indirect(self.voxel_list)

    # -- the pass ------------------------------------------------------------------------
    def _timed(self, name: str, work) -> None:
        self._timings[name] = self._timings.get(name, 0.0) + self.timers.measure(name, work)

    def _program(self, rel: str, defines: dict):
        return self.gpu.programs.compute(rel, TIER_43, render_defines(defines))

    def run(self, strands: StrandSet, resolution: int = DEFAULT_RESOLUTION,
            method: str = "segment", filter: Optional[str] = None, bounds=None,
            padding: float = DEFAULT_PADDING, buffers=None, mip: bool = True,
            strand_stride: int = 1, bbox=None, points_changed: Optional[bool] = None) -> VoxelGrid:
        """Voxelize ``strands`` (positions from the raster path's StrandBuffers in ``buffers``,
        SSBO tier, when given).

        strand_stride k > 1 voxelizes strands 0, k, 2k, ... only, each counting k times: the
        same expected density from 1/k of the work, for objects too small on screen to show
        single strands (their grid voxels hold many strands each).

        resolution: N in 32..512; method 'vertex' | 'segment'; filter 'none' | 'mean' | 'max'
        (None: 'max' for vertex, 'none' for segment); bounds (lo, hi) fixes the grid box
        (points outside are clipped), else the hair's bbox plus ``padding`` x its largest side
        (``bbox``: that bbox when the caller already has it, saving a pass over the points).
        points_changed: None compares the points with the last run's (an unchanged run
        rebuilds nothing); True is the caller's word that they changed (no comparison).
        """
        n = check_resolution(resolution)
        method = check_method(method)
        strand_stride = check_strand_stride(strand_stride)
        filter_mode = resolve_filter(filter, method)
        if strands is None:
            raise VolumeError("voxelize needs the strands (their topology at least)")
        if bounds is not None:
            origin, voxel = grid_from_bounds(bounds[0], bounds[1], n)
        else:
            origin, voxel = fit_grid(*(strands.bbox() if bbox is None else bbox), n, padding)
        self._timings = {}
        self._ensure_textures(n)
        inputs = {}
        self._timed("upload", lambda: inputs.update(self._bind_inputs(strands, strand_stride, buffers,
                                                                      points_changed)))
        build = (n, method, filter_mode, strand_stride, tuple(map(float, origin)),
                 tuple(map(float, voxel)), bool(mip), inputs["explicit_tangents"])
        if (buffers is None and not self._inputs_changed and build == self._last_build
                and self._last_grid is not None):
            # Same strands, same grid: the textures already hold this voxelization.
            return replace(self._last_grid, rebuilt=False, timings_ms=dict(self._timings),
                           wall_ms=dict(self._timings) if self.wall_clock else {},
                           _density=None, _tangent=None, _filtered=None)
        self._rebuild(n, method, filter_mode, strand_stride, origin, voxel, mip, buffers is None,
                      inputs["explicit_tangents"], inputs["segment_count"])
        timings = dict(self._timings)
        timings["total"] = sum(timings.values())
        self._inputs_changed = buffers is not None   # StrandBuffers may change behind our back
        self._last_build = build
        self._last_grid = VoxelGrid(
            resolution=n, origin=origin, voxel_size=voxel, method=method, filter=filter_mode,
            accumulators=self.accumulators, accumulator_stride=self.accumulator_stride,
            tangent_texture=self.tangent_texture, filtered_texture=self.filtered_texture,
            mip_buffer=self.mip.buffer if mip else None,
            mip_levels=list(self.mip.levels) if mip else [],
            timings_ms=timings, wall_ms=dict(timings) if self.wall_clock else {},
            point_count=strands.point_count, segment_count=inputs["segment_count"],
            strand_stride=strand_stride, gpu=self.gpu)
        return self._last_grid

    def _bind_inputs(self, strands: StrandSet, strand_stride: int, buffers, points_changed) -> dict:
        segment_count = self._upload_topology(strands, strand_stride)
        if buffers is None:
            return {"segment_count": segment_count,
                    "explicit_tangents": self._upload_points(strands, points_changed)}
        if not buffers.tier.storage_buffers:
            raise VolumeError("StrandBuffers of the 3.3 tier have no SSBOs to voxelize from")
        if strand_stride != 1:
            raise VolumeError("strand_stride > 1 needs the strands, not StrandBuffers")
        buffers.bind()
        return {"segment_count": segment_count, "explicit_tangents": True}

    def _rebuild(self, n: int, method: str, filter_mode: str, strand_stride: int, origin, voxel,
                 mip: bool, packed: bool, explicit_tangents: bool, segment_count: int) -> None:
        """Clear last run's voxels, voxelize, list the occupied voxels, resolve tangents,
        filter and build the mip chain."""
        ctx = self.gpu.ctx
        grid_uniforms = {"hp_grid_origin": tuple(map(float, origin)),
                         "hp_grid_inv_voxel": tuple(float(np.float32(1.0) / np.float32(v)) for v in voxel),
                         "hp_grid_n": n}
        defines = {"HP_VOLUME_TANGENTS": 1} if self.tangents else {}
        voxelize_defines = dict(defines)
        if explicit_tangents:
            voxelize_defines["HP_VOLUME_POINT_TANGENTS"] = 1
        if packed:
            voxelize_defines["HP_PACKED_POINTS"] = 1
        self._bind_grid()
        self._timed("clear", lambda: self._walk(self._program("volume/clear.comp", defines), grid_uniforms))
        ctx.memory_barrier()
        self.voxel_list.write(struct.pack("I", 0), offset=LIST_COUNT_OFFSET)
        prog = self._program(f"volume/voxelize_{method}.comp", voxelize_defines)
        set_uniforms(prog, {**grid_uniforms, "hp_segment_count": segment_count,
                            "hp_segments_per_invocation": SEGMENTS_PER_INVOCATION,
                            "hp_list_capacity": self.list_capacity, "hp_sample_weight": strand_stride})
        if segment_count:
            self._timed(f"voxelize_{method}",
                        lambda: prog.run(*dispatch_groups(-(-segment_count // SEGMENTS_PER_INVOCATION), VOLUME_GROUP)))
        ctx.memory_barrier()
        self._walk(self._program("volume/voxel_list_dispatch.comp", defines), grid_uniforms)
        ctx.memory_barrier()
        if self.tangents:
            self._timed("tangent_resolve", lambda: self._walk(
                self._program("volume/tangent_resolve.comp", defines), grid_uniforms))
            ctx.memory_barrier()
        # The copy walks the list only if every filtered voxel off it is zero already: the clear
        # zeroed the last frame's list, which holds all nonzeros unless a 3^3 filter spread them.
        dense_filter = filter_mode != "none" or self._filtered_outside_list
        self._timed(f"filter_{filter_mode}", lambda: self._walk(
            self._program("volume/filter.comp", defines),
            {**grid_uniforms, "hp_filter_mode": FILTER_MODES[filter_mode]}, dense_filter))
        self._filtered_outside_list = filter_mode != "none"
        ctx.memory_barrier()
        if mip:
            self.mip.run(self.filtered_texture, n, self._timed)

    def occupied_voxels(self) -> int:
        """Voxels the last run touched, read from the list header (a GPU sync: for tests and
        benchmarks). Can exceed ``list_capacity``, in which case the walks covered every voxel."""
        return struct.unpack("I", self.voxel_list.read(4, offset=LIST_COUNT_OFFSET))[0]

    def _release_textures(self):
        for tex in (self.accumulators, self.tangent_texture, self.filtered_texture,
                    self.voxel_list):
            if tex is not None:
                tex.release()
        self.voxel_list = self.accumulators = None
        self.tangent_texture = self.filtered_texture = None
        self.resolution = 0
        self._last_grid = self._last_build = None

    def release(self):
        self._release_textures()
        self.mip.release()
        for buf in self._buffers.values():
            buf.release()
        self._buffers.clear()
        self._uploaded_offsets = None
        self._uploaded.clear()


def voxelize(strands: StrandSet, resolution: int = DEFAULT_RESOLUTION, method: str = "segment",
             filter: Optional[str] = None, ctx=None, bounds=None, padding: float = DEFAULT_PADDING,
             tangents: bool = True, mip: bool = True, strand_stride: int = 1, bbox=None) -> VoxelGrid:
    """One-shot GPU voxelization by a Voxelizer of its own, which the returned grid owns:
    ``grid.release()`` frees it (a renderer keeps one Voxelizer per hair object instead)."""
    gpu = as_gpu_context(ctx)
    gpu.make_current()
    vox = Voxelizer(gpu, tangents=tangents)
    try:
        grid = vox.run(strands, resolution, method, filter, bounds, padding, mip=mip,
                       strand_stride=strand_stride, bbox=bbox)
    except Exception:
        vox.release()
        raise
    grid.owner = vox
    return grid
