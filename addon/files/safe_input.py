"""What a reader may open, how much it may believe, and which values it may pass on.

Only regular files are read: a FIFO blocks the ``open`` itself, a device such as
/dev/zero never ends and a folder is no hair file, so each is refused after an
``os.stat``, before anything is opened. A count read from a header or a project
file is checked against the file's size and against a ceiling of points
(``HAIR_PREVIEW_MAX_POINTS``, default 200 million: 2.4 GB of float32 positions)
before anything is allocated, so a 128-byte file cannot ask for 32 GiB.

Values: a negative thickness (a diameter) is refused; transparency outside [0, 1]
and negative colour are clamped, with a warning in ``strands.meta["warnings"]``
that the CLI prints on stderr.
"""
from __future__ import annotations

import json
import math
import os
import stat

import numpy as np

from ..strands import HairError, StrandSet

MAX_POINTS_ENV = "HAIR_PREVIEW_MAX_POINTS"
DEFAULT_MAX_POINTS = 200_000_000
MAX_BYTES_PER_POINT = 64        # above every format's per-point record (.hair with all arrays: 52)
MAX_TEXT_BYTES = 16 << 20       # a .tfxproj or .tfxsim is a few lines

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def kind_of(mode: int) -> str:
    """'a folder', 'a FIFO', … for a non-regular file's st_mode."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def max_points() -> int:
    raw = os.environ.get(MAX_POINTS_ENV, "").replace("_", "").strip()
    if not raw:
        return DEFAULT_MAX_POINTS
    if not raw.isdigit() or int(raw) < 1:
        raise HairError(f"must be a whole number of points (1 or more), not {raw!r}", MAX_POINTS_ENV)
    return int(raw)


def check_point_count(count: int, path: str, what: str = "the hair") -> None:
    """Refuse hair of more points than the ceiling, before it is built."""
    limit = max_points()
    if count > limit:
        raise HairError(f"{what} would hold {count:,} points, more than the limit of {limit:,} "
                        f"(set {MAX_POINTS_ENV} to raise it)", path)


def regular_file(path: str) -> int:
    """The size of ``path`` once it is known to be a regular file (stat only, no open)."""
    if not path:
        raise HairError("the input path is empty", "''")
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise HairError("no such file", path) from None
    except NotADirectoryError:
        raise HairError("no such file (a folder in the path is a file)", path) from None
    except OSError as exc:
        raise HairError(f"cannot read ({exc.strerror})", path) from None
    if not stat.S_ISREG(info.st_mode):
        raise HairError(f"is {kind_of(info.st_mode)}, not a regular file", path)
    return info.st_size


def read_file(path: str, max_bytes: int | None = None, head: int | None = None) -> bytes:
    """The bytes of a regular file (only the first ``head`` if given). Bigger than
    ``max_bytes`` (default: what a file of the point ceiling can need) is refused."""
    size = regular_file(path)
    limit = 4096 + max_points() * MAX_BYTES_PER_POINT if max_bytes is None else max_bytes
    if head is None and size > limit:
        hint = "" if max_bytes is not None else f" (set {MAX_POINTS_ENV} to raise the limit)"
        raise HairError(f"the file is {size:,} bytes, more than the {limit:,} such a file can need{hint}", path)
    try:
        # O_NONBLOCK: should the path have become a FIFO since the stat, open() still returns.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except OSError as exc:
        raise HairError(f"cannot read ({exc.strerror})", path) from None
    with os.fdopen(fd, "rb") as handle:
        mode = os.fstat(handle.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise HairError(f"is {kind_of(mode)}, not a regular file", path)
        try:
            return handle.read() if head is None else handle.read(head)
        except OSError as exc:
            raise HairError(f"cannot read ({exc.strerror})", path) from None


def checked_values(strands: StrandSet, path: str) -> StrandSet:
    """Refuse a negative thickness; clamp transparency to [0, 1] and colour to [0, inf)
    and say so in ``strands.meta['warnings']``. Returns ``strands`` (changed in place)."""
    warnings = strands.meta.setdefault("warnings", [])
    if strands.thickness is not None and len(strands.thickness) and strands.thickness.min() < 0.0:
        bad = np.flatnonzero(strands.thickness < 0.0)
        point = int(bad[0])
        strand = int(np.searchsorted(strands.offsets, point, side="right") - 1)
        raise HairError(f"thickness of point {point} (strand {strand}) is {float(strands.thickness[point]):g}: "
                        f"a diameter cannot be negative ({len(bad)} such point(s))", path)
    t = strands.transparency
    if t is not None and len(t) and (t.min() < 0.0 or t.max() > 1.0):
        count = int(np.count_nonzero((t < 0.0) | (t > 1.0)))
        warnings.append(f"{count} point(s) have transparency outside [0, 1] ({float(t.min()):g} to "
                        f"{float(t.max()):g}); clamped to [0, 1]")
        strands.transparency = np.clip(t, 0.0, 1.0)
    c = strands.color
    if c is not None and len(c) and c.min() < 0.0:
        count = int(np.count_nonzero((c < 0.0).any(axis=1)))
        warnings.append(f"{count} point(s) have a negative colour component (down to {float(c.min()):g}); "
                        f"clamped to 0")
        strands.color = np.maximum(c, 0.0)
    return strands


MAX_JSON_BYTES = 16 << 20       # a result, baseline or calibration file: a few thousand shots
MAX_JSON_DIGITS = 18            # an integer of more is no count, index or frame any file of ours holds


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_JSON_DIGITS:
        raise ValueError(f"an integer of {len(text.lstrip('-'))} digits")
    return int(text)


def read_json(path: str, what: str = "a JSON file", max_bytes: int = MAX_JSON_BYTES):
    """The parsed JSON of a regular file no bigger than ``max_bytes``: NaN, Infinity and
    integers of more than MAX_JSON_DIGITS digits are refused, as is text that is not UTF-8.
    Every refusal is a HairError naming ``path`` and saying it expected ``what``."""
    data = read_file(path, max_bytes=max_bytes)
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_refuse_constant, parse_int=_bounded_int)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise HairError(f"not {what} ({exc})", path) from None


def json_value(record, key, kinds, where: str, lo=None, hi=None, required: bool = True):
    """``record[key]`` when it is one of ``kinds`` (bool is never a number here) within [lo, hi]
    and finite; else a HairError naming ``where`` and the field. Absent and not required: None."""
    if not isinstance(record, dict):
        raise HairError(f"expected an object holding {key!r}, found {type(record).__name__}", where)
    if key not in record or record[key] is None:
        if required:
            raise HairError(f"field {key!r} is missing", where)
        return None
    value = record[key]
    numeric = any(k in (int, float) for k in kinds)
    if isinstance(value, bool) and bool not in kinds or not isinstance(value, kinds):
        names = " or ".join(k.__name__ for k in kinds)
        raise HairError(f"field {key!r} must be {names}, not {type(value).__name__} {value!r:.40}", where)
    if numeric and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value) or (lo is not None and value < lo) or (hi is not None and value > hi):
            raise HairError(f"field {key!r} is {value!r}, outside {lo if lo is not None else '-inf'}.."
                            f"{hi if hi is not None else 'inf'}", where)
    return value
