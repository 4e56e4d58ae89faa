"""The frame's output images on the GPU and their readback (row 0 = top)."""
from __future__ import annotations

import numpy as np

from .gl_context import GpuContext


class FrameTargets:
    """color: RGBA32F premultiplied linear; aux: RGBA32F (camera depth, 1 - shadow,
    fragment count, hit). Both clear to zero, so 'no hair' needs no special clear value."""

    def __init__(self, gpu: GpuContext, width: int, height: int):
        ctx = gpu.ctx
        self.size = (int(width), int(height))
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.aux = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.aux], depth_attachment=self.depth)
        self.fbo_no_depth = ctx.framebuffer(color_attachments=[self.color, self.aux])

    def clear(self):
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)

    def read(self, background_depth: float) -> dict:
        w, h = self.size
        color = np.frombuffer(self.color.read(), np.float32).reshape(h, w, 4)[::-1]
        aux = np.frombuffer(self.aux.read(), np.float32).reshape(h, w, 4)[::-1]
        hit = aux[..., 3] > 0.5
        color = np.nan_to_num(color, nan=0.0, posinf=65000.0, neginf=0.0)
        aux = np.nan_to_num(aux, nan=0.0, posinf=0.0, neginf=0.0)
        return {
            "color": np.ascontiguousarray(color),
            "coverage": np.ascontiguousarray(np.clip(color[..., 3], 0.0, 1.0)),
            "depth": np.where(hit, aux[..., 0], np.float32(background_depth)).astype(np.float32),
            "shadow": np.where(hit, np.clip(1.0 - aux[..., 1], 0.0, 1.0), 1.0).astype(np.float32),
            "fragments": np.ascontiguousarray(aux[..., 2]),
        }

    def release(self):
        for res in (self.fbo, self.fbo_no_depth, self.color, self.aux, self.depth):
            res.release()
