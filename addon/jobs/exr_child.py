"""EXR writing in a child Python, for when this process is a Blender program.

Debian's Blender links the system OpenEXR, and the OpenEXR wheel loaded into
the same process collides with it: the write fails and Blender segfaults. A
child interpreter of Blender's own Python imports the wheel on its own (from
where this process finds it) and writes the channels handed over through a
temporary .npz. The bpy module and a plain Python write in process;
``HAIR_PREVIEW_EXR_CHILD=1`` forces the child there, ``=0`` keeps any write in
process.
"""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

from ..strands import HairError

FORCE_ENV = "HAIR_PREVIEW_EXR_CHILD"
TIMEOUT_S = 600

# Runs in the child: argv = channels.npz, out.exr, header (name → enum name), sys.path entries.
_CHILD = """
import json, sys
sys.path[:0] = json.loads(sys.argv[4])
import numpy as np, OpenEXR
with np.load(sys.argv[1]) as data:
    channels = {str(name): np.ascontiguousarray(data[f"c{i}"], dtype=np.float32)
                for i, name in enumerate(data["names"])}
header = {key: getattr(OpenEXR, name) for key, name in json.loads(sys.argv[3]).items()}
OpenEXR.File(header, channels).write(sys.argv[2])
"""


# Runs in the child: argv = in.exr, out.npz, sys.path entries. Multi-part pixels split by channel.
_READER = """
import json, sys
sys.path[:0] = json.loads(sys.argv[3])
import numpy as np, OpenEXR
with OpenEXR.File(sys.argv[1]) as exr:
    raw = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
np.savez(sys.argv[2], names=np.array(list(raw)), **{f"c{i}": v for i, v in enumerate(raw.values())})
"""


def in_blender_program() -> bool:
    """True inside a Blender executable; the bpy module leaves ``binary_path`` empty."""
    bpy = sys.modules.get("bpy")
    return bool(bpy is not None and getattr(bpy.app, "binary_path", ""))


def wanted() -> bool:
    forced = os.environ.get(FORCE_ENV, "")
    if forced in ("0", "1"):
        return forced == "1"
    return in_blender_program()


def child_python() -> str:
    """Blender's own Python: ``sys.executable`` unless that is Blender itself,
    else ``pythonX.Y`` of this version on PATH."""
    exe = sys.executable
    if exe and os.path.basename(exe).startswith("python") and os.access(exe, os.X_OK):
        return exe
    found = shutil.which(f"python{sys.version_info.major}.{sys.version_info.minor}")
    if not found:
        raise HairError(f"no python{sys.version_info.major}.{sys.version_info.minor} found to write EXR files")
    return found


def _site_of(module: str) -> str:
    """The sys.path entry this process imports ``module`` from."""
    spec = importlib.util.find_spec(module)
    if spec is None or not spec.origin:
        raise HairError(f"the {module} module is not installed; cannot write EXR files")
    folder = os.path.dirname(spec.origin)
    return os.path.dirname(folder) if spec.submodule_search_locations else folder


def _run_child(script: str, args: list, path: str, verb: str) -> None:
    """Run ``script`` in a child of Blender's Python with OpenEXR's and numpy's folders on
    its path; a failure is one HairError naming ``path``."""
    sites = list(dict.fromkeys(_site_of(m) for m in ("OpenEXR", "numpy")))
    try:
        done = subprocess.run([child_python(), "-I", "-c", script, *args, json.dumps(sites)], capture_output=True,
                              text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise HairError(f"the EXR {verb}r took over {TIMEOUT_S} s", path) from None
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        raise HairError(f"cannot {verb} the EXR ({lines[-1] if lines else f'child exit {done.returncode}'})", path)


def write(path: str, header: dict, channels: dict) -> None:
    """Write ``channels`` (name → C-contiguous float32 (H, W)) to ``path`` from a child
    Python; ``header`` holds OpenEXR enums, sent over by name."""
    names = list(channels)
    with tempfile.TemporaryDirectory(prefix="hair_preview_exr_") as folder:
        npz = os.path.join(folder, "channels.npz")
        np.savez(npz, names=np.array(names), **{f"c{i}": channels[n] for i, n in enumerate(names)})
        _run_child(_CHILD, [npz, path, json.dumps({key: value.name for key, value in header.items()})], path,
                   "write")


def read(path: str) -> dict:
    """An EXR's channels (name -> pixels as the OpenEXR binding gives them) read by a child
    Python, the mirror of ``write``."""
    with tempfile.TemporaryDirectory(prefix="hair_preview_exr_") as folder:
        npz = os.path.join(folder, "channels.npz")
        _run_child(_READER, [path, npz], path, "read")
        with np.load(npz) as data:
            return {str(name): data[f"c{i}"] for i, name in enumerate(data["names"])}
