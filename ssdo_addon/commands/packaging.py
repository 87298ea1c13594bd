"""Build and validate the extension zip with Blender's own extension tool.

    python -m ssdo_addon.commands.packaging [--output-dir dist]
    python -m ssdo_addon.commands.packaging --with-numba [--platforms linux-x64 ...]

The tool ships inside the bpy wheel (scripts/addons_core/bl_pkg/cli/blender_ext.py) and runs
with plain Python, so no Blender binary is needed; bpy itself is never imported here.

Every zip carries the engine as a wheel (ssdo_addon-VERSION-py3-none-any.whl), not as a folder
inside the add-on: Blender installs it beside the extension, so the add-on, the engine's own
commands and a user's script all import it as `ssdo_addon`, one module with one state.

--with-numba builds one zip per platform that carries numba's and llvmlite's wheels for Blender's
Pythons (3.11: Blender 4.2-5.0; 3.13: 5.1 and later), which Blender installs with the extension:
the march then runs compiled (compiled_march.py). About 65 MB a Python, so it is the larger of
the two builds; the plain zip runs the NumPy steps, to the same bits. The wheels are those of the
numba and llvmlite installed here (pip install -e ".[fast]"), downloaded by pip.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import importlib.metadata
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

SOURCE_DIR = Path(__file__).resolve().parents[2]
ENGINE_DIR = SOURCE_DIR / "ssdo_addon"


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


# Blender's platform names, and the wheel platforms pip may download for each: none newer than
# Blender needs (glibc 2.28 on Linux); numba's macOS wheels need macOS 12 or newer.
WHEEL_PLATFORMS = {"linux-x64": ("manylinux_2_17_x86_64", "manylinux_2_27_x86_64", "manylinux_2_28_x86_64"),
                   "windows-x64": ("win_amd64",), "macos-arm64": ("macosx_12_0_arm64",)}
BLENDER_PYTHONS = ("3.11", "3.13")
# What the source tree holds that no extension needs (the manifest's own excludes still apply). The
# engine goes in as a wheel, so that Blender imports it as `ssdo_addon`, the one name it has everywhere.
NOT_STAGED = shutil.ignore_patterns(".git", ".venv*", ".ci", "tests", "bench", "sample_blends", "out", "dist",
                                    "build", "__pycache__", "*.egg-info", ".pytest_cache", "ssdo_addon")


def build(output_dir, with_numba: bool = False, platforms=tuple(WHEEL_PLATFORMS)) -> list[Path]:
    """Validate and build the extension into output_dir: one zip for every platform, or with
    numba's and llvmlite's wheels one per platform; validates each zip and returns their paths."""
    versions = _numba_versions() if with_numba else {}
    output_dir = Path(output_dir).resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ssdo_package_") as staging_root:
        staging = Path(staging_root) / "ssdo"
        shutil.copytree(SOURCE_DIR, staging, ignore=NOT_STAGED)
        wheels = staging / "wheels"
        wheels.mkdir()
        declared = tomllib.loads((staging / "blender_manifest.toml").read_text())
        if "platforms" in declared or "wheels" in declared:
            raise SystemExit("blender_manifest.toml declares platforms or wheels already: the build adds its own")
        write_engine_wheel(wheels, declared["version"])
        for platform in platforms if with_numba else ():
            for python in BLENDER_PYTHONS:
                _download_wheels(versions, WHEEL_PLATFORMS[platform], python, wheels)
        _declare_wheels(staging / "blender_manifest.toml", sorted(wheels.glob("*.whl")),
                        platforms if with_numba else ())
        run_tool("validate", str(staging))
        split = ["--split-platforms"] if with_numba else []
        run_tool("build", "--source-dir", str(staging), "--output-dir", str(output_dir), *split)
    stem = f"{declared['id']}-{declared['version']}"
    zips = ([output_dir / f"{stem}-{platform.replace('-', '_')}.zip" for platform in platforms] if with_numba
            else [output_dir / f"{stem}.zip"])
    for path in zips:
        if not path.is_file():
            raise SystemExit(f"the build wrote no {path.name} into {output_dir}")
        run_tool("validate", str(path))
    return zips


def write_engine_wheel(into: Path, version: str, engine_dir: Path = ENGINE_DIR) -> Path:
    """The engine as a pure wheel (PEP 427: the package, METADATA, WHEEL and RECORD), written here
    rather than by a build backend so that the extension builds offline with plain Python; its
    files in sorted order with a fixed date, so the same source gives the same bytes. Its version
    carries a digest of the engine's files (0.1.0+1a2b3c4d): Blender installs a wheel whose name
    and version it has installed already as it is, so a rebuilt engine needs a version of its own."""
    files = {path.relative_to(engine_dir.parent).as_posix(): path.read_bytes()
             for path in sorted(engine_dir.rglob("*.py")) if "__pycache__" not in path.parts}
    content = hashlib.sha256(b"".join(name.encode() + b"\0" + data for name, data in files.items())).hexdigest()
    version = f"{version}+{content[:8]}"
    dist_info = f"ssdo_addon-{version}.dist-info"
    files[f"{dist_info}/METADATA"] = f"Metadata-Version: 2.1\nName: ssdo_addon\nVersion: {version}\n".encode()
    files[f"{dist_info}/WHEEL"] = (b"Wheel-Version: 1.0\nGenerator: ssdo_addon.commands.packaging\n"
                                   b"Root-Is-Purelib: true\nTag: py3-none-any\n")
    record = "".join(f"{name},sha256={_digest(data)},{len(data)}\n" for name, data in files.items())
    files[f"{dist_info}/RECORD"] = (record + f"{dist_info}/RECORD,,\n").encode()
    path = into / f"ssdo_addon-{version}-py3-none-any.whl"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as wheel:
        for name, data in files.items():
            wheel.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), data,
                           compress_type=zipfile.ZIP_DEFLATED)
    return path


def _digest(data: bytes) -> str:
    return base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()


def _declare_wheels(manifest: Path, wheels: list[Path], platforms: tuple) -> None:
    """Top-level `wheels` (and `platforms` where the wheels need them) before the manifest's first table."""
    text = manifest.read_text()
    listed = ", ".join(f'"./wheels/{wheel.name}"' for wheel in wheels)
    chosen = f"platforms = [{', '.join(repr(p).replace(chr(39), chr(34)) for p in platforms)}]\n" if platforms else ""
    table = re.search(r"^\[", text, re.MULTILINE)
    at = table.start() if table else len(text)
    manifest.write_text(f"{text[:at]}{chosen}wheels = [{listed}]\n\n{text[at:]}")


def _numba_versions() -> dict:
    try:
        return {name: importlib.metadata.version(name) for name in ("numba", "llvmlite")}
    except importlib.metadata.PackageNotFoundError:
        raise SystemExit('numba is not installed here: pip install -e ".[fast]" (its version is the one bundled)')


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
    for path in build(args.output_dir, args.with_numba, tuple(args.platforms)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
