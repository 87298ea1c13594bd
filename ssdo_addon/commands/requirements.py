"""What a Python needs to run the commands, said in one line when it lacks it (no traceback).

Imports nothing but the standard library, so it runs where numpy is missing: as a module before
the command line is imported, and as a script, `PYTHON ssdo_addon/commands/requirements.py numpy bpy`, which
the farm templates run before a worker's first frame (exit 0: all there; 2: the line says what to
install, and how, for that very Python).
"""

from __future__ import annotations

import importlib.util
import sys

EXIT_MISSING = 2
# module -> what pip installs it as, and a note where pip alone does not do.
PACKAGES = {
    "numpy": ("numpy", ""),
    "OpenImageIO": ("openimageio", ""),
    "bpy": ("bpy", " (bpy 4.5 wheels are for Python 3.11, 5.1+ for Python 3.13)"),
}
# Every command needs these; `render` and `camera` need bpy as well.
COMMAND_MODULES = ("numpy", "OpenImageIO")


def missing(modules) -> list[str]:
    """The modules of `modules` this Python cannot import (found by spec, nothing is imported)."""
    absent = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            absent.append(module)
    return absent


def message(absent, what: str = "SSDO for Blender") -> str:
    """One line naming this Python, what it lacks and the command that installs it."""
    python = sys.executable or "this Python"
    version = ".".join(map(str, sys.version_info[:3]))
    packages = " ".join(PACKAGES.get(module, (module.lower(), ""))[0] for module in absent)
    notes = "".join(PACKAGES.get(module, ("", ""))[1] for module in absent)
    return (f"{python} (Python {version}) has no {', '.join(absent)}, which {what} needs; install with "
            f"`{python} -m pip install {packages}`{notes}, or run a Python that has them (the project's "
            f".venv/bin/python)")


def exit_if_missing(modules=COMMAND_MODULES, what: str = "SSDO for Blender") -> None:
    """Print `ssdo: error: ...` and exit with code 2 when this Python lacks any of `modules`."""
    absent = missing(modules)
    if absent:
        print(f"ssdo: error: {message(absent, what)}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_MISSING)


def exit_if_run_as_command(error: ModuleNotFoundError) -> None:
    """For the package's __init__: while `python -m ssdo_addon` locates the package, sys.argv[0] is
    '-m' (Python's documented behaviour); a module missing then is the user's setup, said in one line.
    An `import ssdo_addon` anywhere else gets the ModuleNotFoundError as it was."""
    if sys.argv[:1] == ["-m"] and error.name in PACKAGES:
        exit_if_missing(COMMAND_MODULES)
        exit_if_missing((error.name,))


if __name__ == "__main__":
    exit_if_missing(sys.argv[1:] or COMMAND_MODULES)
