"""The package itself: extension manifest, legacy bl_info, registration, CLI hook."""
import ast
import fnmatch
import os
import tomllib

import bpy

import hair_preview
from helpers import REPO


def test_manifest_is_a_valid_extension_manifest():
    with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as handle:
        m = tomllib.load(handle)
    for key in ("schema_version", "id", "version", "name", "tagline", "maintainer", "type", "license",
                "blender_version_min", "permissions", "build"):
        assert key in m, key
    assert (m["schema_version"], m["id"], m["type"], m["blender_version_min"]) == \
        ("1.0.0", "hair_preview", "add-on", "4.2.0")
    assert len(m["tagline"]) <= 64 and not m["tagline"].endswith(".")
    assert all(isinstance(reason, str) and reason for reason in m["permissions"].values())
    excluded = m["build"]["paths_exclude_pattern"]
    for dev_path in ("/tests/", "/.ci/", "/.venv/", "/Makefile"):
        assert dev_path in excluded
    assert all(w.startswith("./wheels/") and w.endswith(".whl") for w in m["wheels"])


def test_bl_info_allows_legacy_loading_in_blender_3_4():
    tree = ast.parse(open(os.path.join(REPO, "__init__.py")).read())
    info = next(ast.literal_eval(n.value) for n in tree.body
                if isinstance(n, ast.Assign) and n.targets[0].id == "bl_info")
    assert info["blender"] <= (3, 4, 0) and info["name"] == "Hair Preview"


def test_only_the_blender_folder_imports_bpy():
    offenders = []
    for folder, _, files in os.walk(REPO):
        rel = os.path.relpath(folder, REPO)
        if rel.startswith((".venv", "tests", ".git", os.path.join("addon", "blender"))):
            continue
        for name in fnmatch.filter(files, "*.py"):
            tree = ast.parse(open(os.path.join(folder, name)).read())
            for node in ast.walk(tree):
                mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                        else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                if any(m == "bpy" or m.startswith(("bpy.", "bpy_extras", "mathutils")) for m in mods):
                    offenders.append(os.path.join(rel, name))
    assert not offenders


def test_register_adds_menus_and_the_cli_command(tmp_path):
    from hair_preview.addon.blender import registration
    from hair_preview.exporters import hair_format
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
