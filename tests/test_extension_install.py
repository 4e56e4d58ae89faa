"""The extension zips, built by Blender's own tool as `make extension` builds them, and one
installed the way Blender installs it.

The install runs in a child process with BLENDER_USER_RESOURCES pointing at an empty folder,
so this session's add-ons and preferences stay as they are. There moderngl, glcontext and
OpenEXR may come only from the extension's own site-packages (as in a Blender that lacks
them; the venv has its own copies), and the export and the render go through the installed
copy's CLI command, never the source tree.
"""
import hashlib
import json
import os
import platform
import subprocess
import sys
import tomllib
import zipfile

import bpy
import numpy as np
import pytest

from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.formats import hair_format
from helpers import BUNDLED_WHEELS, MAX_ZIP_BYTES, REPO

CHILD = r'''
import importlib.abc, importlib.machinery, json, os, sys

ZIP, WORK, REPO = sys.argv[-3:]
USER = os.environ["BLENDER_USER_RESOURCES"]
TOP_LEVEL = {"moderngl", "_moderngl", "glcontext", "OpenEXR", "Imath"}


class ExtensionWheelsOnly(importlib.abc.MetaPathFinder):
    """The bundled packages come from the extension's site-packages or not at all."""

    def find_spec(self, name, path=None, target=None):
        if path is not None or name not in TOP_LEVEL:
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, [p for p in sys.path if p.startswith(USER)])
        if spec is None:
            raise ModuleNotFoundError(f"{name} is not in the extension's site-packages", name=name)
        return spec


sys.meta_path.insert(0, ExtensionWheelsOnly())
import bpy

NAME = "bl_ext.user_default.hair_preview"
out = {"installed": sorted(bpy.ops.extensions.package_install_files(
    filepath=ZIP, repo="user_default", enable_on_install=True))}
package = sys.modules[NAME]
registration = sys.modules[NAME + ".addon.blender.registration"]
out["file"] = package.__file__
out["enabled"] = NAME in bpy.context.preferences.addons
out["property"] = hasattr(bpy.types.Object, "hair_preview")
out["cli_command"] = registration._cli_handle is not None
blend, hair, exr = (os.path.join(WORK, name) for name in ("demo.blend", "demo.hair", "demo.exr"))
report = os.path.join(WORK, "demo.json")
out["demo"] = registration._cli(["demo-scene", blend, "--strands", "120", "--points", "6"])
out["export"] = registration._cli(["export", blend, hair])
out["render"] = registration._cli(["render", blend, "--out", exr, "--png", os.path.join(WORK, "demo.png"),
                                   "--width", "64", "--height", "48", "--report", report])
out["enabled_after"] = NAME in bpy.context.preferences.addons
out["wheels"] = {name: sys.modules[name].__file__ for name in ("moderngl", "glcontext", "OpenEXR")}
files = {name: getattr(module, "__file__", None) or "" for name, module in list(sys.modules.items())}
out["from_source"] = sorted(name for name, path in files.items()
                            if path.startswith(REPO + os.sep) and not path.startswith(sys.prefix + os.sep))
print("RESULT " + json.dumps(out))
'''


def _blender_ext():
    return os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")


def _manifest(data: bytes = None) -> dict:
    if data is None:
        with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as handle:
            data = handle.read()
    return tomllib.loads(data.decode())


def _source_files(*folders) -> list:
    """The files under ``folders`` of the source tree (the simulation's Python and kernels), as
    zip names: all but what the manifest's build leaves out (caches, hidden files)."""
    found = []
    for folder in folders:
        for here, dirs, files in os.walk(os.path.join(REPO, folder)):
            dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
            found += [os.path.relpath(os.path.join(here, f), REPO).replace(os.sep, "/") for f in files
                      if not f.endswith(".pyc") and not f.startswith(".")]
    return found


def _this_platform() -> str:
    system = {"Linux": "linux", "Windows": "windows", "Darwin": "macos"}[platform.system()]
    return f"{system}-{'arm64' if platform.machine().lower() in ('arm64', 'aarch64') else 'x64'}"


@pytest.fixture(scope="module")
def zips(tmp_path_factory):
    """{platform: zip path}, built from the source tree with the manifest's wheels."""
    missing = [w for w in _manifest()["wheels"] if not os.path.exists(os.path.join(REPO, w))]
    if missing:
        pytest.skip(f"{len(missing)} bundled wheels not in wheels/ (run `make wheels`)")
    out = tmp_path_factory.mktemp("dist")
    built = subprocess.run([sys.executable, _blender_ext(), "build", "--source-dir", REPO, "--output-dir",
                            str(out), "--split-platforms"], capture_output=True, text=True, timeout=300)
    assert built.returncode == 0, built.stdout + built.stderr
    version = _manifest()["version"]
    return {p: str(out / f"hair_preview-{version}-{p.replace('-', '_')}.zip") for p in _manifest()["platforms"]}


def test_each_platform_zip_holds_the_add_on_and_that_platforms_unmodified_wheels(zips):
    for plat, path in zips.items():
        checked = subprocess.run([sys.executable, _blender_ext(), "validate", path],
                                 capture_output=True, text=True, timeout=120)
        assert checked.returncode == 0, checked.stdout + checked.stderr
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
            generated = _manifest(archive.read("blender_manifest.toml"))["build"]["generated"]
            wheels = {n: hashlib.sha256(archive.read(n)).hexdigest() for n in names if n.endswith(".whl")}
        assert generated["platforms"] == [plat]
        assert sorted(w[2:] for w in generated["wheels"]) == sorted(wheels)
        tags = sorted((n.split("/")[-1].split("-")[0], n.split("-")[2]) for n in wheels)
        assert tags == sorted(BUNDLED_WHEELS[plat]), plat
        assert os.path.getsize(path) <= MAX_ZIP_BYTES, (plat, os.path.getsize(path))
        for name, digest in wheels.items():
            with open(os.path.join(REPO, name), "rb") as handle:
                assert hashlib.sha256(handle.read()).hexdigest() == digest, name
        for needed in ("__init__.py", "addon/blender/registration.py", "addon/formats/hair_format.py",
                       "gpu_shaders/common/strand_layout.glsl", "addon/jobs/sim_cache.py", "addon/blender/sim_runtime.py",
                       *_source_files("addon/sim", "gpu_shaders/sim")):
            assert needed in names, needed
        left_out = [n for n in names if n.startswith(("tests/", "tools/", ".", "docs/", "farm/", "out/", "dist/", "requirements"))
                    or "__pycache__" in n or n in ("Makefile", "pytest.ini") or "/." in n]
        assert not left_out, left_out


def test_the_installed_zip_exports_and_renders_from_its_own_copy(zips, tmp_path):
    plat = _this_platform()
    if plat not in zips:
        pytest.skip(f"no zip for {plat}")
    user, work = tmp_path / "user", tmp_path / "work"
    work.mkdir()
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    child = subprocess.run([sys.executable, "-c", CHILD, zips[plat], str(work), REPO],
                           capture_output=True, text=True, timeout=600, env=env, cwd=str(tmp_path))
    lines = [line for line in child.stdout.splitlines() if line.startswith("RESULT ")]
    assert child.returncode == 0 and lines, child.stdout[-3000:] + child.stderr[-3000:]
    out = json.loads(lines[-1][len("RESULT "):])

    assert out["installed"] == ["FINISHED"]
    assert out["file"] == str(user / "extensions" / "user_default" / "hair_preview" / "__init__.py")
    assert out["enabled"] and out["enabled_after"] and out["property"] and out["cli_command"]
    assert (out["demo"], out["export"], out["render"]) == (0, 0, 0)
    site = str(user / "extensions" / ".local" / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}"
               / "site-packages") + os.sep
    assert all(path.startswith(site) for path in out["wheels"].values()), out["wheels"]
    assert out["from_source"] == []

    strands = hair_format.read(str(work / "demo.hair")).strands
    assert (strands.strand_count, strands.point_count) == (120, 120 * 6)
    report = json.loads((work / "demo.json").read_text())
    assert (report["width"], report["height"], report["strands"]) == (64, 48, 120)
    channels = read_exr(str(work / "demo.exr"))
    assert channels["A"].shape == (48, 64) and np.isfinite(channels["A"]).all() and (channels["A"] > 0).sum() > 20
    assert (work / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
