"""The attached path, for a Blender that draws with OpenGL: moderngl attaches to Blender's own
context inside the draw handler (once per session) and the renderer draws every frame straight
into the framebuffer Blender has bound, against the scene depth, with the GL state captured
before and restored after everything moderngl or the renderer does.

Outside its draws Blender keeps another context of the same share group current, and a
framebuffer or vertex array name means something else there: the path's objects are released
with Blender's window context made current for a moment (GLX or EGL; WGL and CGL untested)
and the previous context put back."""
from __future__ import annotations

import contextlib
import ctypes
import functools
import sys
from dataclasses import dataclass
from typing import Optional

import moderngl
from _moderngl import DefaultLoader

from ..gpu import gl_state
from ..render import HostTarget, Renderer
from . import compat

EGL_DRAW, EGL_READ = 0x3059, 0x305A


@functools.cache
def _gl_libraries() -> dict:
    """The window-system GL libraries found here, by API name."""
    names = {"win32": {"wgl": "opengl32"}, "darwin": {"cgl": "/System/Library/Frameworks/OpenGL.framework/OpenGL"}}
    found = {}
    for api, library in names.get(sys.platform, {"glx": "libGL.so.1", "egl": "libEGL.so.1"}).items():
        try:
            found[api] = ctypes.CDLL(library)
        except OSError:
            continue
    return found


def _call(api: str, name: str, *args, restype=ctypes.c_void_p):
    function = getattr(_gl_libraries()[api], name)
    function.restype = restype
    return function(*(ctypes.c_void_p(a) if isinstance(a, int) or a is None else a for a in args))


# per API: the queries that capture the current context, and how to make one current again
_CURRENT = {
    "glx": (lambda: (_call("glx", "glXGetCurrentDisplay"), _call("glx", "glXGetCurrentDrawable"),
                     _call("glx", "glXGetCurrentReadDrawable"), _call("glx", "glXGetCurrentContext")),
            lambda h: _call("glx", "glXMakeContextCurrent", *h, restype=ctypes.c_int)),
    "egl": (lambda: (_call("egl", "eglGetCurrentDisplay"), _call("egl", "eglGetCurrentSurface", ctypes.c_int(EGL_DRAW)),
                     _call("egl", "eglGetCurrentSurface", ctypes.c_int(EGL_READ)), _call("egl", "eglGetCurrentContext")),
            lambda h: _call("egl", "eglMakeCurrent", *h, restype=ctypes.c_uint)),
    "wgl": (lambda: (_call("wgl", "wglGetCurrentDC"), _call("wgl", "wglGetCurrentContext")),
            lambda h: _call("wgl", "wglMakeCurrent", *h, restype=ctypes.c_int)),
    "cgl": (lambda: (_call("cgl", "CGLGetCurrentContext"),),
            lambda h: _call("cgl", "CGLSetCurrentContext", *h, restype=ctypes.c_int) == 0),
}


@dataclass(frozen=True)
class CurrentContext:
    """The GL context current on this thread and what makes it current again: Blender keeps
    another context current outside its draws, so the attached path releases its objects with
    Blender's window context made current for a moment (and the previous one put back)."""

    api: Optional[str]
    handles: tuple

    @classmethod
    def capture(cls) -> "CurrentContext":
        for api in _gl_libraries():
            handles = tuple(h or 0 for h in _CURRENT[api][0]())
            if handles[-1]:
                return cls(api, handles)
        return cls(None, ())

    @contextlib.contextmanager
    def made_current(self):
        """This context current inside the block; whatever was current before, after."""
        previous = CurrentContext.capture()
        if previous == self:
            yield
            return
        if self.api is None or not _CURRENT[self.api][1](self.handles):
            raise RuntimeError("cannot make Blender's window GL context current again")
        try:
            yield
        finally:
            if previous.api is not None:
                _CURRENT[previous.api][1](previous.handles)
            elif self.api in ("glx", "egl"):
                _CURRENT[self.api][1]((self.handles[0], 0, 0, 0))
            else:
                _CURRENT[self.api][1]((0,) * len(self.handles))


class AttachedPath:
    """Blender's own OpenGL context, attached by moderngl inside the draw handler (once per
    session); every frame goes into the framebuffer Blender has bound (``detect_framebuffer``),
    the GL state captured before and restored after everything moderngl or the renderer does."""

    name = "attached"

    def __init__(self):
        with gl_state.preserved():
            # DefaultLoader: moderngl's own detection gives up once the process has another
            # moderngl context (the offscreen thread's, a headless render's)
            self.ctx = moderngl.create_context(context=DefaultLoader(), require=330)
            self.renderer = Renderer(self.ctx)
        self.gl_context = CurrentContext.capture()
        self._last = None            # (region, key) of the frame the renderer's layers hold
        self._builder = None         # offscreen.OffscreenPath building refined frames, once one was asked for

    def describe(self) -> str:
        code = self.ctx.version_code
        return f"attached (Blender's OpenGL {code // 100}.{code // 10 % 10}, {self.renderer.gpu.renderer})"

    def draw(self, hair, view, lights, settings, display, key, viewport, region=0, meshes=(),
             background: bool = False) -> dict:
        """Render the frame into Blender's framebuffer; when the region's frame ``key`` is the
        last one drawn, composite the kept layers again instead (Blender redraws a view for
        many reasons that change nothing of ours). ``meshes``: the scene's, which Blender draws:
        they shadow the hair, and the hair's shadow is multiplied onto Blender's drawing of them.
        ``background`` (a refined frame): Blender's context is only ours inside its draw, where a
        refined frame would freeze Blender for seconds, so it is built beside it on a context of
        its own (offscreen.py's path, in slices on its thread) while this path's last frame is
        composited again, and composited through the gpu module once whole (Blender 4.2+; 3.4, attached
        only when HAIR_PREVIEW_OFFSCREEN=0 says so, draws it whole: compat.builds_beside_opengl)."""
        if background and self._last is not None and self._last[0] == region and compat.builds_beside_opengl():
            return self._built().draw(hair, view, lights, settings, display, key, viewport, region, meshes,
                                      background=True, meanwhile=lambda: self._again(viewport, display))
        if self._builder is not None:
            self._builder.abandon(region)
        with gl_state.preserved() as found:
            target = self._target(viewport, display, found)
            again = self.renderer.composite_again(target) if self._last == (region, key) else None
            if again is not None:
                return again
            self._last = None
            report = self.renderer.render(hair, view, lights, settings, target=target, meshes=meshes).report
        self._last = (region, key)
        return dict(report, composited_again=False)

    def _target(self, viewport, display, found) -> HostTarget:
        return HostTarget(self.ctx.detect_framebuffer(), viewport, display.display, display.exposure,
                          display.gamma, found["framebuffer_srgb"], display.depth_bias, display.passepartout)

    def _again(self, viewport, display) -> dict:
        """The last frame's layers composited again (what shows while a refined frame builds)."""
        with gl_state.preserved() as found:
            return self.renderer.composite_again(self._target(viewport, display, found)) or {}

    def _built(self):
        """The path that builds refined frames beside Blender's draw (made on first use)."""
        if self._builder is None:
            from .offscreen import OffscreenPath
            self._builder = OffscreenPath("refined frames beside Blender's OpenGL draw")
        return self._builder

    def refining(self) -> bool:
        return self._builder is not None and self._builder.refining()

    def refined(self) -> bool:
        return self._builder is not None and self._builder.refined()

    def drop_kept_frames(self) -> None:
        self._last = None
        if self._builder is not None:
            self._builder.drop_kept_frames()

    def forget(self, key: str) -> None:
        self._last = None
        if self._builder is not None:
            self._builder.forget(key)
        with gl_state.preserved():
            self.renderer.forget(key)

    def release(self, gl: bool = True) -> None:
        """Free the GL objects, in Blender's window context made current for it when another
        one is (``gl=False``: the window is gone, and its context with it: no GL call)."""
        renderer, self.renderer, self.ctx = self.renderer, None, None
        if self._builder is not None:
            self._builder.release(gl)
            self._builder = None
        if renderer is None or not gl:
            return
        try:
            with self.gl_context.made_current(), gl_state.preserved():
                renderer.release()
                renderer.gpu.release()
        except RuntimeError as exc:
            print(f"Hair Preview: the viewport's GL objects were left to Blender ({exc})", file=sys.stderr)
