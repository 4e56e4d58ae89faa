"""Stand-in textures the render programs sample when a frame has nothing real to bind."""
from __future__ import annotations

import moderngl
import numpy as np

from .shader_interface import FAR_DEPTH


class FallbackTextures:
    """Stand-ins a program samples when a frame has nothing real to bind: a far light-depth
    map (no shadows) and a zero tangent grid (a grid without tangents). Made on first use."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._far = self._tangent = None

    def far_depth_map(self):
        if self._far is None:
            self._far = self.ctx.texture((1, 1), 1, np.full(1, FAR_DEPTH, np.float32).tobytes(), dtype="f4")
        return self._far

    def zero_tangent(self):
        if self._tangent is None:
            self._tangent = self.ctx.texture3d((1, 1, 1), 4, np.zeros(4, np.float16).tobytes(), dtype="f2")
            self._tangent.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return self._tangent

    def release(self) -> None:
        for tex in (self._far, self._tangent):
            if tex is not None:
                tex.release()
        self._far = self._tangent = None
