"""Atomic file writes: a temporary file in the target's folder, renamed over
the target only once fully written, so a failure never leaves a partial file
and never touches an existing one. (No fsync: the guarantee is against
failed writes and killed processes, as with Blender's own file saving.)"""
from __future__ import annotations

import contextlib
import os
import tempfile

from ..addon.strands import HairError


@contextlib.contextmanager
def atomic_open(path: str):
    """Yield a binary file object; on success it replaces ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise HairError("output folder does not exist", path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".~" + os.path.basename(path), dir=folder)
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", path) from exc
    try:
        with os.fdopen(fd, "wb") as handle:
            yield handle
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
