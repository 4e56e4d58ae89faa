"""Compute and render programs of the volume passes, built from gpu_shaders/ with the
renderer's include preprocessor (addon/render/shader_source.py), cached per context."""
from __future__ import annotations

import time
from typing import Mapping, Optional

import moderngl

from .. import shader_source
from ..gl_context import GpuContext, as_gpu_context  # noqa: F401 (re-exported)
from ..passes.base import set_uniforms  # noqa: F401 (re-exported for the volume passes)

GLSL_VERSION = 430
_CACHE_KEY = "volume_programs"


def _defines(defines: Optional[Mapping[str, object]]) -> dict:
    out = {"HP_TIER": 43, "HP_DATA_TEXTURE_WIDTH": 2048}
    out.update(defines or {})
    return out


def _cache(gpu: GpuContext) -> dict:
    return gpu.cache.setdefault(_CACHE_KEY, _ProgramCache())


class _ProgramCache(dict):
    def release(self):
        for prog in self.values():
            prog.release()
        self.clear()


def compute(gpu, rel: str, defines: Optional[Mapping[str, object]] = None) -> moderngl.ComputeShader:
    gpu = as_gpu_context(gpu)
    all_defines = _defines(defines)
    key = ("compute", rel, tuple(sorted(all_defines.items())))
    cache = _cache(gpu)
    prog = cache.get(key)
    if prog is None:
        source = shader_source.build(rel, GLSL_VERSION, all_defines)
        try:
            prog = gpu.ctx.compute_shader(source)
        except Exception as exc:  # the driver log is in the message
            raise shader_source.ShaderSourceError(
                f"compiling {rel} failed: {exc}\n#line file numbers: "
                f"{shader_source.describe_source_numbers(rel)}") from exc
        cache[key] = prog
    return prog


def render(gpu, vertex: str, fragment: str, defines: Optional[Mapping[str, object]] = None,
           version: int = GLSL_VERSION) -> moderngl.Program:
    gpu = as_gpu_context(gpu)
    all_defines = _defines(defines)
    if version < 430:
        all_defines["HP_TIER"] = 33
    key = ("render", vertex, fragment, version, tuple(sorted(all_defines.items())))
    cache = _cache(gpu)
    prog = cache.get(key)
    if prog is None:
        vs = shader_source.build(vertex, version, all_defines)
        fs = shader_source.build(fragment, version, all_defines)
        try:
            prog = gpu.ctx.program(vertex_shader=vs, fragment_shader=fs)
        except Exception as exc:
            raise shader_source.ShaderSourceError(
                f"compiling {vertex} + {fragment} failed: {exc}\n#line file numbers: "
                f"{shader_source.describe_source_numbers(fragment)}") from exc
        cache[key] = prog
    return prog


class GpuTimer:
    """Per-pass GPU milliseconds from timer queries (ctx.query(time=True)).

    With ``wall=True`` each pass is also bracketed by ctx.finish() and timed on the CPU
    (``wall_results``): Mesa llvmpipe reports (near) zero for GL_TIME_ELAPSED, so there the
    wall clock is the only meaningful number. It stalls the pipeline: off on real GPUs.
    """

    def __init__(self, ctx: moderngl.Context, enabled: bool = True, wall: bool = False):
        self.ctx = ctx
        self.enabled = enabled
        self.wall = bool(wall and enabled)
        self._pending = []
        self._wall: dict = {}

    def measure(self, name: str):
        return _Measure(self, name)

    def results(self) -> dict:
        out: dict = {}
        for name, query in self._pending:
            ms = query.elapsed / 1e6 if query is not None else 0.0
            out[name] = out.get(name, 0.0) + ms
        self._pending.clear()
        return out

    def wall_results(self) -> dict:
        out = dict(self._wall)
        self._wall.clear()
        return out


def is_software_renderer(ctx: moderngl.Context) -> bool:
    name = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(word in name for word in ("llvmpipe", "softpipe", "swrast", "lavapipe"))


class _Measure:
    def __init__(self, timer: GpuTimer, name: str):
        self.timer = timer
        self.name = name
        self.query = None

    def __enter__(self):
        if self.timer.wall:
            self.timer.ctx.finish()
            self.start = time.perf_counter()
        if self.timer.enabled:
            self.query = self.timer.ctx.query(time=True)
            self.query.__enter__()
        return self

    def __exit__(self, *exc):
        if self.query is not None:
            self.query.__exit__(*exc)
        if self.timer.wall:
            self.timer.ctx.finish()
            ms = (time.perf_counter() - self.start) * 1e3
            self.timer._wall[self.name] = self.timer._wall.get(self.name, 0.0) + ms
        self.timer._pending.append((self.name, self.query))
        return False
