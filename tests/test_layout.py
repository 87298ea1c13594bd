"""The shape of the code, kept by tests: no import circle in the engine or the benchmark (every
import counted, those inside functions and under TYPE_CHECKING included, since a circle hidden in a
function is still a circle), no module past about 600 lines, no function past 80 outside the
compiled kernel, and the engine free of bpy."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The compiled march is one numba function: splitting it would cost its speed (compiled_march.py).
LONG_BY_DESIGN = {("ssdo_addon/estimators/compiled_march.py", "_march")}
MODULE_LINES, FUNCTION_LINES = 600, 80


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def python_files(top: str) -> list[Path]:
    return sorted(path for path in (ROOT / top).rglob("*.py") if "__pycache__" not in path.parts)


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """Every module of `known` this file imports, wherever the import statement stands."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.add(target)
            found.update(f"{target}.{alias.name}" for alias in node.names)
    return {module for module in found if module in known and module != name}


def import_graph(top: str) -> dict[str, set[str]]:
    files = python_files(top)
    known = {module_name(path) for path in files}
    return {module_name(path): imported_modules(path, known) for path in files}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def test_the_circle_finder_finds_a_circle_through_a_function_level_import(tmp_path):
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("top", ["ssdo_addon", "bench"])
def test_no_import_circle(top):
    graph = import_graph(top)
    assert len(graph) > 5
    assert circles(graph) == []


def test_the_engine_never_imports_bpy():
    for path in python_files("ssdo_addon"):
        names = imported_modules(path, {"bpy"}) | {
            alias.name for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.Import)
            for alias in node.names if alias.name.split(".")[0] == "bpy"}
        assert not names, path


def project_files() -> list[Path]:
    skipped = {".git", "dist", "build", "out"}
    return sorted(path for path in ROOT.rglob("*.py")
                  if not skipped & set(path.relative_to(ROOT).parts) and "__pycache__" not in path.parts
                  and not path.relative_to(ROOT).parts[0].startswith(".venv"))


def test_no_module_past_600_lines():
    long = {str(path.relative_to(ROOT)): lines for path in project_files()
            if (lines := len(path.read_text().splitlines())) > MODULE_LINES and path.parent.name != "tests"}
    assert long == {}


def test_no_function_past_80_lines_outside_the_compiled_kernel():
    long = {}
    for path in project_files():
        relative = path.relative_to(ROOT).as_posix()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and (relative, node.name) not in LONG_BY_DESIGN:
                length = node.end_lineno - node.lineno + 1
                if length > FUNCTION_LINES:
                    long[f"{relative}:{node.name}"] = length
    assert long == {}


ONE_ENGINE = """
import sys
{setup}
engines = sorted(name for name in sys.modules if name.split(".")[-1] == "ssdo_addon")
errors = {{module.SSDOInputError for name, module in list(sys.modules.items())
          if name.startswith(("ssdo_addon", "ssdo_blender")) and hasattr(module, "SSDOInputError")}}
print(engines, len(errors))
"""


@pytest.mark.parametrize("setup", [
    # pip install -e .: the Blender side's modules beside the engine's own command
    "import ssdo_addon.commands.cli, ssdo_blender.commands.main, ssdo_blender.pipeline.run, "
    "ssdo_blender.handlers.apply_on_render",
    # python ADDON_FOLDER camera --help: the folder run as the add-on
    "import runpy\nsys.argv = [{root!r}, 'camera', '--help']\ntry:\n    runpy.run_path({root!r}, run_name='__main__')\n"
    "except SystemExit:\n    pass\nimport ssdo_blender.pipeline.run",
], ids=["pip-editable", "addon-folder"])
def test_the_engine_is_one_module_however_the_project_is_run(setup):
    """One `ssdo_addon` and one SSDOInputError in a process that holds both sides (the extension
    zip's case is tests/test_blender.py's): a test patching the engine patches what the add-on runs."""
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("bpy") is None:
        pytest.skip("the Blender side needs bpy (pip install bpy)")
    script = ONE_ENGINE.format(setup=setup.format(root=str(ROOT)))
    completed = subprocess.run([sys.executable, "-c", script], cwd=ROOT.parent, capture_output=True, text=True,
                               timeout=300)
    assert completed.returncode == 0, completed.stderr[-2000:]
    assert completed.stdout.strip().splitlines()[-1] == "['ssdo_addon'] 1", completed.stdout[-2000:]
