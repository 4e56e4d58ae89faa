"""What a hair file format is to the rest of the add-on: one ``Format`` per kind of file,
registered in ``registry.py`` and looked up there by the CLI and the Blender operators alike.

A format module (``hair_format.py``, ``tressfx.py``, ``blend.py``) keeps its byte layout to
itself and offers its ``Format``: how to tell its files from their first bytes, how to read
one into StrandSets (``Read``), and, where it can, how to write one. No bpy here: a format
Blender opens (``.blend``) is registered with ``opened_by_blender`` and read by
``addon/blender``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from ..strands import DEFAULT_STRAND_DIAMETER, StrandSet

HEAD_BYTES = 16   # what ``Format.detect`` is shown of a file (at most: a shorter file gives fewer)
READ_OPTIONS = ("follow", "seed", "allow_outside")


@dataclass(frozen=True)
class ReadOptions:
    """What a reader may be asked beyond the path. A format takes only those it names in
    ``Format.options``; the others are refused before it is called (loading.check_read_options)."""

    follow: int | None = None      # follow hairs per guide (None: the file's own)
    seed: int | None = None        # follow hair seed (None: 0)
    allow_outside: bool = False    # files a project names outside its own folder


@dataclass(frozen=True)
class WriteOptions:
    """What a writer is asked; a format ignores what its files cannot hold."""

    extended: bool = True          # .hair: the vkhr extension's bounding box (off: classic bits 0-4)
    tangents: bool = False         # .hair: vkhr tangents (bit 5)
    info: str = "Hair Preview"     # the file's free text, where it has one
    default_thickness: float = DEFAULT_STRAND_DIAMETER  # the diameter of hair without thickness of its own
    vertices: int | None = None    # .tfx: vertices per strand (None: from the median count)
    smooth: bool = False           # .tfx: resample on the Catmull-Rom spline through the points


@dataclass
class Read:
    """What a reader found: the strands (one set per group the file names) and what
    ``hair_preview info`` prints of the file: ``format`` and ``arrays``, where there are any
    ``notes`` and ``groups``."""

    sets: list[StrandSet]
    info: dict
    grouped: bool = False          # the sets are one asset's groups (joined under the file's name)


@dataclass(frozen=True)
class Format:
    """One kind of file.

    ``detect(head)`` says whether a file's first bytes (up to HEAD_BYTES) are this format's;
    a format without magic bytes (a text format) has ``detect=None`` and is known by its
    extension alone. ``read(path, ReadOptions) -> Read``; ``write(path, StrandSet,
    WriteOptions) -> bytes written``, None where the format is read only. ``up``: the axis the
    format's files are in ("Y" for TressFX), None where the format does not fix it (Z unless
    the user says). ``units_per_metre``: its files' length unit. ``options``: the ReadOptions
    fields it takes."""

    kind: str
    name: str
    extensions: tuple[str, ...]
    detect: Callable[[bytes], bool] | None
    read: Callable[[str, ReadOptions], Read] | None = None
    write: Callable[[str, StrandSet, WriteOptions], int] | None = None
    up: str | None = None
    units_per_metre: float = 1.0
    options: tuple[str, ...] = field(default=())
    opened_by_blender: bool = False

    def __post_init__(self):
        if not self.extensions or any(not e.startswith(".") or e != e.lower() for e in self.extensions):
            raise ValueError(f"format {self.kind!r}: extensions must be lower case and start with '.'")
        if (self.read is None) != self.opened_by_blender:
            raise ValueError(f"format {self.kind!r}: a format has a reader unless Blender opens it")
        if not set(self.options) <= set(READ_OPTIONS):
            unknown = sorted(set(self.options) - set(READ_OPTIONS))
            raise ValueError(f"format {self.kind!r}: unknown read options {unknown}")
        if self.up not in (None, "Y", "Z"):
            raise ValueError(f"format {self.kind!r}: up must be None, 'Y' or 'Z'")

    @property
    def label(self) -> str:
        """How messages name the format: its first extension (".hair")."""
        return self.extensions[0]

    def names(self, path: str) -> bool:
        """``path`` ends in one of the format's extensions (any case)."""
        return path.lower().endswith(self.extensions)
