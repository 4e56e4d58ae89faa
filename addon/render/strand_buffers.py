"""GPU copies of a StrandSet for vertex pulling: built once, positions rewritten in place.

Four arrays (see gpu_shaders/common/strand_layout.glsl): per point position+diameter,
colour+transparency, tangent (vec4 each), and per segment the index of its first point.
Tier 4.3 keeps them in SSBOs (bindings 0-3); tier 3.3 in 2-D data textures.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..strands import HairError, StrandSet
from .gl_context import DATA_TEXTURE_WIDTH, GpuContext, Tier

SSBO_BINDINGS = {"positions": 0, "colors": 1, "tangents": 2, "segments": 3}
TEXTURE_UNIFORMS = {"positions": "strand_position_tex", "colors": "strand_color_tex",
                    "tangents": "strand_tangent_tex", "segments": "strand_segment_tex"}


def strand_arrays(strands: StrandSet, default_thickness: float, default_color) -> dict:
    """The four upload arrays (float32 (P,4) x3, uint32 (S_seg,))."""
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
    tangents = np.zeros((n, 4), np.float32)
    tangents[:, :3] = strands.tangents_or_computed()
    segments = strands.segment_indices()[:, 0].astype(np.uint32) if n else np.zeros(0, np.uint32)
    return {"positions": positions, "colors": colors, "tangents": tangents, "segments": segments}


class StrandBuffers:
    """Strand data on the GPU for one topology (offsets) and tier."""

    def __init__(self, gpu: GpuContext, strands: StrandSet, tier: Tier,
                 default_thickness: float, default_color):
        strands.validate()
        if strands.point_count >= 2 ** 31:
            raise HairError(f"{strands.point_count} points do not fit 32-bit GPU indices")
        self.gpu = gpu
        self.tier = tier
        self.offsets = strands.offsets.copy()
        self.defaults = (float(default_thickness), tuple(default_color))
        self.strand_count = strands.strand_count
        self.point_count = strands.point_count
        self.segment_count = strands.segment_count
        self.source_id = id(strands)
        self._points = strands.points.copy()
        self._attributes = self._attribute_copies(strands)
        arrays = strand_arrays(strands, default_thickness, default_color)
        self.resources = {}
        for key, data in arrays.items():
            self.resources[key] = self._create(key, data)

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
            return ctx.buffer(data.tobytes() if data.size else b"\0" * 16)
        w, h = self._texture_shape(len(data))
        if key == "segments":
            tex = ctx.texture((w, h), 1, self._texture_bytes(key, data), dtype="i4")
        else:
            tex = ctx.texture((w, h), 4, self._texture_bytes(key, data), dtype="f4")
        import moderngl
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex

    def _write(self, key: str, data: np.ndarray):
        res = self.resources[key]
        if self.tier.storage_buffers:
            res.write(data.tobytes())
        else:
            res.write(self._texture_bytes(key, data))

    def matches(self, strands: StrandSet, tier: Tier, default_thickness, default_color) -> bool:
        """Same topology, tier and defaults: the buffers can be updated in place."""
        return (tier is self.tier and self.defaults == (float(default_thickness), tuple(default_color))
                and strands.point_count == self.point_count
                and np.array_equal(strands.offsets, self.offsets))

    def update(self, strands: StrandSet, default_thickness, default_color) -> bool:
        """Rewrite the point arrays in place (buffer.write). Returns whether anything changed.
        Raises HairError when the topology differs (make new buffers then)."""
        if strands.point_count != self.point_count or not np.array_equal(strands.offsets, self.offsets):
            raise HairError("strand topology changed: build new StrandBuffers")
        same_points = np.array_equal(strands.points, self._points)
        current = (strands.thickness, strands.transparency, strands.color, strands.tangents)
        same_attributes = all(
            (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
            for a, b in zip(current, self._attributes))
        if same_points and same_attributes:
            return False  # an unchanged frame copies and uploads nothing
        arrays = strand_arrays(strands, default_thickness, default_color)
        self._write("positions", arrays["positions"])
        self._write("tangents", arrays["tangents"])
        if not same_attributes:
            self._write("colors", arrays["colors"])
        self._points = strands.points.copy()
        if not same_attributes:
            self._attributes = self._attribute_copies(strands)
        self.source_id = id(strands)
        return True

    def _attribute_copies(self, strands: StrandSet) -> tuple:
        return tuple(None if a is None else a.copy()
                     for a in (strands.thickness, strands.transparency, strands.color, strands.tangents))

    def update_positions(self, points: np.ndarray, tangents: Optional[np.ndarray] = None,
                         thickness: Optional[np.ndarray] = None):
        """Fast path for simulation: new positions (and tangents) for the same strands."""
        pts = np.ascontiguousarray(points, np.float32).reshape(-1, 3)
        if len(pts) != self.point_count:
            raise HairError(f"{len(pts)} positions for {self.point_count} points")
        tmp = StrandSet(points=pts, offsets=self.offsets, thickness=thickness, tangents=tangents)
        arrays = strand_arrays(tmp, self.defaults[0], self.defaults[1])
        if thickness is None:  # keep the uploaded diameters
            arrays["positions"][:, 3] = self._diameters()
        self._write("positions", arrays["positions"])
        self._write("tangents", arrays["tangents"])
        self._points = pts.copy()
        self.source_id = None

    def _diameters(self) -> np.ndarray:
        res = self.resources["positions"]
        raw = np.frombuffer(res.read(), np.float32).reshape(-1, 4)
        return raw[:self.point_count, 3]

    # -- use --------------------------------------------------------------------------
    def bind(self, program=None, first_texture_unit: int = 8):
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
