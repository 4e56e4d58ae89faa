"""What every pass shares: the per-frame state it reads and small uniform helpers."""
from __future__ import annotations

import abc

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..gl_context import GpuContext, Tier


def mat4_bytes(m) -> bytes:
    """numpy row-major (column-vector convention) -> GLSL column-major mat4 bytes."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float64).reshape(4, 4).T, dtype=np.float32).tobytes()


def set_uniforms(program, values: dict):
    """Set uniforms the program actually has (the compiler drops unused ones)."""
    for name, value in values.items():
        if name not in program:
            continue
        member = program[name]
        if isinstance(value, (bytes, bytearray)):
            member.write(value)
        else:
            member.value = value


@dataclass
class FrameState:
    """Everything a pass may read or leave for the next ones during one frame."""

    gpu: GpuContext
    tier: Tier
    plan: "object"            # frame_graph.FramePlan
    buffers: Optional[object]  # StrandBuffers
    targets: "object"          # targets.FrameTargets
    shadow: Optional[object] = None  # light_depth.ShadowAtlas once the depth maps ran
    ambient_occlusion: Optional[object] = None  # ambient_occlusion.AmbientOcclusionGrid once AO ran
    stats: dict = field(default_factory=dict)


class ProgramVariants:
    """One pass's program built per set of extra compile-time defines (e.g. HP_AO), each
    on first use, with its attribute-less VAO (vertex pulling)."""

    def __init__(self, gpu: GpuContext, tier: Tier, vertex: str, fragment: str, defines: dict):
        self.gpu, self.tier = gpu, tier
        self.vertex, self.fragment, self.defines = vertex, fragment, dict(defines)
        self._built: dict = {}

    def get(self, **extra) -> tuple:
        key = tuple(sorted(extra.items()))
        if key not in self._built:
            program = self.gpu.program(self.vertex, self.fragment, self.tier, {**self.defines, **extra})
            self._built[key] = (program, self.gpu.ctx.vertex_array(program, []))
        return self._built[key]

    def for_frame(self, frame: "FrameState") -> tuple:
        """The AO variant when the ambient occlusion pass ran this frame, else the plain one."""
        return self.get(HP_AO=1) if frame.ambient_occlusion is not None else self.get()

    def release(self) -> None:
        for _, vao in self._built.values():
            vao.release()
        self._built.clear()


class RenderPass(abc.ABC):
    """A pass owns its programs and buffers and has one run(frame)."""

    name = "pass"

    def __init__(self, gpu: GpuContext, tier: Tier):
        self.gpu = gpu
        self.tier = tier

    @abc.abstractmethod
    def run(self, frame: FrameState) -> None:
        """Draw or compute this pass's part of the frame."""

    def release(self) -> None:
        """Free GL resources; a pass that owns none has nothing to do."""
