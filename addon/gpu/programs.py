"""The program cache of a context: draw programs and compute shaders built from gpu_shaders/
files, each once per (files, tier, defines), dying with the context."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Optional

import moderngl

from . import shader_source
from .dispatch import MAX_GROUPS_X


@dataclass(frozen=True)
class ProgramInfo:
    """What a cached program was built from (on its ``extra``): its files, and the uniforms its
    sources declare (the compiler may have dropped some: uniforms.set_uniforms skips those and
    refuses any other name)."""
    files: str
    declared_uniforms: frozenset


class ProgramCache:
    """Draw programs and compute shaders built from gpu_shaders/ files, once per key. A program
    gets the defines its caller passes (all of them: a shader has no fallback for a missing
    one), HP_TIER and HP_MAX_GROUPS_X."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._programs: dict = {}

    def _defines(self, tier, defines: Optional[Mapping[str, object]]) -> dict:
        """HP_TIER and HP_MAX_GROUPS_X (dispatch.py), then the caller's defines (its shaders' interface: see
        addon.render.shader_interface.render_defines and addon.sim.gpu.sim_defines)."""
        out = {"HP_TIER": tier.code, "HP_MAX_GROUPS_X": MAX_GROUPS_X}
        out.update(defines or {})
        return out

    def _build(self, key: tuple, make: Callable, files: str, stages: tuple):
        """The cached program, or ``make(*sources)`` with its ProgramInfo on ``extra``."""
        prog = self._programs.get(key)
        if prog is None:
            built = [shader_source.build_stage(rel, version, defines) for rel, version, defines in stages]
            try:
                prog = make(*(stage.source for stage in built))
            except Exception as exc:  # moderngl raises a plain Error with the driver log
                numbers = {}
                for i, (rel, _, _) in enumerate(stages):
                    prefix = "fs " if i else ""
                    numbers.update({f"{prefix}{k}": v for k, v in shader_source.describe_source_numbers(rel).items()})
                raise shader_source.ShaderSourceError(
                    f"compiling {files} failed: {exc}\n#line file numbers: {numbers}") from exc
            prog.extra = ProgramInfo(files, frozenset().union(*(stage.uniforms for stage in built)))
            self._programs[key] = prog
        return prog

    def program(self, vertex: str, fragment: str, tier,
                defines: Optional[Mapping[str, object]] = None) -> moderngl.Program:
        all_defines = self._defines(tier, defines)
        key = ("draw", vertex, fragment, tier.name, tuple(sorted(all_defines.items())))
        return self._build(key, lambda vs, fs: self.ctx.program(vertex_shader=vs, fragment_shader=fs),
                           f"{vertex} + {fragment} (tier {tier.name})",
                           ((vertex, tier.glsl_version, all_defines), (fragment, tier.glsl_version, all_defines)))

    def compute(self, rel: str, tier, defines: Optional[Mapping[str, object]] = None) -> moderngl.ComputeShader:
        all_defines = self._defines(tier, defines)
        key = ("compute", rel, tuple(sorted(all_defines.items())))
        return self._build(key, lambda source: self.ctx.compute_shader(source), rel,
                           ((rel, tier.glsl_version, all_defines),))

    def release(self) -> None:
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
