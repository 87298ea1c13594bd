"""`python -m ssdo_blender render|camera ...` (after `pip install -e .`), or `python ADDON_FOLDER
render|camera ...` with no install: the commands that need Blender's Python module, run by the
add-on itself, with the one engine `ssdo_addon` (commands/main.py)."""

import sys

if __package__:
    from .commands.main import main
else:                       # run as a folder: the add-on is imported from here, under its package name
    import importlib.util
    from pathlib import Path

    _root = Path(__file__).resolve().parent
    _spec = importlib.util.spec_from_file_location("ssdo_blender", _root / "__init__.py",
                                                   submodule_search_locations=[str(_root)])
    _package = importlib.util.module_from_spec(_spec)
    sys.modules["ssdo_blender"] = _package
    _spec.loader.exec_module(_package)
    from ssdo_blender.commands.main import main

sys.exit(main())
