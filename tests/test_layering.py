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


# -- no circles, nothing pointing back up, no room too big -----------------------------------
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 60
# the entry points that run the CLI: ``python -m hair_preview`` and Blender's ``-c hair_preview``
CLI_ENTRIES = ("__main__.py", os.path.join("addon", "blender", "registration.py"))


def _module_of(rel_path: str) -> str:
    name = rel_path[:-3].replace(os.sep, ".")
    return name.removesuffix(".__init__")


def import_graph() -> dict:
    """{module: the addon modules it imports}, over addon/ (function-local imports included:
    they hold a circle together as well as top-level ones do)."""
    modules = {_module_of(path): path for path in _python_files("addon")}
    graph = {}
    for module, path in modules.items():
        found = [(line, name) for line, name, _ in imports(path) if name in modules and name != module]
        # ``from . import x`` (x a module) imports x, not the package's __init__ as well
        graph[module] = {name for line, name in found
                         if not any(l == line and other.startswith(name + ".") for l, other in found)}
    return graph


def cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, stack, on, found, counter = {}, {}, [], set(), [], [0]
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            node, edges = work[-1]
            for nxt in edges:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                    break
                if nxt in on:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        found.append(sorted(component))
    return found


def test_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_addon_modules_import_no_circle():
    graph = import_graph()
    assert "addon.jobs.regress" in graph and graph["addon.cli"]
    assert cycles(graph) == []


def test_nothing_below_the_cli_imports_it():
    """The CLI sits on top: its shared helpers live below it (formats, notices, jobs), and only
    the entry points that run it import addon.cli."""
    offenders = [f"{path}:{line} imports {name}" for path in _python_files()
                 if path != os.path.join("addon", "cli.py") and path not in CLI_ENTRIES
                 for line, name, _ in imports(path) if name == "addon.cli" or name.startswith("addon.cli.")]
    assert not offenders


def test_jobs_import_neither_the_cli_nor_blender():
    assert list(_python_files(os.path.join("addon", "jobs")))
    assert not _offenders(os.path.join("addon", "jobs"), ("addon.cli", "addon.blender"))


def _sources():
    """The add-on's Python and the package's top-level files."""
    yield from _python_files("addon")
    yield from (name for name in sorted(os.listdir(REPO)) if name.endswith(".py"))


def test_no_file_over_500_lines_and_no_function_over_60():
    big, long = [], []
    for path in _sources():
        text = open(os.path.join(REPO, path), encoding="utf-8").read()
        if text.count("\n") > MAX_FILE_LINES:
            big.append(f"{path}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text, path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{path}:{node.lineno} {node.name}: {length} lines")
    assert not big and not long, big + long


def test_pure_format_tests_run_without_moderngl(tmp_path):
    """conftest imports moderngl only in the GPU fixtures: with it unimportable, the .hair tests
    collect and pass (and a GPU test would skip)."""
    import subprocess
    import sys
    (tmp_path / "sitecustomize.py").write_text('import sys\nsys.modules["moderngl"] = None\n'
                                               'sys.modules["_moderngl"] = None\n')
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path)] + [p for p in
                                                       [os.environ.get("PYTHONPATH")] if p])}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           os.path.join("tests", "test_hair_format.py")],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert " passed" in done.stdout


BLENDER_WORDS = ("bpy", ".blend", "blender", "demo-scene", "demo_scene", "run_cli")
MARK = "pytestmark = pytest.mark.blender_free"


def test_tests_marked_blender_free_reach_no_blender():
    """A test module marked blender_free (left out of the bpy 4.2 leg: Makefile) names no
    Blender module, file or process, nor the CLI runner (a verb may open Blender)."""
    folder = os.path.join(REPO, "tests")
    marked = []
    for name in sorted(os.listdir(folder)):
        if not (name.startswith("test_") and name.endswith(".py")) or name == "test_layering.py":
            continue
        with open(os.path.join(folder, name), encoding="utf-8") as handle:
            lines = handle.read().splitlines()
        if not any(line.startswith(MARK) for line in lines):
            continue
        marked.append(name)
        code = "\n".join(line for line in lines if not line.startswith(MARK)).lower()
        named = [word for word in BLENDER_WORDS if word in code]
        assert not named, f"{name} is marked blender_free but names {named}"
    assert len(marked) >= 10
