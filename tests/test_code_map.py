"""docs/code-map.md kept true by the layout itself: every package of the engine and the Blender side
and every module of both is named in the map by its path from the repository's root
(`ssdo_addon/estimators/bitmask.py`, a package as its folder with a slash: `ssdo_addon/estimators/`),
and every path the map writes in backticks exists, as does every module it runs with `python -m`."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "docs" / "code-map.md"
# The benchmark is mapped as one folder: its modules are its own business (bench/__init__.py).
MAPPED_AS_A_FOLDER = {"bench"}
# A backticked word that is meant as a path: holds a slash, or ends in one of these.
PATH_SUFFIXES = (".py", ".md", ".toml", ".yaml", ".yml", ".blend", ".exr", ".json", ".txt")
PATH_LIKE = re.compile(r"[\w.-]+(?:/[\w.-]+)*/?")


def backticked(text: str) -> list[str]:
    return [span.strip() for span in re.findall(r"`([^`]+)`", text)]


def package_folders() -> list[Path]:
    """The root (the add-on's package) and every folder with an __init__.py reached from it through
    such folders: the engine's sub-packages, the Blender side's, the benchmark."""
    found, todo = [], [ROOT]
    while todo:
        folder = todo.pop()
        found.append(folder)
        todo.extend(child for child in sorted(folder.iterdir())
                    if child.is_dir() and not child.name.startswith(".") and (child / "__init__.py").is_file())
    return sorted(found)


def mapped_modules() -> list[Path]:
    """Every module of those packages (their __init__.py aside), but the benchmark's."""
    return sorted(path for folder in package_folders() for path in folder.glob("*.py")
                  if path.name != "__init__.py"
                  and not MAPPED_AS_A_FOLDER & set(path.relative_to(ROOT).parts))


def map_name(path: Path) -> str:
    """How the map names a folder or a module: its path from the root (the root's package by its
    __init__.py), a folder with a trailing slash."""
    if path == ROOT:
        return "__init__.py"
    relative = path.relative_to(ROOT).as_posix()
    return f"{relative}/" if path.is_dir() else relative


def test_the_layout_is_found():
    names = {map_name(folder) for folder in package_folders()}
    assert {"__init__.py", "ssdo_addon/", "ssdo_addon/estimators/", "operators/", "pipeline/"} <= names
    modules = {map_name(path) for path in mapped_modules()}
    assert {"ssdo_addon/estimators/bitmask.py", "ssdo_addon/errors.py", "pipeline/run.py", "compat.py"} <= modules
    assert not any(name.startswith("bench/") for name in modules)


def test_every_package_is_named_in_the_map():
    named = set(backticked(MAP.read_text()))
    missing = [map_name(folder) for folder in package_folders() if map_name(folder) not in named]
    assert missing == [], f"name these in docs/code-map.md, each in backticks: {missing}"


def test_every_module_is_named_in_the_map():
    named = set(backticked(MAP.read_text()))
    missing = [map_name(path) for path in mapped_modules() if map_name(path) not in named]
    assert missing == [], f"name these in docs/code-map.md, each in backticks: {missing}"


def test_every_path_in_the_map_exists():
    spans = backticked(MAP.read_text())
    paths = [span for span in spans if PATH_LIKE.fullmatch(span) and ("/" in span or span.endswith(PATH_SUFFIXES))]
    assert len(paths) > 50
    assert [path for path in paths if not (ROOT / path).exists()] == []


def module_exists(name: str) -> bool:
    """A module `python -m` runs from this folder: ssdo_blender is the root itself."""
    parts = name.split(".")
    folder = ROOT if parts[0] == "ssdo_blender" else ROOT / parts[0]
    target = folder.joinpath(*parts[1:])
    if target == ROOT or (target / "__init__.py").is_file():
        return (target / "__main__.py").is_file()
    return target.with_suffix(".py").is_file()


def test_every_module_the_map_runs_exists():
    modules = [match for span in backticked(MAP.read_text())
               for match in re.findall(r"python -m ([\w.]+)", span)]
    assert modules
    assert [module for module in modules if not module_exists(module)] == []


def test_the_checks_catch_a_missing_name():
    assert map_name(ROOT / "ssdo_addon" / "estimators") == "ssdo_addon/estimators/"
    assert not module_exists("ssdo_addon.api")
    assert module_exists("ssdo_addon.commands.packaging") and module_exists("ssdo_blender")
