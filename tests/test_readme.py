"""The README's commands, run as a newcomer pastes them (where this machine can: PyPI bpy stands in
for the `blender` binary, with the extension installed from its zip as `install-file` does)."""

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from test_blender import PYTHONS, ROOT, extension_zip  # noqa: F401  (the fixture)

README = (ROOT / "README.md").read_text()


def readme_command(pattern: str) -> str:
    """The one indented command line of the README that matches `pattern`."""
    found = [line.strip() for line in README.splitlines() if line.startswith("    ") and re.search(pattern, line)]
    assert len(found) == 1, (pattern, found)
    return found[0]


def test_the_install_command_enables_the_extension():
    command = readme_command(r"install-file")
    assert re.search(r"(\s-e\s|\s--enable\s)", f" {command} "), command


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
def test_the_batch_example_writes_the_finished_frame(tmp_path, extension_zip):  # noqa: F811
    """`blender -b scene.blend --python-expr EXPR`: the scene opened, EXPR run, files written."""
    words = shlex.split(readme_command(r"^\s*blender -b scene\.blend --python-expr"))
    expression = words[words.index("--python-expr") + 1]
    scene = tmp_path / "scene.blend"
    shutil.copy(ROOT / "sample_blends" / "cornell_box.blend", scene)
    before = scene.read_bytes()
    driver = f"""
import os, sys
os.environ["BLENDER_USER_RESOURCES"] = {str(tmp_path / "user")!r}
import bpy
bpy.ops.extensions.package_install_files(filepath={str(extension_zip)!r}, repo="user_default", enable_on_install=True)
bpy.ops.wm.open_mainfile(filepath={str(scene)!r})
bpy.context.scene.render.resolution_percentage = 10            # small: the command is what is tested
exec({expression!r})
sys.stdout.flush()
os._exit(0)
"""
    completed = subprocess.run([os.path.abspath(PYTHONS[0]), "-c", driver], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    written = sorted(p.name for p in (tmp_path / "ssdo").iterdir()) if (tmp_path / "ssdo").is_dir() else []
    assert written == ["ssdo_0001.exr", "ssdo_0001.png"], completed.stdout[-2000:] + completed.stderr[-2000:]
    assert scene.read_bytes() == before
