"""EXR through a child Python (the path a Blender program takes), forced in the bpy module."""
import os
import sys
from types import SimpleNamespace

import bpy
import numpy as np
import OpenEXR
import pytest

from hair_preview.addon.jobs import exr_child
from hair_preview.addon.jobs.frame_files import read_exr, write_exr
from hair_preview.addon.strands import HairError


def _frame(height=24, width=40, seed=3):
    rng = np.random.default_rng(seed)
    color = rng.uniform(0, 1, (height, width, 4)).astype(np.float32)
    return SimpleNamespace(color=color, depth=rng.uniform(1, 1e10, (height, width)).astype(np.float32),
                           coverage=color[..., 3], aovs={"shadow": rng.uniform(0, 1, (height, width)),
                                                        "fragments": rng.integers(0, 9, (height, width))})


def test_the_bpy_module_writes_in_process_unless_forced(monkeypatch):
    monkeypatch.delenv(exr_child.FORCE_ENV, raising=False)
    assert bpy.app.binary_path == "" and not exr_child.in_blender_program()
    assert not exr_child.wanted()
    monkeypatch.setenv(exr_child.FORCE_ENV, "1")
    assert exr_child.wanted()


def test_forced_child_writes_every_channel_exactly(monkeypatch, tmp_path):
    frame = _frame()
    path = tmp_path / "child.exr"

    def in_process(*_):
        raise AssertionError("wrote in process")
    with monkeypatch.context() as m:
        m.setenv(exr_child.FORCE_ENV, "1")
        m.setattr(OpenEXR, "File", in_process)
        write_exr(str(path), frame)
    channels = read_exr(str(path))
    assert set(channels) == {"R", "G", "B", "A", "Z", "coverage", "shadow", "fragments"}
    for i, name in enumerate("RGBA"):
        np.testing.assert_array_equal(channels[name], frame.color[..., i])
    np.testing.assert_array_equal(channels["Z"], frame.depth)
    np.testing.assert_array_equal(channels["fragments"], frame.aovs["fragments"].astype(np.float32))
    assert all(image.dtype == np.float32 and image.shape == (24, 40) for image in channels.values())
    assert os.listdir(tmp_path) == ["child.exr"]


def test_a_failing_child_is_one_error_line(tmp_path):
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with pytest.raises(HairError) as err:
        exr_child.write(str(tmp_path / "no" / "dir" / "x.exr"), header, {"R": np.zeros((2, 2), np.float32)})
    assert err.value.path.endswith("x.exr") and err.value.message.startswith("cannot write the EXR (")
    assert "\n" not in str(err.value)


def test_child_python_is_found_when_the_executable_is_blender(monkeypatch):
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    monkeypatch.setenv("PATH", os.path.dirname(sys.executable))
    monkeypatch.setattr(sys, "executable", "/usr/bin/blender")
    found = exr_child.child_python()
    assert os.path.basename(found) == version and os.access(found, os.X_OK)
