"""The farm templates, run for real through Open Job Description's own runtime (`openjd run`)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ssdo_layers
from test_blender import PYTHONS, ROOT

OPENJD = shutil.which("openjd") or str(Path(sys.executable).parent / "openjd")
pytestmark = pytest.mark.skipif(not os.path.exists(OPENJD), reason="openjd-cli is not installed")
RENDER_TEMPLATE = ROOT / "farm" / "ssdo.openjd.yaml"
PASSES_TEMPLATE = ROOT / "farm" / "ssdo_passes.openjd.yaml"


def openjd(*arguments, timeout=900):
    completed = subprocess.run([OPENJD, *map(str, arguments)], cwd=ROOT, capture_output=True, text=True,
                               timeout=timeout)
    return completed.returncode, completed.stdout + completed.stderr


layers = ssdo_layers


@pytest.mark.parametrize("template", [RENDER_TEMPLATE, PASSES_TEMPLATE], ids=lambda p: p.name)
def test_templates_pass_openjd_check(template):
    code, log = openjd("check", template)
    assert code == 0, log


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
def test_render_template_renders_chunks_skips_complete_frames_and_fails_clearly(tmp_path):
    out, direct = tmp_path / "farm", tmp_path / "direct"
    params = ["-p", f"SceneFile={ROOT / 'sample_blends' / 'cornell_box.blend'}", "-p", "Frames=1-3",
              "-p", f"OutputDir={out}", "-p", f"AddonDir={ROOT}", "-p", f"Python={PYTHONS[0]}",
              "-p", "FramesPerTask=2"]
    code, log = openjd("run", RENDER_TEMPLATE, *params)
    assert code == 0, log[-3000:]
    assert "Chunks run: 2" in log                                  # 3 frames in tasks of 2
    names = sorted(p.name for p in out.iterdir())
    assert names == [f"Cornell_Box_000{f}.{ext}" for f in (1, 2, 3) for ext in ("exr", "png")]
    for frame in (1, 2, 3):
        assert f"ssdo: frame {frame}: wrote" in log and " s (check " in log   # per-frame timings
    # The same frames from the command line give the same layers, bit for bit.
    completed = subprocess.run([PYTHONS[0], "-m", "ssdo_blender", "render", "sample_blends/cornell_box.blend",
                                "--out", str(direct), "--frames", "1-3"], cwd=ROOT, capture_output=True, text=True,
                               timeout=900)
    assert completed.returncode == 0, completed.stderr[-2000:]
    for frame in (1, 2, 3):
        farm, cli = layers(out / f"Cornell_Box_000{frame}.exr"), layers(direct / f"Cornell_Box_000{frame}.exr")
        assert farm.keys() == cli.keys() and all(np.array_equal(farm[k], cli[k]) for k in farm)
    # A re-run does no work: every frame is complete.
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    code, log = openjd("run", RENDER_TEMPLATE, *params)
    assert code == 0 and log.count("complete already, skipped") == 3, log[-3000:]
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps
    # A broken scene path fails the task, with the reason in the log.
    broken = [p if not p.startswith("SceneFile=") else f"SceneFile={tmp_path / 'missing.blend'}" for p in params]
    code, log = openjd("run", RENDER_TEMPLATE, *broken)
    assert code != 0
    assert "ssdo: error: scene file" in log and "does not exist" in log


def test_passes_template_lights_the_bundled_pass_exr(tmp_path):
    out = tmp_path / "lit"
    code, log = openjd("run", PASSES_TEMPLATE, "-p", f"InputPattern={ROOT / 'sample_blends' / 'cornell_passes.exr'}",
                       "-p", "Frames=1", "-p", f"OutputDir={out}", "-p", f"AddonDir={ROOT}",
                       "-p", f"Python={sys.executable}")
    assert code == 0, log[-3000:]
    assert sorted(p.name for p in out.iterdir()) == ["cornell_passes_ssdo.exr", "cornell_passes_ssdo.png"]
    lit = layers(out / "cornell_passes_ssdo.exr")
    assert "ViewLayer.SSDO Lit.R" in lit and lit["ViewLayer.SSDO Lit.R"].max() > 0
    assert "ssdo: frame 1: wrote" in log


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory):
    """A Python with nothing installed: a farm worker's `python3` without the packages."""
    folder = tmp_path_factory.mktemp("bare") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    python = folder / "bin" / "python"
    assert subprocess.run([str(python), "-c", "import numpy"], capture_output=True).returncode != 0
    return python


@pytest.mark.parametrize("template, needs", [(RENDER_TEMPLATE, "numpy, OpenImageIO, bpy"),
                                             (PASSES_TEMPLATE, "numpy, OpenImageIO")], ids=lambda p: getattr(p, "name", p))
def test_a_python_without_the_packages_stops_the_job_before_its_first_frame(tmp_path, bare_python, template, needs):
    out = tmp_path / "out"
    first = ["-p", f"SceneFile={ROOT / 'sample_blends' / 'cornell_box.blend'}"] if template == RENDER_TEMPLATE else \
        ["-p", f"InputPattern={ROOT / 'sample_blends' / 'cornell_passes.exr'}"]
    code, log = openjd("run", template, *first, "-p", "Frames=1", "-p", f"OutputDir={out}", "-p", f"AddonDir={ROOT}",
                       "-p", f"Python={bare_python}")
    assert code != 0 and "Chunks run: 0" in log, log[-3000:]
    errors = [line.split("\t")[-1] for line in log.splitlines() if "ssdo: error:" in line]
    assert len(errors) == 1, log[-3000:]
    assert f"{bare_python} (Python " in errors[0] and f"has no {needs}" in errors[0], errors[0]
    assert f"{bare_python} -m pip install numpy openimageio" in errors[0]
    assert "Traceback" not in log and "ModuleNotFoundError" not in log
    assert not out.exists()


def test_a_python_that_is_not_there_is_named(tmp_path):
    code, log = openjd("run", PASSES_TEMPLATE, "-p", f"InputPattern={ROOT / 'sample_blends' / 'cornell_passes.exr'}",
                       "-p", "Frames=1", "-p", f"OutputDir={tmp_path / 'out'}", "-p", f"AddonDir={ROOT}",
                       "-p", "Python=/nowhere/python3")
    assert code != 0 and "Chunks run: 0" in log
    assert "ssdo: error: Python /nowhere/python3 is not on this worker" in log
