"""Who may import whom, read from the sources (ast): the GPU plumbing (addon/gpu) is shared by
rendering and simulation and imports neither; rendering and simulation do not import each
other; only addon/blender imports Blender's modules."""
import ast
import os

from helpers import REPO

BLENDER_MODULES = ("bpy", "bpy_extras", "mathutils", "gpu", "gpu_extras", "bmesh", "bgl", "blf", "aud", "idprop")
SKIPPED = (".venv", "tests", ".git", "dist", "out", "wheels")


def _python_files(top: str = ""):
    for folder, dirs, files in os.walk(os.path.join(REPO, top)):
        dirs[:] = [d for d in dirs if not os.path.relpath(os.path.join(folder, d), REPO).startswith(SKIPPED)]
        for name in sorted(files):
            if name.endswith(".py"):
                yield os.path.relpath(os.path.join(folder, name), REPO)


def imports(rel_path: str) -> list:
    """(line, absolute module, level) of every import in a file of the package (the checkout is
    the package ``hair_preview``; its own modules come back without that prefix, e.g.
    ``addon.render.settings``); a relative import is resolved against the file's package."""
    package = rel_path[:-3].split(os.sep)[:-1]      # a module's package; an __init__'s own
    tree = ast.parse(open(os.path.join(REPO, rel_path), encoding="utf-8").read(), rel_path)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((node.lineno, alias.name, 0) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            out.append((node.lineno, stem, node.level))
            if node.module is None or node.level:          # from . import x: x may be a module
                out.extend((node.lineno, f"{stem}.{alias.name}", node.level) for alias in node.names)
    return [(line, name.removeprefix("hair_preview."), level) for line, name, level in out]


def _offenders(top: str, forbidden: tuple) -> list:
    return [f"{path}:{line} imports {name}" for path in _python_files(top) for line, name, _ in imports(path)
            if any(name == f or name.startswith(f + ".") for f in forbidden)]


def test_imports_are_resolved_against_the_package():
    found = {name for _, name, _ in imports(os.path.join("addon", "sim", "gpu.py"))}
    assert {"addon.gpu", "addon.gpu.gl_state", "addon.gpu.dispatch", "addon.sim.params"} <= found
    found = {name for _, name, _ in imports(os.path.join("addon", "render", "__init__.py"))}
    assert "addon.gpu.gl_context" in found and "addon.render.renderer" in found


def test_simulation_never_imports_rendering():
    assert not _offenders(os.path.join("addon", "sim"), ("addon.render",))


def test_rendering_never_imports_simulation():
    assert not _offenders(os.path.join("addon", "render"), ("addon.sim",))


def test_gpu_plumbing_imports_neither_rendering_nor_simulation():
    offenders = [f"{path}:{line} imports {name}" for path in _python_files(os.path.join("addon", "gpu"))
                 for line, name, _ in imports(path)
                 if name.startswith("addon.") and not name.startswith("addon.gpu")]
    assert not offenders
    assert list(_python_files(os.path.join("addon", "gpu")))


def test_only_the_blender_folder_imports_blender_modules():
    """bpy, mathutils, Blender's gpu module and the rest: absolute imports only (our own
    addon/gpu is imported relatively, as ``..gpu``)."""
    offenders = [f"{path}:{line} imports {name}" for path in _python_files()
                 if not path.startswith(os.path.join("addon", "blender") + os.sep)
                 for line, name, level in imports(path)
                 if level == 0 and any(name == m or name.startswith(m + ".") for m in BLENDER_MODULES)]
    assert not offenders
