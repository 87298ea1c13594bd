"""Build and validate the extension zip with Blender's own extension tool.

    python -m ssdo_addon.packaging [--output-dir dist]
    python -m ssdo_addon.packaging --with-numba [--platforms linux-x64 ...]

The tool ships inside the bpy wheel (scripts/addons_core/bl_pkg/cli/blender_ext.py) and runs
with plain Python, so no Blender binary is needed; bpy itself is never imported here.

--with-numba builds one zip per platform that carries numba's and llvmlite's wheels for Blender's
Pythons (3.11: Blender 4.2-5.0; 3.13: 5.1 and later), which Blender installs with the extension:
the march then runs compiled (compiled_march.py). About 65 MB a Python, so it is the larger of
the two builds; the plain zip runs the NumPy steps, to the same bits. The wheels are those of the
numba and llvmlite installed here (pip install -e ".[fast]"), downloaded by pip.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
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


# Blender's platform names, and the wheel platforms pip may download for each: none newer than
# Blender needs (glibc 2.28 on Linux); numba's macOS wheels need macOS 12 or newer.
WHEEL_PLATFORMS = {"linux-x64": ("manylinux_2_17_x86_64", "manylinux_2_27_x86_64", "manylinux_2_28_x86_64"),
                   "windows-x64": ("win_amd64",), "macos-arm64": ("macosx_12_0_arm64",)}
BLENDER_PYTHONS = ("3.11", "3.13")
# What the source tree holds that no extension needs (the manifest's own excludes still apply).
NOT_STAGED = shutil.ignore_patterns(".git", ".venv*", ".ci", "tests", "bench", "sample_blends", "out", "dist",
                                    "build", "__pycache__", "*.egg-info", ".pytest_cache")


def build_with_numba(output_dir, platforms=tuple(WHEEL_PLATFORMS)) -> list[Path]:
    """Validate and build one zip per platform with numba's and llvmlite's wheels; their paths."""
    try:
        versions = {name: importlib.metadata.version(name) for name in ("numba", "llvmlite")}
    except importlib.metadata.PackageNotFoundError:
        raise SystemExit('numba is not installed here: pip install -e ".[fast]" (its version is the one bundled)')
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ssdo_package_") as staging_root:
        staging = Path(staging_root) / "ssdo"
        shutil.copytree(SOURCE_DIR, staging, ignore=NOT_STAGED)
        wheels = staging / "wheels"
        for platform in platforms:
            for python in BLENDER_PYTHONS:
                _download_wheels(versions, WHEEL_PLATFORMS[platform], python, wheels)
        manifest = staging / "blender_manifest.toml"
        listed = ", ".join(f'"./wheels/{wheel.name}"' for wheel in sorted(wheels.glob("*.whl")))
        chosen = ", ".join(f'"{platform}"' for platform in platforms)
        manifest_text = manifest.read_text()
        declared = tomllib.loads(manifest_text)
        if "platforms" in declared or "wheels" in declared:
            raise SystemExit("blender_manifest.toml declares platforms or wheels already: --with-numba adds its own")
        table = re.search(r"^\[", manifest_text, re.MULTILINE)          # top-level keys go before the first table
        at = table.start() if table else len(manifest_text)
        manifest.write_text(f"{manifest_text[:at]}platforms = [{chosen}]\nwheels = [{listed}]\n\n"
                            f"{manifest_text[at:]}")
        run_tool("validate", str(staging))
        run_tool("build", "--source-dir", str(staging), "--output-dir", str(output_dir), "--split-platforms")
    zips = [output_dir / f"{declared['id']}-{declared['version']}-{platform.replace('-', '_')}.zip"
            for platform in platforms]
    for path in zips:
        if not path.is_file():
            raise SystemExit(f"the build wrote no {path.name} into {output_dir}")
        run_tool("validate", str(path))
    return zips


def _download_wheels(versions: dict, wheel_platforms: tuple, python: str, into: Path) -> None:
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
               *(argument for tag in wheel_platforms for argument in ("--platform", tag)),
               "--python-version", python, "--dest", str(into),
               *(f"{name}=={version}" for name, version in versions.items())]
    completed = subprocess.run(command, capture_output=True, text=True)
    if completed.returncode != 0:
        raise SystemExit(f"pip could not download numba {versions['numba']} for Python {python} on "
                         f"{', '.join(wheel_platforms)}:\n{completed.stderr.strip()}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output-dir", default=str(SOURCE_DIR / "dist"))
    parser.add_argument("--with-numba", action="store_true",
                        help="one zip per platform carrying numba's wheels (the compiled march)")
    parser.add_argument("--platforms", nargs="+", default=list(WHEEL_PLATFORMS), choices=list(WHEEL_PLATFORMS),
                        help="with --with-numba: the platforms to build for (default: all)")
    args = parser.parse_args(argv)
    if args.with_numba:
        for path in build_with_numba(args.output_dir, tuple(args.platforms)):
            print(path)
    else:
        print(build(args.output_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main())
