"""GPU copies of a StrandSet for vertex pulling: built once, positions rewritten in place.

Four arrays (see gpu_shaders/common/strand_layout.glsl): per point position+diameter,
colour+transparency, tangent+rank (vec4 each), and per segment the index of its first point.
Tier 4.3 keeps them in SSBOs (shader_interface.SSBO); tier 3.3 in 2-D data textures.

The segments are listed strand by strand in the fixed order of strand_order.py, and each
point carries its strand's rank in that order (the tangent's w), so the thinned level of
detail draws a share of the strands as a prefix of the segments and fades the strands at the
cut by their rank: a new share is a new draw count, never an upload.
"""
from __future__ import annotations

import moderngl
import numpy as np

from ..gpu.gl_context import GpuContext, Tier
from ..strands import HairError, StrandSet
from .shader_interface import DATA_TEXTURE_WIDTH, SSBO, TEXTURE
from .strand_order import ranks, strand_order

SSBO_BINDINGS = {"positions": SSBO["STRAND_POSITIONS"], "colors": SSBO["STRAND_COLORS"],
                 "tangents": SSBO["STRAND_TANGENTS"], "segments": SSBO["STRAND_SEGMENTS"]}
TEXTURE_UNIFORMS = {"positions": "strand_position_tex", "colors": "strand_color_tex",
                    "tangents": "strand_tangent_tex", "segments": "strand_segment_tex"}


def ordered_segments(strands: StrandSet, order: np.ndarray) -> tuple:
    """The first point of every segment, strand by strand in ``order`` (uint32), and the
    segment count of each prefix of the order (int64, N + 1: ``prefix[k]`` segments draw the
    first k strands)."""
    per_strand = strands.segments_per_strand[order]
    prefix = np.zeros(len(order) + 1, np.int64)
    np.cumsum(per_strand, out=prefix[1:])
    first_point = strands.offsets[:-1][order]
    within = np.arange(int(prefix[-1]), dtype=np.int64) - np.repeat(prefix[:-1], per_strand)
    return (np.repeat(first_point, per_strand) + within).astype(np.uint32), prefix


def strand_arrays(strands: StrandSet, default_thickness: float, default_color,
                  order: np.ndarray | None = None) -> dict:
    """The four upload arrays (float32 (P,4) x3, uint32 (S_seg,)), with the segments in
    ``order`` (None: the strands' fixed order, strand_order) and the prefix segment counts."""
    n = strands.point_count
    thickness = strands.thickness if strands.thickness is not None \
        else np.full(n, default_thickness, np.float32)
    color = strands.color if strands.color is not None \
        else np.broadcast_to(np.asarray(default_color, np.float32), (n, 3))
    transparency = strands.transparency if strands.transparency is not None else np.zeros(n, np.float32)
    positions = np.empty((n, 4), np.float32)
    positions[:, :3] = strands.points
    positions[:, 3] = np.maximum(thickness, 0.0)
    colors = np.empty((n, 4), np.float32)
    colors[:, :3] = np.maximum(color, 0.0)
    colors[:, 3] = np.clip(transparency, 0.0, 1.0)
    if order is None:
        order = strand_order(strands.points[strands.offsets[:-1]]) if n else np.zeros(0, np.int64)
    tangents = np.zeros((n, 4), np.float32)
    tangents[:, :3] = strands.tangents_or_computed()
    tangents[:, 3] = np.repeat(ranks(order), strands.points_per_strand)
    segments, prefix = ordered_segments(strands, order)
    return {"positions": positions, "colors": colors, "tangents": tangents, "segments": segments,
            "prefix_segments": prefix}


class StrandBuffers:
    """Strand data on the GPU for one hair object's topology (offsets), tier and defaults.
    The caller knows when the hair changed (its version): ``write_positions`` rewrites
    positions and tangents in place, and nothing is compared or read back. ``uploaded_bytes``
    counts what each call sent."""

    def __init__(self, gpu: GpuContext, strands: StrandSet, tier: Tier,
                 default_thickness: float, default_color):
        strands.validate()
        if strands.point_count >= 2 ** 31:
            raise HairError(f"{strands.point_count} points do not fit 32-bit GPU indices")
        self.gpu = gpu
        self.tier = tier
        self.defaults = (float(default_thickness), tuple(default_color))
        self.strand_count = strands.strand_count
        self.point_count = strands.point_count
        self.segment_count = strands.segment_count
        arrays = strand_arrays(strands, default_thickness, default_color)
        self._positions = arrays["positions"]      # kept: the diameters of a position update
        self._ranks = arrays["tangents"][:, 3].copy()   # kept: a position update keeps the order
        self.prefix_segments = arrays.pop("prefix_segments")
        self.uploaded_bytes = 0
        self.resources = {key: self._create(key, data) for key, data in arrays.items()}

    # -- creation / update ------------------------------------------------------------
    def _texture_shape(self, count: int) -> tuple:
        return DATA_TEXTURE_WIDTH, max(1, -(-count // DATA_TEXTURE_WIDTH))

    def _texture_bytes(self, key: str, data: np.ndarray) -> bytes:
        w, h = self._texture_shape(len(data))
        if key == "segments":
            padded = np.zeros(w * h, np.int32)
            padded[:len(data)] = data.astype(np.int32)
        else:
            padded = np.zeros((w * h, 4), np.float32)
            padded[:len(data)] = data
        return padded.tobytes()

    def _create(self, key: str, data: np.ndarray):
        ctx = self.gpu.ctx
        if self.tier.storage_buffers:
            self.uploaded_bytes += max(data.nbytes, 16)
            return ctx.buffer(data.tobytes() if data.size else b"\0" * 16)
        w, h = self._texture_shape(len(data))
        payload = self._texture_bytes(key, data)
        self.uploaded_bytes += len(payload)
        if key == "segments":
            tex = ctx.texture((w, h), 1, payload, dtype="i4")
        else:
            tex = ctx.texture((w, h), 4, payload, dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def _write(self, key: str, data: np.ndarray):
        res = self.resources[key]
        payload = data.tobytes() if self.tier.storage_buffers else self._texture_bytes(key, data)
        res.write(payload)
        self.uploaded_bytes += len(payload)

    def matches(self, strands: StrandSet, tier: Tier, default_thickness, default_color) -> bool:
        """Same point count, tier and defaults (the caller's version says the topology)."""
        return (tier is self.tier and self.defaults == (float(default_thickness), tuple(default_color))
                and strands.point_count == self.point_count and strands.strand_count == self.strand_count)

    def write_positions(self, strands: StrandSet) -> None:
        """New positions (and tangents: the strands' own or computed) for the same strands;
        the uploaded diameters, colours and segments stay."""
        pts = np.asarray(strands.points, np.float32).reshape(-1, 3)
        if len(pts) != self.point_count:
            raise HairError(f"{len(pts)} positions for {self.point_count} points")
        self._positions[:, :3] = pts
        tangents = np.empty((self.point_count, 4), np.float32)
        tangents[:, :3] = strands.tangents_or_computed()
        tangents[:, 3] = self._ranks
        self._write("positions", self._positions)
        self._write("tangents", tangents)

    # -- use --------------------------------------------------------------------------
    def segments_drawn(self, strands: int) -> int:
        """Segments that draw the first ``strands`` strands of the order."""
        return int(self.prefix_segments[min(max(int(strands), 0), self.strand_count)])

    def bind(self, program=None, first_texture_unit: int = TEXTURE["STRAND_DATA"]):
        """SSBOs to their bindings, or data textures to units for ``program``."""
        if self.tier.storage_buffers:
            for key, binding in SSBO_BINDINGS.items():
                self.resources[key].bind_to_storage_buffer(binding)
            return
        for i, (key, uniform) in enumerate(TEXTURE_UNIFORMS.items()):
            self.resources[key].use(first_texture_unit + i)
            if program is not None and uniform in program:
                program[uniform].value = first_texture_unit + i

    def release(self):
        for res in self.resources.values():
            res.release()
        self.resources.clear()
