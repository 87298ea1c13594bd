"""Blender's own EXRs carry no camera: `python -m ssdo_blender camera SCENE.blend` writes the one
`passes --camera` reads (a .blend given to `passes` itself gets one line pointing there). In real
bpy, for every Blender Python (SSDO_BLENDER_PYTHONS)."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import ssdo_layers
from test_blender import PYTHONS, ROOT

from ssdo_addon import Camera

pytestmark = pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")

# Plain bpy, no add-on: the sample scene's passes as a user renders them, at 32x24.
RENDER_PASSES = """
import bpy, os, shutil, sys
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
scene = bpy.context.scene
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 24, 100
scene.render.engine = "CYCLES"
scene.cycles.samples, scene.cycles.device = 1, "CPU"
layer = bpy.context.view_layer
for name in ("use_pass_position", "use_pass_normal", "use_pass_z", "use_pass_diffuse_color",
             "use_pass_diffuse_direct"):
    setattr(layer, name, True)
settings = scene.render.image_settings
if hasattr(settings, "media_type"):
    settings.media_type = "MULTI_LAYER_IMAGE"
settings.file_format = "OPEN_EXR_MULTILAYER"
if len(sys.argv) > 4:          # a render border cropped to itself: the image is the border's window
    scene.render.use_border = scene.render.use_crop_to_border = True
    scene.render.border_min_x, scene.render.border_max_x = 0.25, 0.8
    scene.render.border_min_y, scene.render.border_max_y = 0.2, 0.7
scene.render.filepath = sys.argv[2]
bpy.ops.render.render(write_still=True)
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[3], copy=True)
shutil.rmtree(bpy.app.tempdir, ignore_errors=True)
sys.stdout.flush()
os._exit(0)
"""


def ssdo(python, *arguments, temp):
    module = "ssdo_blender" if arguments[0] == "camera" else "ssdo_addon"
    completed = subprocess.run([python, "-m", module, *map(str, arguments)], cwd=ROOT, capture_output=True,
                               text=True, timeout=300, env=dict(os.environ, TMPDIR=str(temp)))
    return completed.returncode, completed.stderr


layers = ssdo_layers


@pytest.fixture(params=PYTHONS or [None], ids=lambda p: Path(p).parent.parent.name if p else "none")
def rendered(request, tmp_path):
    """(python, passes.exr, scene.blend at 32x24, an empty TMPDIR)"""
    python, temp = request.param, tmp_path / "temp"
    temp.mkdir()
    passes, blend = tmp_path / "passes.exr", tmp_path / "scene.blend"
    subprocess.run([python, "-c", RENDER_PASSES, str(ROOT / "sample_blends" / "cornell_box.blend"), str(passes),
                    str(blend)], check=True, capture_output=True, timeout=300, env=dict(os.environ, TMPDIR=str(temp)))
    return python, passes, blend, temp


def test_blenders_own_exr_is_lit_with_the_camera_of_its_scene(rendered, tmp_path):
    python, passes, blend, temp = rendered
    blend_before = blend.read_bytes()
    code, err = ssdo(python, "passes", passes, "-o", tmp_path / "x.exr", temp=temp)
    assert code == 2 and "no worldToCamera/worldToNDC" in err                   # why the command exists
    camera = tmp_path / "camera.json"
    code, err = ssdo(python, "camera", blend, "-o", camera, temp=temp)
    assert code == 0, err[-2000:]
    assert err.strip().splitlines() == [f"ssdo: wrote {camera} (scene 'Cornell Box', camera 'Camera', frame 1, 32x24)"]
    assert (Camera.from_json(camera).width, Camera.from_json(camera).height) == (32, 24)
    assert json.loads(camera.read_text())["type"] == "PERSP"
    code, err = ssdo(python, "passes", passes, "-o", tmp_path / "lit.exr", "--camera", camera, "--ao-layer",
                     temp=temp)
    assert code == 0, err[-2000:]
    # a .blend given to the bpy-free passes: one line pointing at the camera command
    code, err = ssdo(python, "passes", passes, "-o", tmp_path / "direct.exr", "--camera", blend, temp=temp)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "python -m ssdo_blender camera" in lines[0], err
    assert not (tmp_path / "direct.exr").exists()
    assert "Traceback" not in err and "Read blend" not in err
    lit = layers(tmp_path / "lit.exr")
    assert lit["ViewLayer.SSDO AO.X"].min() < 0.9
    assert blend.read_bytes() == blend_before and list(temp.iterdir()) == []


def test_the_camera_command_refuses_careless_input_in_one_line(rendered, tmp_path):
    python, passes, blend, temp = rendered
    (tmp_path / "a_file").write_text("")
    for arguments, message in (([passes, "-o", tmp_path / "c.json"], "is not a .blend file"),
                               ([blend, "-o", tmp_path / "c.txt"], "must be a .json file"),
                               ([blend, "-o", tmp_path / "c.json", "--frame", "abc"], "expected an integer"),
                               ([blend, "-o", tmp_path / "a_file" / "c.json"], "is a file"),
                               ([tmp_path / "missing.blend", "-o", tmp_path / "c.json"], "does not exist")):
        code, err = ssdo(python, "camera", *arguments, temp=temp)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("ssdo: error:") and message in lines[0], err
    assert not (tmp_path / "c.json").exists() and list(temp.iterdir()) == []


def test_a_scene_without_a_camera_is_one_line(rendered, tmp_path):
    python, _, blend, temp = rendered
    no_camera = tmp_path / "no_camera.blend"
    script = ("import bpy, os, shutil, sys; bpy.ops.wm.open_mainfile(filepath=sys.argv[1]); "
              "bpy.data.objects.remove(bpy.context.scene.camera); bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2]); "
              "shutil.rmtree(bpy.app.tempdir, ignore_errors=True); os._exit(0)")
    subprocess.run([python, "-c", script, str(blend), str(no_camera)], check=True, capture_output=True, timeout=300,
                   env=dict(os.environ, TMPDIR=str(temp)))
    code, err = ssdo(python, "camera", no_camera, "-o", tmp_path / "c.json", temp=temp)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "has no active camera" in lines[0], err
    assert not (tmp_path / "c.json").exists() and list(temp.iterdir()) == []


@pytest.mark.parametrize("python", PYTHONS or [None], ids=lambda p: Path(p).parent.parent.name if p else "none")
def test_a_render_cropped_to_its_border_is_lit_with_the_camera_of_its_window(python, tmp_path):
    """The camera command writes the camera of the image the scene renders: with a border cropped
    to itself, the border's window (17x12 of 32x24), whose rays meet the EXR's positions."""
    temp = tmp_path / "temp"
    temp.mkdir()
    passes, blend = tmp_path / "passes.exr", tmp_path / "scene.blend"
    subprocess.run([python, "-c", RENDER_PASSES, str(ROOT / "sample_blends" / "cornell_box.blend"), str(passes),
                    str(blend), "crop"], check=True, capture_output=True, timeout=300,
                   env=dict(os.environ, TMPDIR=str(temp)))
    camera = tmp_path / "camera.json"
    code, err = ssdo(python, "camera", blend, "-o", camera, temp=temp)
    assert code == 0 and err.strip().endswith("17x12)"), err[-2000:]
    code, err = ssdo(python, "passes", passes, "-o", tmp_path / "lit.exr", "--camera", camera, "--ao-layer",
                     temp=temp)
    assert code == 0, err[-2000:]
    from ssdo_addon.files.passes import load_passes

    rendered, window = load_passes(passes), Camera.from_json(camera)
    rows, _ = window.relative_transforms()
    q = np.einsum("ij,hwj->hwi", rows[:, :3], rendered.position.astype(np.float64) - window.origin_world) + rows[:, 3]
    cols, lines = np.meshgrid(np.arange(17) + 0.5, np.arange(12) + 0.5)
    miss = np.maximum(np.abs(q[..., 0] / q[..., 2] - cols), np.abs(q[..., 1] / q[..., 2] - lines))
    assert rendered.position.shape == (12, 17, 3) and miss[rendered.mask].max() < 0.01
    assert layers(tmp_path / "lit.exr")["ViewLayer.SSDO AO.X"].min() < 0.9
