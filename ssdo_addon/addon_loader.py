"""Load the Blender add-on that sits beside this package, for the `render` command and the
benchmark alike: one loader, no aliasing of modules.

The add-on imports its own copy of this engine (`ssdo_blender.ssdo_addon`); the two never pass
objects to each other, only paths, numbers and strings, so each side keeps its own classes.
Importing the add-on needs Blender's Python module (`pip install bpy`); this module itself
does not import it.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from .errors import SSDOInputError

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "ssdo_blender"


def load_addon():
    """The add-on package, imported from ROOT and registered once per process."""
    package = sys.modules.get(PACKAGE)
    if package is None:
        if not (ROOT / "blender_manifest.toml").is_file():
            raise SSDOInputError(f"the render command needs the SSDO add-on sources around {ROOT}")
        spec = importlib.util.spec_from_file_location(PACKAGE, ROOT / "__init__.py",
                                                      submodule_search_locations=[str(ROOT)])
        package = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = package
        try:
            spec.loader.exec_module(package)
        except ImportError as error:
            del sys.modules[PACKAGE]
            raise SSDOInputError(f"the render command needs Blender's Python module ({error}); "
                                 "pip install bpy, or run bpy.ops.ssdo.render() inside blender -b") from None
        except BaseException:
            sys.modules.pop(PACKAGE, None)   # never leave a half-initialised add-on behind
            raise
    bpy = sys.modules["bpy"]   # imported by the add-on; this engine never imports it itself
    if not hasattr(bpy.types.Scene, "ssdo"):
        package.register()
    return package


def remove_blender_session_folder() -> None:
    """Blender makes a blender_* folder in the temp directory when bpy is imported and removes it
    in exit handlers that headless scripts skip or never reach (they can hang); remove it here."""
    bpy = sys.modules.get("bpy")
    folder = getattr(getattr(bpy, "app", None), "tempdir", "") if bpy is not None else ""
    if folder and Path(folder).name.startswith("blender_"):
        import shutil

        shutil.rmtree(folder, ignore_errors=True)
