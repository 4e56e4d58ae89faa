"""The machinery that keeps Python and GLSL on one set of numbers, whatever the shaders are for.

Each side of a shader interface writes its constants once, in Python (addon/render/
shader_interface.py for the renderer's programs, addon/sim/gpu.py for the solver's kernels), and
they reach GLSL as ``#define`` lines that shader_source.build puts before the file. A shader has
no fallback value for a define: one the program is built without is a compile error naming it.

A block whose byte layout both sides read (a storage buffer's header, a uniform block) is
described once as a :class:`BlockLayout`: its GLSL members come from the description (a
define holding the member list), and Python packs and measures it from the same description.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Iterable, Mapping

import numpy as np

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class ShaderInterfaceError(ValueError):
    """A define or block description Python cannot hand to GLSL as it is."""


def glsl_literal(value) -> str:
    """A Python value as GLSL source: a bool as 1 or 0, an int as a decimal (a uint literal in
    hex past 2^31 - 1), a float with its point (repr: exact), a string as it is (an
    expression or a member list; one line)."""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        value = int(value)
        if -(1 << 31) <= value < (1 << 31):
            return str(value)
        if 0 <= value < (1 << 32):
            return f"0x{value:X}u"
        raise ShaderInterfaceError(f"{value} fits neither a GLSL int nor a uint")
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if not math.isfinite(value):
            raise ShaderInterfaceError(f"{value} has no GLSL literal")
        text = repr(value)
        return text if any(c in text for c in ".e") else text + ".0"
    if isinstance(value, str):
        if "\n" in value or "\r" in value:
            raise ShaderInterfaceError(f"define value {value!r} spans lines")
        return value
    raise ShaderInterfaceError(f"no GLSL literal for {type(value).__name__} {value!r}")


def check_define_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ShaderInterfaceError(f"bad define name {name!r}")
    return name


def prefixed(prefix: str, table: Mapping[str, object]) -> dict:
    """``{prefix + NAME: value}``: a table of named numbers as defines (``HP_SSBO_`` + ...)."""
    return {check_define_name(f"{prefix}{name}"): value for name, value in table.items()}


# -- block layouts ---------------------------------------------------------------------------
# glsl type: (numpy scalar, components, base alignment in bytes); std140 and std430 agree on
# these; they differ on arrays of scalars and two-component vectors (std140 rounds the stride
# up to 16 bytes).
_TYPES = {
    "float": (np.float32, 1, 4), "int": (np.int32, 1, 4), "uint": (np.uint32, 1, 4),
    "vec2": (np.float32, 2, 8), "ivec2": (np.int32, 2, 8), "uvec2": (np.uint32, 2, 8),
    "vec3": (np.float32, 3, 16), "ivec3": (np.int32, 3, 16), "uvec3": (np.uint32, 3, 16),
    "vec4": (np.float32, 4, 16), "ivec4": (np.int32, 4, 16), "uvec4": (np.uint32, 4, 16),
    "mat4": (np.float32, 16, 16),
}
RULES = ("std140", "std430")


def _round_up(n: int, to: int) -> int:
    return -(-n // to) * to


@dataclass(frozen=True)
class Member:
    """One member of a block: its GLSL name and type, and its array length (0: not an array)."""
    name: str
    glsl_type: str
    length: int = 0

    def __post_init__(self):
        check_define_name(self.name)
        if self.glsl_type not in _TYPES:
            raise ShaderInterfaceError(f"block member {self.name}: type {self.glsl_type!r} is not one of "
                                       f"{sorted(_TYPES)}")
        if not isinstance(self.length, int) or self.length < 0:
            raise ShaderInterfaceError(f"block member {self.name}: array length {self.length!r}")


class BlockLayout:
    """Byte offsets of a block's members under std140 (uniform blocks) or std430 (storage
    blocks), its GLSL member list, and packing of values into its bytes."""

    def __init__(self, members: Iterable[Member], rule: str = "std140"):
        if rule not in RULES:
            raise ShaderInterfaceError(f"block layout rule {rule!r}: use one of {RULES}")
        self.members = tuple(members)
        self.rule = rule
        names = [m.name for m in self.members]
        if len(set(names)) != len(names):
            raise ShaderInterfaceError(f"block members named twice: {sorted(n for n in names if names.count(n) > 1)}")
        self.offsets: dict = {}
        self.strides: dict = {}
        offset = 0
        for m in self.members:
            _, components, align = _TYPES[m.glsl_type]
            size = 4 * components
            if m.length:
                stride = _round_up(size, max(align, 16) if rule == "std140" else align)
                align = max(align, 16) if rule == "std140" else align
                extent = stride * m.length
            else:
                stride, extent = 0, size
            offset = _round_up(offset, align)
            self.offsets[m.name], self.strides[m.name] = offset, stride
            offset += extent
        self.size = _round_up(offset, 16)

    def glsl_members(self) -> str:
        """``type name[length]; ...`` on one line (the body of a block declaration)."""
        return " ".join(f"{m.glsl_type} {m.name}" + (f"[{m.length}]" if m.length else "") + ";"
                        for m in self.members)

    def pack(self, values: Mapping[str, object]) -> bytes:
        """The block's bytes from ``values`` {member: value}: every member once, no other name
        (each raises, naming it). A value is bytes of the member's size (a column-major mat4
        from uniforms.mat4_bytes, say) or numbers that reshape to it."""
        unknown = sorted(set(values) - set(self.offsets))
        missing = [m.name for m in self.members if m.name not in values]
        if unknown or missing:
            raise ShaderInterfaceError(f"block values: unknown {unknown}, missing {missing}")
        out = bytearray(self.size)
        for m in self.members:
            dtype, components, _ = _TYPES[m.glsl_type]
            count = max(m.length, 1)
            value = values[m.name]
            if isinstance(value, (bytes, bytearray, memoryview)):
                data = np.frombuffer(bytes(value), dtype)
            else:
                data = np.asarray(value, dtype)
            if data.size != components * count:
                raise ShaderInterfaceError(f"block member {m.name} ({m.glsl_type}"
                                           f"{f'[{m.length}]' if m.length else ''}) takes {components * count} "
                                           f"numbers, got {data.size}")
            rows = data.reshape(count, components)
            base, stride = self.offsets[m.name], self.strides[m.name]
            for i, row in enumerate(rows):
                start = base + i * stride
                out[start:start + 4 * components] = row.astype(dtype).tobytes()
        return bytes(out)
