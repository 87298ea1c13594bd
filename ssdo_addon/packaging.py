"""Build and validate the extension zip with Blender's own extension tool.

    python -m ssdo_addon.packaging [--output-dir dist]

The tool ships inside the bpy wheel (scripts/addons_core/bl_pkg/cli/blender_ext.py) and runs
with plain Python, so no Blender binary is needed; bpy itself is never imported here.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
from pathlib import Path

SOURCE_DIR = Path(__file__).resolve().parents[1]


def extension_tool() -> Path:
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("bpy is not installed: pip install bpy (it carries Blender's extension tool)")
    root = Path(next(iter(spec.submodule_search_locations)))
    tools = sorted(root.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not tools:
        raise SystemExit(f"no blender_ext.py under {root}")
    return tools[-1]


def run_tool(*arguments) -> str:
    completed = subprocess.run([sys.executable, str(extension_tool()), *arguments], capture_output=True, text=True)
    if completed.returncode != 0:
        raise SystemExit(f"blender_ext.py {' '.join(arguments)} failed:\n{completed.stdout}{completed.stderr}")
    return completed.stdout


def build(output_dir) -> Path:
    """Validate the source, build the zip into output_dir, validate the zip; returns its path."""
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    run_tool("validate", str(SOURCE_DIR))
    run_tool("build", "--source-dir", str(SOURCE_DIR), "--output-dir", str(output_dir))
    zips = sorted(output_dir.glob("ssdo-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        raise SystemExit(f"the build wrote no ssdo-*.zip into {output_dir}")
    run_tool("validate", str(zips[-1]))
    return zips[-1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output-dir", default=str(SOURCE_DIR / "dist"))
    args = parser.parse_args(argv)
    print(build(args.output_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
