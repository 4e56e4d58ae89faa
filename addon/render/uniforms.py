"""Uniform helpers every pass (raster and volume) uses."""
from __future__ import annotations

import numpy as np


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
