"""Uniform helpers every program user (render passes, the sim kernels) shares."""
from __future__ import annotations

import numpy as np


def mat4_bytes(m) -> bytes:
    """numpy row-major (column-vector convention) -> GLSL column-major mat4 bytes."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float64).reshape(4, 4).T, dtype=np.float32).tobytes()


class UniformError(KeyError):
    """A uniform name the program's sources do not declare (a misspelt or stale name)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def declared_uniforms(program) -> frozenset:
    """The uniforms ``program``'s sources declare (ProgramCache records them on ``extra``; a
    program made elsewhere declares what it has)."""
    info = getattr(program, "extra", None)
    return getattr(info, "declared_uniforms", frozenset())


def set_uniforms(program, values: dict) -> None:
    """Set each uniform of ``values`` {name: value (bytes: written as they are)}. A name the
    program's sources declare but the compiler dropped (unused in this variant) is skipped; any
    other name the program lacks raises UniformError, so a misspelt or stale name cannot pass
    unseen: a caller sets only what the program variant it holds declares."""
    declared = None
    for name, value in values.items():
        if name not in program:
            if declared is None:
                declared = declared_uniforms(program)
            if name in declared:
                continue
            files = getattr(getattr(program, "extra", None), "files", "this program")
            raise UniformError(f"uniform {name!r}: {files} declares no such uniform "
                               f"(it declares {sorted(declared) or 'none known'})")
        member = program[name]
        if isinstance(value, (bytes, bytearray)):
            member.write(value)
        else:
            member.value = value


def set_uniform_block(program, name: str, binding: int) -> bool:
    """Point ``program``'s uniform block ``name`` at ``binding``; False (nothing to do) when the
    compiler dropped the block; UniformError when the program's sources declare no such block."""
    if name in program:
        program[name].binding = binding
        return True
    if name in declared_uniforms(program):
        return False
    files = getattr(getattr(program, "extra", None), "files", "this program")
    raise UniformError(f"uniform block {name!r}: {files} declares no such block")


class UniformBlock:
    """One uniform block's buffer on one binding point: ``write`` packs the values by the
    block's BlockLayout (every member, no other name) and uploads them when they changed;
    ``bind(program)`` binds the buffer and points the program's block at it."""

    def __init__(self, ctx, name: str, layout, binding: int):
        self.name, self.layout, self.binding = name, layout, int(binding)
        self.buffer = ctx.buffer(reserve=layout.size)
        self._bytes = None

    def write(self, values: dict) -> None:
        data = self.layout.pack(values)
        if data != self._bytes:
            self.buffer.write(data)
            self._bytes = data

    def bind(self, program) -> None:
        if set_uniform_block(program, self.name, self.binding):
            self.buffer.bind_to_uniform_block(self.binding)

    def release(self) -> None:
        self.buffer.release()
        self._bytes = None
