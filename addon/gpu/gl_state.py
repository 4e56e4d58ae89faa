"""Snapshot and restore of the raw OpenGL state around a frame.

In the viewport we draw inside the host's GL context (Blender shares its context with us through
``moderngl.create_context()``), so a frame must leave the GL state exactly as it found it:
``with preserved(): ...``. The state is read with glGet* through ctypes, not through moderngl,
whose Python-side bookkeeping (``ctx.fbo``, its cached enable flags) is not what the driver holds.

Covers what the renderer and moderngl touch (see the tables below) on a 3.3+ core context; rows
of a newer GL than the current context are skipped.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import sys

GL_MAJOR_VERSION, GL_MINOR_VERSION = 0x821B, 0x821C
GL_TEXTURE0 = 0x84C0
GL_SHADER_STORAGE_BUFFER, GL_UNIFORM_BUFFER = 0x90D2, 0x8A11
GL_DRAW_FRAMEBUFFER, GL_READ_FRAMEBUFFER = 0x8CA9, 0x8CA8
GL_ARRAY_BUFFER, GL_ATOMIC_COUNTER_BUFFER = 0x8892, 0x92C0
GL_DISPATCH_INDIRECT_BUFFER, GL_DRAW_INDIRECT_BUFFER = 0x90EE, 0x8F3F
GL_COPY_READ_BUFFER, GL_COPY_WRITE_BUFFER = 0x8F36, 0x8F37  # also their binding queries
GL_PIXEL_PACK_BUFFER, GL_PIXEL_UNPACK_BUFFER = 0x88EB, 0x88EC
GL_PACK_ALIGNMENT, GL_UNPACK_ALIGNMENT = 0x0D05, 0x0CF5
GL_MAX_TEXTURE_IMAGE_UNITS, GL_MAX_COMBINED_TEXTURE_IMAGE_UNITS = 0x8872, 0x8B4D

# Plain state: (snapshot key, glGet enums, values per enum, restore function, its leading
# arguments, GL version x10). The value is the glGet results of all enums, in the restore
# function's argument order.
_INT_FIELDS = (
    ("program", (0x8B8D,), 1, "glUseProgram", (), 0),
    ("vertex_array", (0x85B5,), 1, "glBindVertexArray", (), 0),
    ("draw_framebuffer", (0x8CA6,), 1, "glBindFramebuffer", (GL_DRAW_FRAMEBUFFER,), 0),
    ("read_framebuffer", (0x8CAA,), 1, "glBindFramebuffer", (GL_READ_FRAMEBUFFER,), 0),
    ("viewport", (0x0BA2,), 4, "glViewport", (), 0),
    ("scissor_box", (0x0C10,), 4, "glScissor", (), 0),
    ("blend_func", (0x80C9, 0x80C8, 0x80CB, 0x80CA), 1, "glBlendFuncSeparate", (), 0),
    ("blend_equation", (0x8009, 0x883D), 1, "glBlendEquationSeparate", (), 0),
    ("depth_func", (0x0B74,), 1, "glDepthFunc", (), 0),
    ("depth_mask", (0x0B72,), 1, "glDepthMask", (), 0),
    ("cull_face_mode", (0x0B45,), 1, "glCullFace", (), 0),
    ("front_face", (0x0B46,), 1, "glFrontFace", (), 0),
    ("pack_alignment", (GL_PACK_ALIGNMENT,), 1, "glPixelStorei", (GL_PACK_ALIGNMENT,), 0),
    ("unpack_alignment", (GL_UNPACK_ALIGNMENT,), 1, "glPixelStorei", (GL_UNPACK_ALIGNMENT,), 0),
    # generic buffer bindings; after the indexed ones on restore (glBindBufferBase sets them too)
    ("array_buffer", (0x8894,), 1, "glBindBuffer", (GL_ARRAY_BUFFER,), 0),
    ("copy_read_buffer", (GL_COPY_READ_BUFFER,), 1, "glBindBuffer", (GL_COPY_READ_BUFFER,), 0),
    ("copy_write_buffer", (GL_COPY_WRITE_BUFFER,), 1, "glBindBuffer", (GL_COPY_WRITE_BUFFER,), 0),
    ("pixel_pack_buffer", (0x88ED,), 1, "glBindBuffer", (GL_PIXEL_PACK_BUFFER,), 0),
    ("pixel_unpack_buffer", (0x88EF,), 1, "glBindBuffer", (GL_PIXEL_UNPACK_BUFFER,), 0),
    ("uniform_buffer", (0x8A28,), 1, "glBindBuffer", (GL_UNIFORM_BUFFER,), 0),
    ("draw_indirect_buffer", (0x8F43,), 1, "glBindBuffer", (GL_DRAW_INDIRECT_BUFFER,), 40),
    ("atomic_counter_buffer", (0x92C1,), 1, "glBindBuffer", (GL_ATOMIC_COUNTER_BUFFER,), 42),
    ("shader_storage_buffer", (0x90D3,), 1, "glBindBuffer", (GL_SHADER_STORAGE_BUFFER,), 43),
    ("dispatch_indirect_buffer", (0x90EF,), 1, "glBindBuffer", (GL_DISPATCH_INDIRECT_BUFFER,), 43),
    ("active_texture", (0x84E0,), 1, "glActiveTexture", (), 0),  # last: the unit loops move it
)
_FLOAT_FIELDS = (
    ("clear_color", (0x0C22,), 4, "glClearColor", (), 0),
    ("clear_depth", (0x0B73,), 1, "glClearDepth", (), 0),
    ("polygon_offset", (0x8038, 0x2A00), 1, "glPolygonOffset", (), 0),
    ("point_size", (0x0B11,), 1, "glPointSize", (), 0),
)
# glEnable / glDisable capabilities: (snapshot key, enum)
_CAPS = (
    ("blend", 0x0BE2), ("depth_test", 0x0B71), ("cull_face", 0x0B44), ("scissor_test", 0x0C11),
    ("stencil_test", 0x0B90), ("polygon_offset_fill", 0x8037), ("program_point_size", 0x8642),
    ("rasterizer_discard", 0x8C89), ("framebuffer_srgb", 0x8DB9), ("multisample", 0x809D),
    ("depth_clamp", 0x864F), ("primitive_restart", 0x8F9D),
)
# Indexed state, keys "name[i]": (name, glGetInteger64i_v enums, values per enum, indices,
# the GL_MAX_* that caps them, restore function called as f(*leading, i, *values), leading
# arguments, GL version x10)
_INDEXED = (
    ("shader_storage", (0x90D3, 0x90D4, 0x90D5), 1, 16, 0x90DD, "glBindBufferRange",
     (GL_SHADER_STORAGE_BUFFER,), 43),
    ("uniform_block", (0x8A28, 0x8A29, 0x8A2A), 1, 8, 0x8A2F, "glBindBufferRange", (GL_UNIFORM_BUFFER,), 0),
    ("image_unit", (0x8F3A, 0x8F3B, 0x8F3C, 0x8F3D, 0x8F3E, 0x906E), 1, 8, 0x8F38, "glBindImageTexture", (), 42),
    ("color_mask", (0x0C23,), 4, 8, 0x8824, "glColorMaski", (), 0),  # GL_COLOR_WRITEMASK per draw buffer
)
# Per texture unit, key "texture[unit]": (target, its binding query)
_TEXTURE_TARGETS = ((0x0DE1, 0x8069), (0x806F, 0x806A))  # 2D, 3D
_TEXTURE_UNITS = 16

# argument letters: e/u GLenum/GLuint, i GLint, b GLboolean, f GLfloat, d GLdouble,
# z GLintptr/GLsizeiptr, p pointer
_ARGUMENT_TYPES = {"e": ctypes.c_uint, "u": ctypes.c_uint, "i": ctypes.c_int, "b": ctypes.c_ubyte,
                   "f": ctypes.c_float, "d": ctypes.c_double, "z": ctypes.c_ssize_t, "p": ctypes.c_void_p}
_SIGNATURES = {
    "glGetIntegerv": "ep", "glGetFloatv": "ep", "glGetInteger64i_v": "eup", "glIsEnabled": "e",
    "glEnable": "e", "glDisable": "e", "glUseProgram": "u", "glBindVertexArray": "u",
    "glBindFramebuffer": "eu", "glViewport": "iiii", "glScissor": "iiii",
    "glBlendFuncSeparate": "eeee", "glBlendEquationSeparate": "ee", "glDepthFunc": "e",
    "glDepthMask": "b", "glCullFace": "e", "glFrontFace": "e", "glPixelStorei": "ei",
    "glBindBuffer": "eu", "glActiveTexture": "e", "glBindTexture": "eu", "glClearColor": "ffff",
    "glClearDepth": "d", "glPolygonOffset": "ff", "glPointSize": "f", "glColorMaski": "ubbbb",
    "glBindBufferRange": "euuzz", "glBindBufferBase": "euu", "glBindImageTexture": "uuibiee",
}


def _symbol(lib, name: str) -> int:
    try:
        return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0
    except AttributeError:
        return 0


def _proc_address_function(library: str, name: str):
    """lib.name as ``const char* -> void*``, or None when either is missing."""
    try:
        function = getattr(ctypes.CDLL(library), name)
    except (OSError, AttributeError):
        return None
    function.restype, function.argtypes = ctypes.c_void_p, (ctypes.c_char_p,)
    return function


def _linux_resolver():
    """GLVND libOpenGL.so.0 (or libGL.so.1) exports; eglGetProcAddress / glXGetProcAddressARB."""
    for library in ("libOpenGL.so.0", "libGL.so.1"):
        try:
            lib = ctypes.CDLL(library)
            break
        except OSError:
            continue
    else:
        raise RuntimeError("cannot load OpenGL: neither libOpenGL.so.0 nor libGL.so.1 was found")
    getters = [g for g in (_proc_address_function("libEGL.so.1", "eglGetProcAddress"),
                           _proc_address_function("libGL.so.1", "glXGetProcAddressARB")) if g]

    def resolve(name):
        address = _symbol(lib, name)
        for getter in getters:
            address = address or getter(name.encode()) or 0
        return address
    return resolve, f"{library}, eglGetProcAddress/glXGetProcAddressARB"


def _windows_resolver():
    """opengl32.dll exports (GL 1.1) and wglGetProcAddress. Untested."""
    lib = ctypes.WinDLL("opengl32.dll")
    wgl = lib.wglGetProcAddress
    wgl.restype, wgl.argtypes = ctypes.c_void_p, (ctypes.c_char_p,)

    def resolve(name):
        address = wgl(name.encode()) or 0
        return address if address not in (1, 2, 3, ctypes.c_void_p(-1).value) else _symbol(lib, name)
    return resolve, "opengl32.dll, wglGetProcAddress"


def _macos_resolver():
    """The OpenGL framework exports everything. Untested."""
    lib = ctypes.CDLL("/System/Library/Frameworks/OpenGL.framework/OpenGL")
    return functools.partial(_symbol, lib), "OpenGL.framework"


class _GL:
    """The GL functions this module calls, resolved by name on first use and kept as attributes."""

    def __init__(self):
        windows = sys.platform.startswith("win")
        resolver = _windows_resolver if windows else _macos_resolver if sys.platform == "darwin" else _linux_resolver
        try:
            self._resolve, self._source = resolver()
        except (OSError, AttributeError) as exc:
            raise RuntimeError(f"cannot load OpenGL: {exc}") from exc
        self._functype = ctypes.WINFUNCTYPE if windows else ctypes.CFUNCTYPE

    def __getattr__(self, name: str):
        if name not in _SIGNATURES:
            raise AttributeError(name)
        address = self._resolve(name)
        if not address:
            raise RuntimeError(f"OpenGL function {name} not found (looked in {self._source})")
        restype = ctypes.c_ubyte if name == "glIsEnabled" else None
        function = self._functype(restype, *(_ARGUMENT_TYPES[c] for c in _SIGNATURES[name]))(address)
        setattr(self, name, function)
        return function

    # room for 16 values whatever the count: a table row with a wrong count must not overflow
    def ints(self, enum: int, count: int = 1) -> tuple:
        values = (ctypes.c_int * 16)()
        self.glGetIntegerv(enum, values)
        return tuple(values[:count])

    def floats(self, enum: int, count: int = 1) -> tuple:
        values = (ctypes.c_float * 16)()
        self.glGetFloatv(enum, values)
        return tuple(values[:count])

    def indexed(self, enum: int, index: int, count: int = 1) -> tuple:
        values = (ctypes.c_int64 * 16)()
        self.glGetInteger64i_v(enum, index, values)
        return tuple(values[:count])

    def version(self) -> int:
        """Current context's GL version x10 (45 for 4.5)."""
        major, minor = self.ints(GL_MAJOR_VERSION)[0], self.ints(GL_MINOR_VERSION)[0]
        if major == 0:
            raise RuntimeError("no OpenGL context is current on this thread")
        return major * 10 + minor


@functools.cache
def _gl() -> _GL:
    return _GL()


def _texture_units(gl: _GL) -> list:
    """Units 0..15 (fewer if the context has fewer) and the last one, where moderngl binds the
    textures it makes, writes or inspects (detect_framebuffer, so attaching too)."""
    combined = gl.ints(GL_MAX_COMBINED_TEXTURE_IMAGE_UNITS)[0]
    return sorted({*range(min(_TEXTURE_UNITS, combined)), gl.ints(GL_MAX_TEXTURE_IMAGE_UNITS)[0] - 1})


def _arguments(value) -> tuple:
    return value if isinstance(value, tuple) else (value,)


def capture() -> dict:
    """The current context's state, as {key: int, float, bool or tuple}."""
    gl = _gl()
    version = gl.version()
    snapshot = {}
    for table, get in ((_INT_FIELDS, gl.ints), (_FLOAT_FIELDS, gl.floats)):
        for name, enums, count, _function, _leading, need in table:
            if version >= need:
                values = sum((get(enum, count) for enum in enums), ())
                snapshot[name] = values if len(values) > 1 else values[0]
    for name, enum in _CAPS:
        snapshot[name] = bool(gl.glIsEnabled(enum))
    for name, enums, size, count, max_enum, _function, _leading, need in _INDEXED:
        if version >= need:
            for i in range(min(count, gl.ints(max_enum)[0])):
                snapshot[f"{name}[{i}]"] = sum((gl.indexed(enum, i, size) for enum in enums), ())
    for unit in _texture_units(gl):
        gl.glActiveTexture(GL_TEXTURE0 + unit)
        snapshot[f"texture[{unit}]"] = tuple(gl.ints(binding)[0] for _target, binding in _TEXTURE_TARGETS)
    gl.glActiveTexture(snapshot["active_texture"])
    return snapshot


def restore(snapshot: dict) -> None:
    """Set the current context's state back to a :func:`capture` snapshot."""
    gl = _gl()
    for name, _enums, _size, count, _max_enum, function, leading, _need in _INDEXED:
        for i in range(count):
            values = snapshot.get(f"{name}[{i}]")
            if values is None:
                break
            if function == "glBindBufferRange" and values[2] == 0:  # whole buffer (or none)
                gl.glBindBufferBase(*leading, i, values[0])
            else:
                getattr(gl, function)(*leading, i, *values)
    for key, textures in snapshot.items():
        if key.startswith("texture["):
            gl.glActiveTexture(GL_TEXTURE0 + int(key[8:-1]))
            for (target, _binding), texture in zip(_TEXTURE_TARGETS, textures):
                gl.glBindTexture(target, texture)
    for name, enum in _CAPS:
        (gl.glEnable if snapshot[name] else gl.glDisable)(enum)
    for name, _enums, _count, function, leading, _need in _INT_FIELDS + _FLOAT_FIELDS:
        if name in snapshot:
            getattr(gl, function)(*leading, *_arguments(snapshot[name]))


@contextlib.contextmanager
def preserved():
    """Capture on enter, restore on exit (also when the block raises). Yields the snapshot."""
    snapshot = capture()
    try:
        yield snapshot
    finally:
        restore(snapshot)


def differences(a: dict, b: dict) -> list[str]:
    """'key: a-value != b-value' for each key whose values differ (or that only one has)."""
    keys = list(a) + [key for key in b if key not in a]
    return [f"{key}: {a.get(key, '<absent>')!r} != {b.get(key, '<absent>')!r}"
            for key in keys if a.get(key, _ABSENT) != b.get(key, _ABSENT)]


_ABSENT = object()
