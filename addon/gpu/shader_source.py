"""GLSL sources from gpu_shaders/: ``#include "common/x.glsl"`` and defines.

A tiny preprocessor: the first line of every program is the ``#version``
line for the context tier, then the defines (every one the file uses: the shaders have no
fallback values), then the file with each include
replaced by the included file (once per program, after its own include guard).
``#line`` directives keep compiler messages pointing at the right file; the
file numbers are listed by :func:`describe_source_numbers`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional

from .shader_interface import ShaderInterfaceError, check_define_name, glsl_literal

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


@dataclass(frozen=True)
class Stage:
    """One program stage as built: the source the compiler gets and the names of the uniforms
    (and uniform blocks) its active code declares (uniforms.set_uniforms accepts those)."""
    source: str
    uniforms: frozenset


def build(rel: str, version: int, defines: Optional[Mapping[str, object]] = None,
          root: Path = SHADER_ROOT, check: bool = True) -> str:
    """Full program stage source: ``#version``, defines, expanded file. ``check``: raise
    ShaderSourceError naming every HP_* define the stage uses but is built without
    (check_defines)."""
    return build_stage(rel, version, defines, root, check).source


def build_stage(rel: str, version: int, defines: Optional[Mapping[str, object]] = None,
                root: Path = SHADER_ROOT, check: bool = True) -> Stage:
    """:func:`build`, with the uniforms the stage declares."""
    head = [f"#version {int(version)} core"]
    values = {}
    for key, value in (defines or {}).items():
        try:
            values[check_define_name(key)] = glsl_literal(value)
        except ShaderInterfaceError as exc:
            raise ShaderSourceError(f"{rel}: {exc}") from exc
        head.append(f"#define {key} {values[key]}")
    numbers: dict = {}
    body = expand(rel, root, _numbers=numbers)
    active = check_defines(body, values, f"{rel} (GLSL {int(version)})", {n: name for name, n in numbers.items()},
                           strict=check)
    return Stage("\n".join(head) + "\n" + body, declared_uniforms(active))


_UNIFORM = re.compile(r"\buniform\s+(?:(?:lowp|mediump|highp|coherent|volatile|restrict|readonly|writeonly)\s+)*"
                      r"(\w+)\s*(\{|\w+)")


def declared_uniforms(code: str) -> frozenset:
    """The uniform names (a block: its block name) declared in ``code`` (comment-free GLSL)."""
    return frozenset(block if name == "{" else name for block, name in _UNIFORM.findall(code))


# -- the defines a stage uses ----------------------------------------------------------------
# The project's defines are HP_* names. A GLSL compiler reports a missing one unclearly or not
# at all: Mesa says "compile-time constant expressions require GLSL 4.40" for a local size and
# takes an undefined name in #if as 0. So the host walks the stage's preprocessor branches with
# the defines it builds with, and every HP_* name the active code (or an #if) uses must be one
# of them, a #define of the source or a GLSL constant it declares.
_DIRECTIVE = re.compile(r"^\s*#\s*(\w+)\s*(.*?)\s*$")
_HP_NAME = re.compile(r"\bHP_[A-Z0-9_]+\b")
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
_DEFINED = re.compile(r"\bdefined\s*(?:\(\s*(\w+)\s*\)|(\w+))")
_CONST = re.compile(r"\bconst\s+\w+(?:\s*\[\s*\w*\s*\])?\s+(HP_[A-Z0-9_]+)\b")
_INT = re.compile(r"\b(0[xX][0-9A-Fa-f]+|\d+)[uU]?\b")


def _condition(expr: str, macros: dict, use) -> bool:
    """A #if / #elif expression with the known macros (``use(name)`` for each HP_* name read)."""
    expr = _DEFINED.sub(lambda m: "1" if (m.group(1) or m.group(2)) in macros else "0", expr)
    for _ in range(8):                                      # macros whose values are macros
        names = set(_HP_NAME.findall(expr))
        if not names:
            break
        for name in names:
            use(name)
        expr = _HP_NAME.sub(lambda m: f"({macros.get(m.group(0), '0')})", expr)
    text = _INT.sub(lambda m: str(int(m.group(1), 0)), expr)
    text = text.replace("&&", " and ").replace("||", " or ").replace("/", "//")
    text = re.sub(r"!(?!=)", " not ", text)
    if re.search(r"[A-Za-z_]\w*", re.sub(r"\b(and|or|not)\b", "", text)):
        raise ShaderSourceError(f"#if {expr!r}: only HP_* names, defined() and integers are understood")
    try:
        return bool(eval(text, {"__builtins__": {}}, {}))  # noqa: S307 - digits and operators only
    except Exception as exc:  # noqa: BLE001
        raise ShaderSourceError(f"#if {expr!r} does not evaluate: {exc}") from exc


_CONDITIONALS = ("ifdef", "ifndef", "if", "elif", "else", "endif")


def _branch(word: str, rest: str, stack: list, active: bool, macros: dict, use, what: str) -> bool:
    """One conditional directive over ``stack`` (entries: parent active, this branch active, a
    branch taken); returns whether the code after it is active."""
    if word in ("ifdef", "ifndef"):
        taken = (rest.split()[0] in macros) == (word == "ifdef")
        stack.append((active, active and taken, taken))
        return active and taken
    if word == "if":
        taken = _condition(rest, macros, use) if active else False
        stack.append((active, active and taken, taken))
        return active and taken
    if not stack:
        raise ShaderSourceError(f"{what}: #{word} without #if")
    if word == "endif":
        return stack.pop()[0]
    parent, _, done = stack[-1]                 # elif, else
    taken = not done and (word == "else" or (parent and _condition(rest, macros, use)))
    stack[-1] = (parent, parent and taken, done or taken)
    return parent and taken


def check_defines(source: str, defines: Mapping[str, str], what: str = "shader",
                  files: Optional[Mapping[int, str]] = None, strict: bool = True) -> str:
    """Raise ShaderSourceError naming each HP_* name that ``source`` (an expanded stage, #line
    directives included) uses in its active code or an #if without a definition: neither in
    ``defines`` (name -> GLSL text) nor #defined by the source before. A source macro's use
    also needs the names its value uses. Returns the active code (no directives, no comments);
    ``strict=False`` returns it without raising."""
    macros = dict(defines)
    code: list = []
    missing: dict = {}
    stack: list = []                     # (parent active, this branch active, a branch taken)
    active = True
    file_number, line = 0, 0

    def use(name: str, seen: frozenset = frozenset()) -> None:
        if name not in macros:
            where = (files or {}).get(file_number, f"file {file_number}")
            missing.setdefault(name, f"{where}:{line}")
        elif name not in seen:
            for inner in _HP_NAME.findall(macros[name]):
                use(inner, seen | {name})

    for raw in _COMMENTS.sub(lambda m: "\n" * m.group(0).count("\n"), source).splitlines():
        line += 1
        m = _DIRECTIVE.match(raw)
        if m is None:
            if active:
                code.append(raw)
                for name in _CONST.findall(raw):        # a GLSL constant named like a define
                    macros.setdefault(name, "")
                for name in _HP_NAME.findall(raw):
                    use(name)
            continue
        word, rest = m.groups()
        if word == "line":
            parts = rest.split()
            line, file_number = int(parts[0]) - 1, int(parts[1]) if len(parts) > 1 else file_number
        elif word in _CONDITIONALS:
            active = _branch(word, rest, stack, active, macros, use, what)
        elif word == "define" and active:
            name, value = re.match(r"(\w+)\s*(.*)", rest).groups()
            macros[name] = value
        elif word == "undef" and active:
            macros.pop(rest.split()[0], None)
    if missing and strict:
        listed = ", ".join(f"{name} (used at {where})" for name, where in sorted(missing.items()))
        raise ShaderSourceError(f"{what} is built without the define(s) {listed}: the shaders have no "
                                f"fallback values; the Python side of its interface must pass them")
    return "\n".join(code)


def describe_source_numbers(rel: str, root: Path = SHADER_ROOT) -> dict:
    """{file number used in #line: file name} for one stage, for error messages."""
    numbers: dict = {}
    expand(rel, root, _numbers=numbers)
    return {n: name for name, n in numbers.items()}
