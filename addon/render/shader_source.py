"""GLSL sources from gpu_shaders/: ``#include "common/x.glsl"`` and defines.

A tiny preprocessor: the first line of every program is the ``#version``
line for the context tier, then the defines, then the file with each include
replaced by the included file (once per program, after its own include guard).
``#line`` directives keep compiler messages pointing at the right file; the
file numbers are listed by :func:`describe_source_numbers`.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Mapping, Optional

SHADER_ROOT = Path(__file__).resolve().parents[2] / "gpu_shaders"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*$')


class ShaderSourceError(RuntimeError):
    """A missing include, an include cycle or a compile error, with the file."""


def _read(rel: str, root: Path) -> str:
    path = (root / rel).resolve()
    if root.resolve() not in path.parents:
        raise ShaderSourceError(f"shader include {rel!r} leaves {root}")
    if not path.is_file():
        raise ShaderSourceError(f"shader file {rel!r} not found under {root}")
    return path.read_text()


def expand(rel: str, root: Path = SHADER_ROOT, _seen: Optional[set] = None,
           _stack: tuple = (), _numbers: Optional[dict] = None) -> str:
    """The text of ``rel`` with its includes expanded (each file at most once)."""
    seen = set() if _seen is None else _seen
    numbers = {} if _numbers is None else _numbers
    if rel in _stack:
        raise ShaderSourceError("shader include cycle: " + " -> ".join(_stack + (rel,)))
    seen.add(rel)
    number = numbers.setdefault(rel, len(numbers) + 1)
    out = [f"#line 1 {number}"]
    for lineno, line in enumerate(_read(rel, root).splitlines(), start=1):
        m = _INCLUDE.match(line)
        if m is None:
            out.append(line)
            continue
        inc = m.group(1)
        if inc in _stack + (rel,):
            raise ShaderSourceError("shader include cycle: " + " -> ".join(_stack + (rel, inc)))
        if inc not in seen:
            out.append(expand(inc, root, seen, _stack + (rel,), numbers))
        out.append(f"#line {lineno + 1} {number}")
    return "\n".join(out)


def build(rel: str, version: int, defines: Optional[Mapping[str, object]] = None,
          root: Path = SHADER_ROOT) -> str:
    """Full program stage source: ``#version``, defines, expanded file."""
    head = [f"#version {int(version)} core"]
    for key, value in (defines or {}).items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ShaderSourceError(f"bad define name {key!r}")
        head.append(f"#define {key} {value}")
    return "\n".join(head) + "\n" + expand(rel, root)


def describe_source_numbers(rel: str, root: Path = SHADER_ROOT) -> dict:
    """{file number used in #line: file name} for one stage, for error messages."""
    numbers: dict = {}
    expand(rel, root, _numbers=numbers)
    return {n: name for name, n in numbers.items()}
