"""Every hair file format, by kind, and the one rule for what a file is.

The rule (``detect``), the same for the CLI and the Blender operators:

1. A format without magic bytes (a text format: ``.tfxproj``) is known by its extension,
   and its extension is taken at its word: its text may begin with anything.
2. Otherwise the file's first bytes decide, whatever its name: the first registered format
   whose ``detect`` accepts them.
3. Bytes no format claims: the caller that was asked for certain formats (a Blender import
   operator) gets the one of those its name says (else the first), whose reader then says
   what is wrong with the bytes; a caller that asked for none (the CLI) gets "unknown file
   type", naming the formats there are.

An output has no bytes yet: its format is the one its extension names (``for_output``;
refused where that format is only read), else the default (.hair).

Adding a format: its module (a ``Format``; base.py) and its line in ``BUILTIN`` below; for
Blender, its operator (addon/blender/operators.py), which takes its extensions from here.
"""
from __future__ import annotations

from ..files.safe_input import read_file
from ..strands import HairError
from . import blend, hair_format, tfx_export, tressfx
from .base import HEAD_BYTES, Format

BUILTIN = (
    hair_format.FORMAT,
    tfx_export.TFX,
    tressfx.TFXPROJ,
    blend.FORMAT,
)
DEFAULT_OUTPUT = "hair"

_formats: dict[str, Format] = {}


def register(fmt: Format) -> Format:
    """Add a format (refused when its kind or one of its extensions is taken)."""
    if fmt.kind in _formats:
        raise ValueError(f"a format of kind {fmt.kind!r} is registered already")
    for other in _formats.values():
        taken = set(fmt.extensions) & set(other.extensions)
        if taken:
            raise ValueError(f"{sorted(taken)} belong to the {other.kind!r} format already")
    _formats[fmt.kind] = fmt
    return fmt


def unregister(kind: str) -> None:
    _formats.pop(kind, None)


def formats() -> tuple[Format, ...]:
    """Every registered format, in registration order."""
    return tuple(_formats.values())


def get(kind: str) -> Format:
    try:
        return _formats[kind]
    except KeyError:
        raise KeyError(f"no format of kind {kind!r} (registered: {', '.join(_formats)})") from None


def labels(kinds=None, last: str = "or") -> str:
    """".hair, .tfx, .tfxproj or .blend": the formats ``kinds`` (default: all) as messages name them."""
    names = [get(k).label for k in kinds] if kinds is not None else [f.label for f in formats()]
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} {last} {names[-1]}"


def by_extension(path: str, kinds=None) -> Format | None:
    """The format (among ``kinds``, default all) whose extension ``path`` has."""
    candidates = [get(k) for k in kinds] if kinds is not None else formats()
    return next((f for f in candidates if f.names(path)), None)


def detect(path: str, expected=()) -> str:
    """The kind of the file at ``path`` by the rule above. ``expected``: the kinds the caller
    was asked to read (bytes no format claims are then read as one of them). Refuses what is
    not a regular file (safe_input) and, with nothing expected, a file no format claims."""
    head = read_file(path, head=HEAD_BYTES)
    for fmt in formats():
        if fmt.detect is None and fmt.names(path):
            return fmt.kind
    for fmt in formats():
        if fmt.detect is not None and fmt.detect(head):
            return fmt.kind
    if expected:
        named = by_extension(path, expected)
        return named.kind if named else get(expected[0]).kind
    raise HairError(f"unknown file type (not {labels()})", path)


def for_output(path: str, default: str = DEFAULT_OUTPUT) -> Format:
    """The format an output at ``path`` is written in: the one its extension names, else
    ``default``; an extension naming a format that is only read is refused (bytes of another
    format under its name would mislead every reader)."""
    named = by_extension(path)
    if named is not None and named.write is None:
        writable = [f.kind for f in formats() if f.write is not None]
        raise HairError(f"{named.name} files ({named.label}) are read here, not written; outputs are "
                        f"{labels(writable)}", path)
    return named if named is not None else get(default)


def glob(kinds) -> str:
    """A file browser's filter for ``kinds``: "*.tfx;*.tfxproj"."""
    return ";".join(f"*{ext}" for k in kinds for ext in get(k).extensions)


for _fmt in BUILTIN:
    register(_fmt)
