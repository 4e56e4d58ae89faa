"""GPU resources shared by every pass: the program cache of a context and the renderer's
timer pool.

Programs are compiled once per context (a draw program or a compute shader, with its
defines) and die with the context. Timer queries cannot be released in moderngl 5.13, so the
pool keeps one per name for the renderer's life instead of one per pass and frame.
"""
from __future__ import annotations

import time
from typing import Callable, Mapping, Optional

import moderngl
import numpy as np

from . import shader_source
from .shader_interface import FAR_DEPTH, shader_defines

TIMER_SATURATED = 0xFFFFFFFF  # moderngl reads GL_TIME_ELAPSED as 32 bits: > 4.29 s saturates


class ProgramCache:
    """Draw programs and compute shaders built from gpu_shaders/ files, once per key."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._programs: dict = {}

    def _defines(self, tier, defines: Optional[Mapping[str, object]]) -> dict:
        out = shader_defines()
        out["HP_TIER"] = tier.code
        out.update(defines or {})
        return out

    def _build(self, key: tuple, make: Callable, files: str, numbers: dict):
        prog = self._programs.get(key)
        if prog is None:
            try:
                prog = make()
            except Exception as exc:  # moderngl raises a plain Error with the driver log
                raise shader_source.ShaderSourceError(
                    f"compiling {files} failed: {exc}\n#line file numbers: {numbers}") from exc
            self._programs[key] = prog
        return prog

    def program(self, vertex: str, fragment: str, tier,
                defines: Optional[Mapping[str, object]] = None) -> moderngl.Program:
        all_defines = self._defines(tier, defines)
        key = ("draw", vertex, fragment, tier.name, tuple(sorted(all_defines.items())))

        def make():
            return self.ctx.program(
                vertex_shader=shader_source.build(vertex, tier.glsl_version, all_defines),
                fragment_shader=shader_source.build(fragment, tier.glsl_version, all_defines))
        numbers = {**shader_source.describe_source_numbers(vertex),
                   **{f"fs {k}": v for k, v in shader_source.describe_source_numbers(fragment).items()}}
        return self._build(key, make, f"{vertex} + {fragment} (tier {tier.name})", numbers)

    def compute(self, rel: str, tier, defines: Optional[Mapping[str, object]] = None) -> moderngl.ComputeShader:
        all_defines = self._defines(tier, defines)
        key = ("compute", rel, tuple(sorted(all_defines.items())))
        return self._build(key, lambda: self.ctx.compute_shader(
            shader_source.build(rel, tier.glsl_version, all_defines)), rel,
            shader_source.describe_source_numbers(rel))

    def release(self) -> None:
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()


class TimerPool:
    """Milliseconds per named piece of GPU work, from one reused timer query per name.

    Reading a query's result waits for the work, so a timed frame syncs once per pass: the
    viewport turns timing off. ``wall=True`` (software GL: llvmpipe reads ~0 for compute
    work) brackets the work with ``finish`` and takes the wall clock instead. Disabled,
    ``measure`` runs the work and returns 0."""

    def __init__(self, ctx: moderngl.Context, enabled: bool = True, wall: bool = False):
        self.ctx = ctx
        self.enabled = enabled
        self.wall = wall
        self._queries: dict = {}

    def measure(self, name: str, work: Callable[[], object]) -> float:
        if not self.enabled:
            work()
            return 0.0
        query = self._queries.get(name)
        if query is None:
            query = self._queries[name] = self.ctx.query(time=True)
        if self.wall:
            self.ctx.finish()
        start = time.perf_counter()
        with query:
            work()
        if self.wall:
            self.ctx.finish()
        elapsed = query.elapsed                    # waits for the GPU to finish the work
        wall_ms = (time.perf_counter() - start) * 1e3
        if self.wall or elapsed is None or elapsed < 0 or elapsed >= TIMER_SATURATED:
            return wall_ms
        return elapsed / 1e6

    @property
    def query_count(self) -> int:
        return len(self._queries)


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
