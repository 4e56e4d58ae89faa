"""The order-independent transparency (OIT) techniques: one module each, one interface, one registry.

A technique is a ``Technique`` (below): its name (``Settings.oit_technique``, the CLI's
``--oit-technique``), the frame mode its passes draw under (the report's ``mode``), the GL tiers
it runs on, its passes (PassSpecs whose ``decide`` says what it does when it draws; the frame graph
leaves them out, with the drawing technique's reason, whenever another one draws), the bytes its
storage needs for a view, the frame-report keys its passes write, and its knobs in the quality
report's sweep. The registry (``register``) drives Settings validation, the renderer's mode choice,
the frame graph's pass list and decisions, the CLI choices, the Blender enum items
(blender/properties.py, blender/settings_map.py) and the quality report's sweep.

Adding one: a module beside ``lists.py`` with its ``TECHNIQUE`` and its passes, and one line in
``builtin.py`` (or ``register(...)`` from anywhere before the first frame, as the tests do).
This module imports nothing of the renderer, so everything may import it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional


@dataclass(frozen=True)
class Technique:
    name: str                         # Settings.oit_technique and the CLI choice
    mode: str                         # the frame's mode while it draws (FramePlan.mode, report "mode")
    label: str                        # the UI's name
    description: str                  # one line for the UI and the CLI's help
    drawn_by: str                     # "<who> draw(s) the strands": why another technique's passes are left out
    chosen: Callable                  # (why: str, settings) -> the plan's mode_reason while it draws
    passes: tuple = ()                # PassSpecs, in frame order; their decide: (plan) -> (True, reason)
    blends: bool = True               # False: the opaque strands, drawn whatever the hair (the fallback)
    runs_on: Callable = lambda tier: True        # (Tier) -> bool: the tiers it runs on
    missing: str = ""                 # what a tier it does not run on lacks, for the frame's note
    storage_bytes: Callable = lambda settings, width, height: 0   # GPU bytes it needs for a view
    reports: tuple = ()               # frame-report keys its passes write (frame.stats)
    sweep: Callable = lambda settings, quick: []  # its own quality-report knobs: [(knob, label, changes)]
    blender_id: Optional[str] = None  # its item in the scene's oit_technique enum (stored in .blend
    #                                   files: never rename); None: not offered there
    knobs: tuple = ()                 # Settings fields only it reads (the panel greys them while it is not chosen)
    reference: bool = False           # converges to the sorted image: the quality report's reference draws with it
    extra: dict = field(default_factory=dict)


REGISTRY: dict = {}                   # name -> Technique, in registration (= pass) order
_version = [0]


def register(technique: Technique) -> Technique:
    """Add (or replace, by name) a technique; returns it."""
    if not technique.name or technique.name == "none":
        raise ValueError(f"a technique needs a name other than 'none', got {technique.name!r}")
    clash = [t.name for t in REGISTRY.values() if t.mode == technique.mode and t.name != technique.name]
    if clash or technique.mode == "none":
        raise ValueError(f"technique {technique.name!r}: mode {technique.mode!r} is taken ({', '.join(clash) or 'none'})")
    REGISTRY[technique.name] = technique
    _version[0] += 1
    return technique


def unregister(name: str) -> None:
    if REGISTRY.pop(name, None) is not None:
        _version[0] += 1


def version() -> int:
    """Bumped by every (un)registration (the frame graph caches its pass list on it)."""
    return _version[0]


def names() -> tuple:
    return tuple(REGISTRY)


def get(name: str) -> Technique:
    return REGISTRY[name]


def by_mode(mode: str) -> Optional[Technique]:
    return next((t for t in REGISTRY.values() if t.mode == mode), None)


def fallback() -> Technique:
    """The technique drawn where the asked one cannot run (or nothing needs blending): the first
    registered that does not blend."""
    return next(t for t in REGISTRY.values() if not t.blends)


def reference() -> Technique:
    """The technique the quality report renders its reference with (the first marked so)."""
    return next(t for t in REGISTRY.values() if t.reference)


def knobs() -> tuple:
    """(technique, Settings field) for every technique's own knobs, in registration order."""
    return tuple((t, k) for t in REGISTRY.values() for k in t.knobs)


def blender_items() -> tuple:
    """(identifier, label, description) of every technique the scene's enum offers."""
    return tuple((t.blender_id, t.label, t.description) for t in REGISTRY.values() if t.blender_id)


def from_blender(identifier: str) -> str:
    """The Settings name of a scene enum identifier."""
    return next(t.name for t in REGISTRY.values() if t.blender_id == identifier)


def choices_text() -> str:
    """'lists, shortcut or opaque'."""
    listed = names()
    return listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " or " + listed[-1]
