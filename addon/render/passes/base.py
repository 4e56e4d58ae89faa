"""What every pass shares: the pass interface, program variants and uniform helpers."""
from __future__ import annotations

import abc
from typing import Optional

from ...gpu.gl_context import GpuContext, Tier
from ...gpu.uniforms import mat4_bytes, set_uniforms  # noqa: F401 (the passes' helpers)
from ..shader_interface import render_defines


class ProgramVariants:
    """One pass's program built per set of extra compile-time defines (HP_AO, HP_LOD_DITHER),
    each on first use, with its attribute-less VAO (vertex pulling)."""

    def __init__(self, gpu: GpuContext, tier: Tier, vertex: str, fragment: str, defines: Optional[dict] = None):
        self.gpu, self.tier = gpu, tier
        self.vertex, self.fragment, self.defines = vertex, fragment, dict(defines or {})
        self._built: dict = {}

    def get(self, **extra) -> tuple:
        key = tuple(sorted(extra.items()))
        if key not in self._built:
            program = self.gpu.programs.program(self.vertex, self.fragment, self.tier,
                                                render_defines({**self.defines, **extra}))
            self._built[key] = (program, self.gpu.ctx.vertex_array(program, []))
        return self._built[key]

    def for_object(self, obj, **extra) -> tuple:
        """The variant one hair object draws with this frame (``extra``: the frame's defines):
        with AO when its grid is there, with the LoD dither when it is in the raster/volume
        band."""
        if obj.ambient_occlusion is not None:
            extra["HP_AO"] = 1
        if obj.lod.lod == "blend":
            extra["HP_LOD_DITHER"] = 1
        return self.get(**extra)

    def release(self) -> None:
        for _, vao in self._built.values():
            vao.release()
        self._built.clear()


class RenderPass(abc.ABC):
    """A pass owns its programs and buffers and has one run(frame, obj). A pass over hair
    objects (voxelize, raymarch) gets each object in turn; a frame pass gets None."""

    name = "pass"

    def __init__(self, gpu: GpuContext, tier: Tier):
        self.gpu = gpu
        self.tier = tier

    def kept(self, frame, obj=None) -> Optional[str]:
        """Why last frame's output of this pass still holds (then ``run`` is left out), or
        None when it must run."""
        return None

    @abc.abstractmethod
    def run(self, frame, obj=None) -> None:
        """Draw or compute this pass's part of the frame."""

    def release(self) -> None:
        """Free GL resources; a pass that owns none has nothing to do."""
