"""Any hair file as one StrandSet, through the registry: what the CLI verbs and the jobs
below them read a hair file with (a .blend is opened by addon/blender instead)."""
from __future__ import annotations

import os
from dataclasses import dataclass, field

from ..notices import warn
from ..strands import HairError, StrandSet, concatenate
from . import registry
from .base import READ_OPTIONS, Format, ReadOptions

OPTION_FLAGS = {"follow": "--follow", "seed": "--seed", "allow_outside": "--allow-outside"}


@dataclass
class Loaded:
    """A hair file as one StrandSet, with what ``info`` says and every file read."""

    strands: StrandSet
    kind: str
    info: dict
    sources: list = field(default_factory=list)


def units_per_metre(kind: str) -> float:
    """The length unit of ``kind``'s files, in units per metre."""
    return registry.get(kind).units_per_metre


def y_up(kind: str) -> bool:
    """``kind``'s files are Y-up (TressFX) rather than Blender's Z-up."""
    return registry.get(kind).up == "Y"


def check_read_options(fmt: Format, path: str, **given) -> None:
    """Refuse a read option (``follow=…``, ``seed=…``, ``allow_outside=…``; None: not given)
    that ``fmt`` does not take, naming its flag and the formats that do take it."""
    for option in READ_OPTIONS:
        if given.get(option) is not None and option not in fmt.options:
            takers = [f.kind for f in registry.formats() if option in f.options]
            raise HairError(f"applies to a {registry.labels(takers)} input only ({path} is a {fmt.label} file)",
                            OPTION_FLAGS[option])


def load_strands(path: str, follow: int | None = None, seed: int | None = None,
                 allow_outside: bool = False) -> Loaded:
    """Any hair file as one StrandSet (a file of several groups joined under its name); the
    read options a format does not take are refused. Its readers' warnings go to notices."""
    fmt = registry.get(registry.detect(path))
    if fmt.opened_by_blender:
        raise HairError(f"a {fmt.label} file is not a hair file here; use export or render", path)
    check_read_options(fmt, path, follow=follow, seed=seed, allow_outside=allow_outside or None)
    found = fmt.read(path, ReadOptions(follow, seed, allow_outside))
    sets = found.sets
    for s in sets:
        for message in s.meta.get("warnings", ()):
            warn(message, s.meta.get("source", path))
    strands = concatenate(sets, name=os.path.basename(path)) if found.grouped else sets[0]
    return Loaded(strands, fmt.kind, found.info, [path] + [s.meta["source"] for s in sets if "source" in s.meta])
