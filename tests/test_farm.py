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
def test_render_template_lights_a_shot_in_steps_with_the_bits_of_one_run_and_fails_clearly(tmp_path):
    """A camera move with a crate sliding past a green wall (moving_crate.blend, 3 of its frames at
    96x54): Trace in tasks of 2 frames, Finish once all are traced, Clean; the same bits as one
    `render --frames` run, and the moving crate keeps its own frame's light."""
    out, direct, alone = tmp_path / "farm", tmp_path / "direct", tmp_path / "alone"
    scene = _small_copy(tmp_path, "moving_crate", 96, 54)
    params = ["-p", f"SceneFile={scene}", "-p", "Frames=1-3", "-p", f"OutputDir={out}", "-p", f"AddonDir={ROOT}",
              "-p", f"Python={PYTHONS[0]}", "-p", "FramesPerTask=2", "-p", "ExrPasses=true"]
    code, log = openjd("run", RENDER_TEMPLATE, *params)
    assert code == 0, log[-3000:]
    assert [step for step in ("Trace", "Finish", "Clean") if f"Running step '{step}'" in log] == \
        ["Trace", "Finish", "Clean"]
    assert "Chunks run: 5" in log                    # 2 chunks traced, 2 finished, 1 clean
    names = sorted(p.name for p in out.iterdir())      # the records are gone with Clean
    assert names == [f"Moving_Crate_000{f}.{ext}" for f in (1, 2, 3) for ext in ("exr", "png")]
    for frame in (1, 2, 3):
        assert f"ssdo: frame {frame}: wrote" in log and " s (check " in log and "shot: blended with 2" in log
    for target, extra in ((direct, []), (alone, ["--shot-window", "0"])):
        completed = subprocess.run([PYTHONS[0], "-m", "ssdo_blender", "render", str(scene), "--out", str(target),
                                    "--frames", "1-3", "--exr-passes", *extra], cwd=ROOT, capture_output=True,
                                   text=True, timeout=900)
        assert completed.returncode == 0, completed.stderr[-2000:]
    for frame in (1, 2, 3):
        farm, cli = layers(out / f"Moving_Crate_000{frame}.exr"), layers(direct / f"Moving_Crate_000{frame}.exr")
        assert farm.keys() == cli.keys() and all(np.array_equal(farm[k], cli[k]) for k in farm)
    # the crate slides: its pixels keep their own frame's light, the still room took its neighbours'
    shot_exr, alone_exr = out / "Moving_Crate_0002.exr", alone / "Moving_Crate_0002.exr"
    crate = _crate_pixels(shot_exr)
    assert crate.sum() > 50
    shot, single = _indirect(shot_exr), _indirect(alone_exr)
    np.testing.assert_array_equal(shot[crate], single[crate])
    room = (_colour(shot_exr).max(axis=-1) > 0) & ~crate
    assert np.abs(shot[room] - single[room]).mean() > 1e-4 * single[room].mean()
    # A re-run does no work: every frame is complete.
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    code, log = openjd("run", RENDER_TEMPLATE, *params)
    assert code == 0 and log.count("complete already, skipped") == 3 and "rendered and lit" not in log, log[-3000:]
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps
    # A broken scene path fails the task, with the reason in the log.
    broken = [p if not p.startswith("SceneFile=") else f"SceneFile={tmp_path / 'missing.blend'}" for p in params]
    code, log = openjd("run", RENDER_TEMPLATE, *broken)
    assert code != 0
    assert "ssdo: error: scene file" in log and "does not exist" in log


def _small_copy(tmp_path, name, width, height):
    """A copy of a sample scene at a test's size (a Blender run of its own)."""
    target = tmp_path / f"{name}.blend"
    script = (f"import bpy; bpy.ops.wm.open_mainfile(filepath={str(ROOT / 'sample_blends' / f'{name}.blend')!r}); "
              f"s = bpy.context.scene; s.render.resolution_x, s.render.resolution_y = {width}, {height}; "
              f"bpy.ops.wm.save_as_mainfile(filepath={str(target)!r}, copy=True); import os; os._exit(0)")
    completed = subprocess.run([PYTHONS[0], "-c", script], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0 and target.is_file(), completed.stderr[-2000:]
    return target


def _channels(path, stem, channels):
    from ssdo_addon.files import exr_io

    exr = exr_io.open_exr(path)
    try:
        return np.stack([exr.read(f"ViewLayer.{stem}.{c}") for c in channels], axis=-1)
    finally:
        exr.close()


_indirect = lambda path: _channels(path, "SSDO Indirect", "RGB")
def _colour(path):
    from ssdo_addon.files.passes import load_passes

    return load_passes(path, frame=False).diffuse_color


def _crate_pixels(path):
    """The crate's pixels: its colour (0.8, 0.8, 0.78) is the only one with less blue than red."""
    colour = _colour(path)
    return (colour[..., 0] > 0.76) & (colour[..., 2] < 0.99 * colour[..., 0])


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
