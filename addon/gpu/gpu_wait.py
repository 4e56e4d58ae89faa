"""Waiting for the GPU with Python's GIL released. moderngl holds the GIL inside every call,
and a call that needs finished work (a memory barrier, a dispatch after a draw, a read) waits
in it for software GL's rasterizer threads -- seconds at full quality, during which no other
Python thread runs (Blender's UI, on the offscreen path). ``glFinish`` called through ctypes
releases the GIL while it waits; after it the waiting calls find the work done."""
from __future__ import annotations

import ctypes
import functools
import sys
from typing import Callable, Optional


@functools.cache
def _egl_finish() -> Optional[Callable[[], None]]:
    """glFinish of the EGL context current on the calling thread, through ctypes."""
    if sys.platform in ("win32", "darwin"):
        return None
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return None
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    address = egl.eglGetProcAddress(b"glFinish")
    return ctypes.CFUNCTYPE(None)(address) if address else None


def finish_released(ctx) -> None:
    """Wait for ``ctx``'s work (an EGL context current on this thread) with the GIL released;
    moderngl's own finish (the GIL held) where EGL's glFinish cannot be had."""
    finish = _egl_finish()
    if finish is None:
        ctx.finish()
        return
    finish()
