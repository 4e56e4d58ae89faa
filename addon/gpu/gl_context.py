"""GL contexts for the renderer and the capability tier, decided once per context.

Tiers:
  "4.3"  GL 4.3+: SSBO vertex pulling, image atomics, per-pixel linked lists, compute.
  "3.3"  GL 3.3-4.2: vertex pulling from data textures; no linked lists, no compute
         (transparency and coverage AA fall back to the opaque strand pass).
A lower tier can be forced per frame (Settings.force_tier) so the fallback is testable on
any machine; a higher tier than the context has is never used.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import moderngl

from .programs import ProgramCache


@dataclass(frozen=True)
class Tier:
    name: str              # "4.3" or "3.3"
    glsl_version: int      # 430 / 330
    linked_lists: bool
    compute: bool
    storage_buffers: bool

    @property
    def code(self) -> int:  # 43 / 33, the HP_TIER define
        return self.glsl_version // 10

    def missing(self) -> list[str]:
        """What this tier turns off (for the UI)."""
        if self.linked_lists:
            return []
        return ["per-pixel linked lists (transparency, coverage AA)", "compute passes",
                "SSBO vertex pulling (data textures instead)"]


TIER_43 = Tier("4.3", 430, True, True, True)
TIER_33 = Tier("3.3", 330, False, False, False)
TIERS = {"4.3": TIER_43, "3.3": TIER_33}


def tier_for_version(version_code: int) -> Tier:
    if version_code >= 430:
        return TIER_43
    if version_code >= 330:
        return TIER_33
    raise RuntimeError(f"OpenGL {version_code // 100}.{version_code // 10 % 10} is below 3.3; "
                       "the hair renderer needs at least 3.3 core")


def parse_tier(value) -> Optional[Tier]:
    """'4.3' / '3.3' / 4.3 / 33 / 430 / Tier / None -> Tier or None."""
    if value is None or isinstance(value, Tier):
        return value
    text = str(value).strip()
    aliases = {"4.3": "4.3", "43": "4.3", "430": "4.3", "3.3": "3.3", "33": "3.3", "330": "3.3"}
    if text not in aliases:
        raise ValueError(f"unknown tier {value!r}; use '4.3' or '3.3'")
    return TIERS[aliases[text]]


class GpuContext:
    """One moderngl context, its tier and its program cache.

    Build with :func:`create_headless_context` or :func:`attach_current_context`. What a
    frame needs besides programs (buffers, targets, grids) belongs to the Renderer.
    """

    def __init__(self, ctx: moderngl.Context, owned: bool):
        self.ctx = ctx
        self.owned = owned
        self.tier = tier_for_version(ctx.version_code)
        self.renderer = ctx.info.get("GL_RENDERER", "?")
        self.max_storage_block_bytes = int(ctx.info.get("GL_MAX_SHADER_STORAGE_BLOCK_SIZE", 1 << 27) or (1 << 27)) \
            if self.tier.storage_buffers else 0
        self.max_texture_size = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 8192) or 8192)
        self.software = any(word in str(self.renderer).lower()
                            for word in ("llvmpipe", "softpipe", "swrast", "lavapipe"))
        self.programs = ProgramCache(ctx)

    def make_current(self) -> None:
        """Make our own (headless) context current. Another GL user in the process
        (Blender's EEVEE or Workbench in background renders) leaves its context current, and
        our draws would go there. It stays current afterwards: glcontext's EGL exit does not
        restore the previous context, and Blender makes its own current before each use. An
        attached (viewport) context is current already and is left alone."""
        if self.owned:
            self.ctx.__enter__()

    def effective_tier(self, forced=None) -> Tier:
        """The tier a frame runs at: the context's, or a forced lower one."""
        want = parse_tier(forced)
        if want is None or want.glsl_version >= self.tier.glsl_version:
            return self.tier
        return want

    def release(self):
        self.programs.release()
        if self.owned:
            self.ctx.release()


def create_headless_context(require: int = 430) -> GpuContext:
    """Standalone EGL context (no window). Falls back to 3.3 core when 4.3 is not there."""
    last = None
    for version in sorted({require, 330}, reverse=True):
        try:
            return GpuContext(moderngl.create_standalone_context(backend="egl", require=version), True)
        except Exception as exc:  # noqa: BLE001 - try the next version, report the last failure
            last = exc
    raise RuntimeError(f"no headless OpenGL 3.3+ context through EGL: {last}")


def attach_current_context(backend: Optional[str] = None) -> GpuContext:
    """Attach to the context current on this thread (e.g. Blender's, in a draw handler).
    backend: None lets moderngl detect it (GLX / WGL / CGL); 'egl' for an EGL context."""
    kwargs = {} if backend is None else {"backend": backend}
    return GpuContext(moderngl.create_context(**kwargs), False)


def as_gpu_context(ctx) -> GpuContext:
    """GpuContext from a GpuContext, a moderngl.Context (wrapped once: the wrapper rides on
    the context's ``extra`` slot and dies with it), or None (the shared headless context)."""
    global _DEFAULT
    if isinstance(ctx, GpuContext):
        return ctx
    if ctx is None:
        if _DEFAULT is None:
            _DEFAULT = create_headless_context()
        return _DEFAULT
    if isinstance(ctx, moderngl.Context):
        if not isinstance(ctx.extra, GpuContext):
            ctx.extra = GpuContext(ctx, False)
        return ctx.extra
    raise TypeError(f"expected a GpuContext or moderngl.Context, got {type(ctx).__name__}")


_DEFAULT: Optional[GpuContext] = None  # render_frame(ctx=None): one headless context per process
