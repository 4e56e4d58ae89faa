"""The frame's output images on the GPU and their readback (row 0 = top)."""
from __future__ import annotations

import numpy as np

from .gl_context import GpuContext


class FrameTargets:
    """color: RGBA32F premultiplied linear; aux: RGBA32F (camera depth, 1 - shadow,
    fragment count, hit). Both clear to zero, so 'no hair' needs no special clear value.

    ao (made on first use, only for frames where the ambient occlusion pass ran): R32F
    1 - AO of the nearest fragment, also cleared to zero. The passes that write it draw
    through ``ao_framebuffer`` (color, aux, ao); ``fbo``/``fbo_no_depth`` keep two
    attachments, so programs without an AO output never touch it. ``read`` returns 'ao'
    only when it was written this frame."""

    def __init__(self, gpu: GpuContext, width: int, height: int):
        ctx = gpu.ctx
        self.size = (int(width), int(height))
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.aux = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.aux], depth_attachment=self.depth)
        self.fbo_no_depth = ctx.framebuffer(color_attachments=[self.color, self.aux])
        self._gpu = gpu
        self.ao = self._ao_fbo = self._ao_fbo_no_depth = self._ao_only = None
        self.ao_written = False

    def clear(self):
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ao_written = False

    def ao_framebuffer(self, depth: bool = True):
        """The (color, aux, ao) framebuffer, with or without the depth buffer. The first call
        in a frame clears the ao attachment and marks it written."""
        if self.ao is None:
            ctx = self._gpu.ctx
            self.ao = ctx.texture(self.size, 1, dtype="f4")
            self._ao_only = ctx.framebuffer(color_attachments=[self.ao])
            self._ao_fbo = ctx.framebuffer(color_attachments=[self.color, self.aux, self.ao],
                                           depth_attachment=self.depth)
            self._ao_fbo_no_depth = ctx.framebuffer(color_attachments=[self.color, self.aux, self.ao])
        if not self.ao_written:
            self._ao_only.clear(0.0, 0.0, 0.0, 0.0)
            self.ao_written = True
        return self._ao_fbo if depth else self._ao_fbo_no_depth

    def read(self, background_depth: float) -> dict:
        w, h = self.size
        color = np.frombuffer(self.color.read(), np.float32).reshape(h, w, 4)[::-1]
        aux = np.frombuffer(self.aux.read(), np.float32).reshape(h, w, 4)[::-1]
        hit = aux[..., 3] > 0.5
        color = np.nan_to_num(color, nan=0.0, posinf=65000.0, neginf=0.0)
        aux = np.nan_to_num(aux, nan=0.0, posinf=0.0, neginf=0.0)
        images = {
            "color": np.ascontiguousarray(color),
            "coverage": np.ascontiguousarray(np.clip(color[..., 3], 0.0, 1.0)),
            "depth": np.where(hit, aux[..., 0], np.float32(background_depth)).astype(np.float32),
            "shadow": np.where(hit, np.clip(1.0 - aux[..., 1], 0.0, 1.0), 1.0).astype(np.float32),
            "fragments": np.ascontiguousarray(aux[..., 2]),
        }
        if self.ao_written:
            ao = np.frombuffer(self.ao.read(), np.float32).reshape(h, w)[::-1]
            ao = np.nan_to_num(ao, nan=0.0, posinf=0.0, neginf=0.0)
            images["ao"] = np.where(hit, np.clip(1.0 - ao, 0.0, 1.0), 1.0).astype(np.float32)
        return images

    def release(self):
        for res in (self.fbo, self.fbo_no_depth, self._ao_fbo, self._ao_fbo_no_depth, self._ao_only,
                    self.color, self.aux, self.ao, self.depth):
            if res is not None:
                res.release()
