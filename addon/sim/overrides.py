"""``simulate --param NAME=VALUE``: any SimParams field set from the command line, over the
profile, the .tfxsim / .tfxproj values and the --substeps / --iterations flags of every group.

Generic over ``dataclasses.fields(SimParams)``, so a field the solver gains is settable with no
change here: its default's type says how the text reads (a float; an int, a whole number; a
bool, true/false, 1/0 or on/off; a tuple, that many comma-separated numbers). A value is
refused, never clamped, as the CLI refuses --substeps and --iterations out of range: outside
params.FILE_RANGES, or one SimParams.clamped would change or refuse. ``units_per_metre`` is
the scene's and is refused."""
from __future__ import annotations

import math
from dataclasses import fields, replace

from ..strands import HairError
from .params import FILE_RANGES, SimError, SimParams

FLAG = "--param"
FROM_SCENE = ("units_per_metre",)
# What a value no range of params.py covers may be. An int there is a count or a seed, which the
# hashes take as a uint32 after scaling by a few (the wind seed is hashed as seed * 3 + axis, and
# numpy warns on a negative value or one past 2^32), so 0..2^30; a float (or tuple component) is
# multiplied by units_per_metre, the step and itself in float32 (3.4e38): within +-1e9 no product
# overflows and numpy never warns.
MAX_WHOLE = 1 << 30
MAX_NUMBER = 1e9
TRUE, FALSE = ("true", "1", "on"), ("false", "0", "off")
CLAMP_STEP = 1.0 / 24.0        # SimParams.clamped's time step: no range it checks depends on it


def settable() -> dict:
    """Every field --param may set, name -> default (which gives the value's type)."""
    return {f.name: f.default for f in fields(SimParams) if f.name not in FROM_SCENE}


def parse(texts) -> dict:
    """``NAME=VALUE`` texts (the repeated flag, in order; a name given twice keeps the last) as
    {name: value}; HairError naming ``--param`` and the text otherwise."""
    out = {}
    for text in texts or ():
        where = f"{FLAG} {text if text.isprintable() else ascii(text)}"
        try:
            name, value = parse_one(text)
        except SimError as exc:
            raise HairError(str(exc), where) from None
        out[name] = value
    return out


def parse_one(text: str) -> tuple:
    """(name, value) of one ``NAME=VALUE``, checked; SimError saying what is wrong."""
    name, equals, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not equals or not name:
        raise SimError("expected NAME=VALUE, a simulation setting and its value")
    if name in FROM_SCENE:
        raise SimError(f"'{name}' comes from the scene's units and cannot be set")
    defaults = settable()
    if name not in defaults:
        raise SimError(f"unknown simulation setting '{name}' (choose from {', '.join(defaults)})")
    parsed = typed(value, defaults[name])
    check_range(name, parsed)
    return name, parsed


def typed(text: str, default):
    """``text`` read as ``default``'s type, finite and within the generic bounds above."""
    if isinstance(default, bool):
        word = text.lower()
        if word not in TRUE + FALSE:
            raise SimError(f"needs true/false, 1/0 or on/off, got {text!r}")
        return word in TRUE
    if isinstance(default, int):
        number = number_of(text, f"a whole number in 0..{MAX_WHOLE}", MAX_WHOLE)
        if number != math.floor(number) or number < 0:
            raise SimError(f"needs a whole number in 0..{MAX_WHOLE}, got {text!r}")
        return int(number)
    if isinstance(default, float):
        return number_of(text, "a number")
    if isinstance(default, tuple):
        parts = text.split(",")
        if len(parts) != len(default):
            raise SimError(f"needs {len(default)} comma-separated numbers, got {len(parts)}")
        return tuple(number_of(p, f"{len(default)} comma-separated numbers") for p in parts)
    raise SimError(f"is a {type(default).__name__} setting, which --param cannot read")


def number_of(text: str, what: str, bound: float = MAX_NUMBER) -> float:
    """A finite float within +-``bound``; SimError saying the value needs ``what``."""
    try:
        number = float(text)
    except ValueError:
        raise SimError(f"needs {what}, got {text.strip()!r}") from None
    if not math.isfinite(number) or abs(number) > bound:
        raise SimError(f"needs {what}, finite and within +-{bound:g}, got {text.strip()!r}")
    return number


def check_range(name: str, value) -> None:
    """Refuse what the project files refuse (FILE_RANGES) and what the solver would clamp or
    refuse (SimParams.clamped on the defaults with this one value: each range it checks is one
    field's own)."""
    if name in FILE_RANGES:
        lo, hi = FILE_RANGES[name]
        if not lo <= value <= hi:
            raise SimError(f"{value:g} is outside {lo:g}..{hi:g}")
    one_substep = {"max_substep": CLAMP_STEP} if name != "max_substep" else {}     # no substeps raised
    fixed, notes = replace(SimParams(), **one_substep, **{name: value}).clamped(CLAMP_STEP)
    if getattr(fixed, name) != value:
        raise SimError(f"outside the solver's range ({'; '.join(notes)})")


def as_report(values: dict) -> dict:
    """The overrides as REPORT.json lists them (tuples as lists)."""
    return {name: list(v) if isinstance(v, tuple) else v for name, v in values.items()}
