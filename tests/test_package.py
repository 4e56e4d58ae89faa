"""The package itself: extension manifest, legacy bl_info, registration, CLI hook."""
import ast
import fnmatch
import importlib.util
import json
import os
import subprocess
import sys
import tomllib

import bpy
import pytest

import hair_preview
from helpers import BUNDLED_WHEELS, REPO


def _manifest() -> dict:
    with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as handle:
        return tomllib.load(handle)


def _blender_ext():
    """Blender's own extension tool, from the running bpy."""
    path = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    spec = importlib.util.spec_from_file_location("blender_ext", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_manifest_is_a_valid_extension_manifest():
    m = _manifest()
    for key in ("schema_version", "id", "version", "name", "tagline", "maintainer", "type", "license",
                "blender_version_min", "platforms", "wheels", "permissions", "build"):
        assert key in m, key
    # 4.2.0 installs every bundled wheel whatever its Python version; 4.2.13 filters them.
    assert (m["schema_version"], m["id"], m["type"], m["blender_version_min"]) == \
        ("1.0.0", "hair_preview", "add-on", "4.2.13")
    for text in (m["tagline"], *m["permissions"].values()):
        assert isinstance(text, str) and 0 < len(text) <= 64 and not text.endswith("."), text
    excluded = m["build"]["paths_exclude_pattern"]
    for dev_path in (".*", "/tests/", "/tools/", "/docs/", "/farm/", "/out/", "/dist/", "/wheels/", "/Makefile",
                     "/requirements*.txt"):
        assert dev_path in excluded, dev_path


def test_manifest_platforms_are_the_ones_its_wheels_cover_for_every_python():
    m, ext = _manifest(), _blender_ext()
    assert all(w.startswith("./wheels/") and w.endswith(".whl") for w in m["wheels"])
    per_platform = {}
    for wheel in m["wheels"]:
        package, _, python, _, wheel_platform = wheel[len("./wheels/"):-len(".whl")].split("-")
        for plat in ext.blender_platforms_from_wheel_platform(wheel_platform):
            per_platform.setdefault(plat, []).append((package, python))
    assert sorted(per_platform) == sorted(m["platforms"]) == sorted(BUNDLED_WHEELS)
    for plat, bundled in per_platform.items():
        assert sorted(bundled) == sorted(BUNDLED_WHEELS[plat]), plat


def test_an_opengl_4_1_context_runs_tier_3_3_and_says_what_it_leaves_out(tmp_path):
    """macOS stops at OpenGL 4.1; Mesa's version override gives the same context here."""
    from hair_preview.addon.formats import hair_format
    from helpers import random_strands
    hair, report = tmp_path / "x.hair", tmp_path / "r.json"
    hair_format.write(str(hair), random_strands(20))
    env = dict(os.environ, MESA_GL_VERSION_OVERRIDE="4.1")
    res = subprocess.run([sys.executable, "-m", "hair_preview", "render", str(hair), "--out", str(tmp_path / "f.exr"),
                          "--width", "32", "--height", "24", "--report", str(report)],
                         capture_output=True, text=True, timeout=300, cwd=REPO, env=env)
    assert res.returncode == 0, res.stderr
    r = json.loads(report.read_text())
    if r["context_tier"] == "4.3":
        pytest.skip(f"{r['renderer']} ignores MESA_GL_VERSION_OVERRIDE")
    assert (r["tier"], r["context_tier"]) == ("3.3", "3.3")
    note = next(n for n in r["notes"] if n.startswith("OpenGL 4.1 (tier 3.3, macOS stops at 4.1)"))
    assert "per-pixel linked lists" in note and "compute passes" in note


def test_bl_info_allows_legacy_loading_in_blender_3_4():
    tree = ast.parse(open(os.path.join(REPO, "__init__.py")).read())
    info = next(ast.literal_eval(n.value) for n in tree.body
                if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info")
    assert info["blender"] <= (3, 4, 0) and info["name"] == "Hair Preview"


def test_blender_version_checks_live_in_compat_only():
    """Feature checks on bpy, gpu or the Blender version (hasattr, or getattr with a default, on
    those modules; bpy.app.version) appear in addon/blender/compat.py and nowhere else."""
    folder = os.path.join(REPO, "addon", "blender")
    offenders = []
    for name in sorted(fnmatch.filter(os.listdir(folder), "*.py")):
        if name == "compat.py":
            continue
        for node in ast.walk(ast.parse(open(os.path.join(folder, name)).read())):
            probe = isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                (node.func.id == "hasattr" or node.func.id == "getattr" and len(node.args) == 3) and \
                ast.unparse(node.args[0]).startswith(("bpy.utils", "bpy.app", "gpu", "curves"))
            if probe or isinstance(node, ast.Attribute) and ast.unparse(node) == "bpy.app.version":
                offenders.append(f"{name}:{node.lineno}")
    assert not offenders


def test_compat_answers_for_this_blender():
    from hair_preview.addon.blender import compat
    assert compat.has_cli_commands() == (bpy.app.version >= (4, 2, 0))
    assert compat.has_curves_add(bpy.data.hair_curves.new("probe"))
    if not bpy.app.background:     # the gpu module draws nothing in background mode
        assert compat.gpu_backend() in ("OPENGL", "VULKAN", "METAL")


def test_register_adds_menus_and_the_cli_command(tmp_path):
    from hair_preview.addon.blender import registration
    from hair_preview.addon.formats import hair_format
    from helpers import random_strands
    hair_preview.register()
    try:
        assert hasattr(bpy.types.Object, "hair_preview")
        assert bpy.ops.export_scene.cem_yuksel_hair.idname() == "EXPORT_SCENE_OT_cem_yuksel_hair"
        assert registration._cli_handle is not None
        path = tmp_path / "x.hair"
        hair_format.write(str(path), random_strands(3))
        assert registration._cli(["info", str(path)]) == 0
        assert registration._cli(["info", str(tmp_path / "missing.hair")]) == 2
    finally:
        hair_preview.unregister()
    assert not hasattr(bpy.types.Object, "hair_preview")
