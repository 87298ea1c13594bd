"""Nothing lost, nothing hangs: every careless use of the two commands gets one line and exit code 2,
before any work, and leaves every input, every unrelated file and the temp directory as it was."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import wall_scene
from test_blender import PYTHONS, ROOT
from test_cli import write_blender_4x

from ssdo_addon import SSDOInputError
from ssdo_addon.commands.cli import main
from ssdo_addon.files import exr_io


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A folder with a pass EXR, an unrelated EXR and a camera; TMPDIR pointed at an empty folder."""
    camera, scene = wall_scene(32, 24, wall_color=(0.8, 0.2, 0.1))
    albedo = np.where(scene.mask[..., None], np.float32([0.8, 0.3, 0.2]), 0).astype(np.float32)
    direct = np.repeat(scene.mask[..., None].astype(np.float32), 3, axis=-1)
    layers = {"Position": scene.position, "Normal": scene.normal, "Diffuse Color": albedo, "Diffuse Direct": direct,
              "Depth": np.where(scene.mask, 4.0, 1e10).astype(np.float32)[..., None]}
    write_blender_4x(tmp_path / "in.exr", camera, layers)
    write_blender_4x(tmp_path / "other.exr", camera, {"Position": scene.position, "Normal": scene.normal})
    (tmp_path / "camera_bad.json").write_text("{not json")
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "a_folder").mkdir()
    (tmp_path / "a_file").write_text("")
    (tmp_path / "picture.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)
    data = (tmp_path / "in.exr").read_bytes()
    (tmp_path / "truncated.exr").write_bytes(data[:len(data) // 2])
    write_blender_4x(tmp_path / "no_normal.exr", camera, {"Position": scene.position})
    sky = np.random.default_rng(0).random((128, 256, 3), dtype=np.float32)   # noise: ZIP cannot shrink it
    exr_io.write_layers(tmp_path / "sky.exr", {"Sky": sky}, layer_prefix="")
    data = (tmp_path / "sky.exr").read_bytes()
    (tmp_path / "sky_truncated.exr").write_bytes(data[:len(data) // 2])
    exr_io.write_layers(tmp_path / "sky_square.exr", {"Sky": sky[:, :128]}, layer_prefix="")
    os.symlink(tmp_path / "in.exr", tmp_path / "link.exr")
    os.link(tmp_path / "in.exr", tmp_path / "hard.exr")
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


PASSES_CASES = [
    # (arguments after `passes`, what the one line must say)
    (["in.exr", "-o", "out.exr", "--preview", "in.exr"], "--preview in.exr"),
    (["in.exr", "-o", "out.exr", "--preview", "other.exr"], "--preview other.exr"),
    (["in.exr", "-o", "x.exr", "--preview", "x.exr"], "--preview x.exr"),
    (["in.exr", "-o", "out.png"], "must be a .exr file"),
    (["in.exr", "-o", "a_folder"], "is a folder"),
    (["in.exr", "-o", "out.exr", "--preview", "notes.txt"], "--preview notes.txt"),
    (["in.exr", "-o", "out.exr", "--preview", "out.png", "--world-color", "1,2"], "three numbers"),
    (["in.exr", "-o", "out.exr", "--direct-without-world", "--world-color", "-1,-1,-1"], "non-negative"),
    (["truncated.exr", "-o", "out.exr"], "damaged or truncated"),
    (["picture.png", "-o", "out.exr"], "not an OpenEXR file"),
    (["a_folder", "-o", "out.exr"], "is a folder"),
    (["", "-o", "out.exr"], "argument input: is empty"),
    (["in.exr", "-o", ""], "argument -o/--output: is empty"),
    (["missing.exr", "-o", "out.exr"], "does not exist"),
    (["no_normal.exr", "-o", "out.exr"], "no Normal pass"),
    (["in.exr", "-o", "out.exr", "--samples", "0"], "got 0"),
    (["in.exr", "-o", "out.exr", "--radius", "-1"], "got -1"),
    (["in.exr", "-o", "out.exr", "--radius", "abc"], "expected a number, got 'abc'"),
    (["in.exr", "-o", "out.exr", "--camera", "camera_bad.json"], "camera"),
    (["in.exr", "-o", "in.exr"], "would overwrite the input"),
    (["in.exr", "-o", "./in.exr"], "would overwrite the input"),
    (["in.exr", "-o", "link.exr"], "would overwrite the input"),
    (["in.exr", "-o", "hard.exr"], "would overwrite the input"),
    (["link.exr", "-o", "hard.exr"], "would overwrite the input"),
    (["in.exr", "-o", "a_file/out.exr"], "is a file"),
    (["in.exr", "-o", "out.exr", "--mode", "fast"], "invalid choice"),
    (["in.exr", "-o", "out.exr", "--resolution", "eighth"], "invalid choice"),
    (["in.exr", "-o", "out.exr", "--smoothing", "9"], "smoothing must be an integer from 0 to 5, got 9"),
    (["in.exr", "-o", "out.exr", "--camera", "other.exr"], "camera file other.exr is an OpenEXR image"),
    (["in.exr", "-o", "out.exr", "--camera", "picture.png"], "camera file picture.png is not a text file"),
    # a world map is checked whether or not it is used (here the render's Diffuse Direct holds the world)
    (["in.exr", "-o", "out.exr", "--world-map", "sky_truncated.exr"], "sky_truncated.exr is damaged or truncated"),
    (["in.exr", "-o", "out.exr", "--world-map", "no_normal.exr"], "no_normal.exr has no R, G, B channels"),
    (["in.exr", "-o", "out.exr", "--world-map", "in.exr"], "in.exr holds several RGB layers"),
    (["in.exr", "-o", "out.exr", "--world-map", "camera_bad.json"], "camera_bad.json is not an image"),
    (["in.exr", "-o", "out.exr", "--world-map", "sky_square.exr"], "is 128x128 pixels"),
    (["in.exr", "-o", "out.exr", "--direct-without-world", "--world-map", "sky_truncated.exr"], "damaged"),
]


@pytest.mark.parametrize("arguments, message", PASSES_CASES, ids=[" ".join(c[0][2:]) or c[0][0] for c in PASSES_CASES])
def test_passes_refuses_careless_input_with_one_line(workdir, capfd, arguments, message):
    before = snapshot(workdir)
    assert main(["passes"] + arguments) == 2
    captured = capfd.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("ssdo: error:") and message in lines[0], lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert snapshot(workdir) == before        # inputs, unrelated files and the temp folder untouched


def _render(python, arguments, env_tmp, timeout=120):
    """Run `render` in a fresh Python; fails if it is still alive 60 s after printing its error."""
    env = dict(os.environ, TMPDIR=str(env_tmp))
    process = subprocess.Popen([python, "-m", "ssdo_blender", "render"] + arguments, cwd=ROOT, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    start = time.monotonic()
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
        pytest.fail(f"render still running after {time.monotonic() - start:.0f} s: {err[-2000:]}")
    return process.returncode, out, err


@pytest.fixture(scope="module")
def no_camera_blend(tmp_path_factory):
    if not PYTHONS:
        pytest.skip("no Python with bpy")
    path = tmp_path_factory.mktemp("blend") / "no_camera.blend"
    script = ("import bpy, os, sys; bpy.ops.wm.open_mainfile(filepath=sys.argv[1]); "
              "bpy.data.objects.remove(bpy.context.scene.camera); "
              "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2]); "
              "import shutil; shutil.rmtree(bpy.app.tempdir, ignore_errors=True); os._exit(0)")
    subprocess.run([PYTHONS[0], "-c", script, str(ROOT / "sample_blends" / "cornell_box.blend"), str(path)],
                   check=True, capture_output=True, timeout=300)
    return path


RENDER_CASES = [
    ("no camera", lambda w, b: [str(b), "--out", str(w / "out")], "has no active camera"),
    ("frames backwards", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"), "--frames", "5-3"],
     "ends before it starts"),
    ("frames garbage", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"), "--frames", "abc"],
     "got 'abc'"),
    ("frame beyond Blender's", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"),
                                             "--frames", "1,2147483648"], "2147483648 is beyond Blender's frames"),
    ("frames empty", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"), "--frames="],
     "--frames is empty"),
    ("negative radius", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"), "--radius", "-1"],
     "got -1"),
    ("zero samples", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"), "--samples", "0"],
     "got 0"),
    ("zero pass samples", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "out"),
                                        "--pass-samples", "0"], "pass samples"),
    ("out is a file", lambda w, b: ["sample_blends/cornell_box.blend", "--out", str(w / "a_file")], "is a file"),
    ("not a blend", lambda w, b: ["sample_blends/cornell_passes.exr", "--out", str(w / "out")], "not a .blend file"),
    ("missing blend", lambda w, b: ["nowhere.blend", "--out", str(w / "out")], "does not exist"),
]


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
@pytest.mark.parametrize("python", PYTHONS or [None], ids=lambda p: Path(p).parent.parent.name if p else "none")
@pytest.mark.parametrize("name, arguments, message", RENDER_CASES, ids=[c[0] for c in RENDER_CASES])
def test_render_refuses_careless_input_exits_and_leaves_no_litter(tmp_path, no_camera_blend, python, name,
                                                                  arguments, message):
    (tmp_path / "a_file").write_text("keep me")
    temp = tmp_path / "temp"
    temp.mkdir()
    blend_before = no_camera_blend.read_bytes()
    code, out, err = _render(python, arguments(tmp_path, no_camera_blend), temp)
    lines = [line for line in err.strip().splitlines()]
    assert code == 2, err[-2000:]
    assert len(lines) == 1 and lines[0].startswith("ssdo: error:") and message in lines[0], err[-2000:]
    assert "Traceback" not in out + err
    assert list(temp.iterdir()) == []
    assert (tmp_path / "a_file").read_text() == "keep me"
    assert not (tmp_path / "out").exists()
    assert no_camera_blend.read_bytes() == blend_before


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
def test_render_interrupted_mid_frame_exits_130_and_leaves_no_litter(tmp_path, signum):
    temp = tmp_path / "temp"
    temp.mkdir()
    process = subprocess.Popen([PYTHONS[0], "-m", "ssdo_blender", "render", "sample_blends/cornell_box.blend",
                                "--out", str(tmp_path / "out"), "--frames", "1-3"], cwd=ROOT,
                               env=dict(os.environ, TMPDIR=str(temp)), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any(temp.glob("blender_*/ssdo_passes_*")):       # the pass render began (in Blender's folder)
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    process.send_signal(signum)
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("render still running 60 s after it was interrupted")
    assert process.returncode == 130, err[-2000:]
    assert err.strip().splitlines() == ["ssdo: interrupted; frames finished so far are complete, "
                                        "no partial file was left"]
    assert list(temp.iterdir()) == []


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
@pytest.mark.parametrize("python", PYTHONS or [None], ids=lambda p: Path(p).parent.parent.name if p else "none")
@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGINT, signal.SIGINT)], ids=["kill", "ctrl-c-twice"])
def test_a_kill_or_a_second_ctrl_c_ends_a_long_pass_render_at_once(tmp_path, python, signals):
    """A pass render that would take minutes (4096 samples): Blender runs no Python until it ends,
    so the job's safe points are far away; a farm's SIGTERM, or Ctrl-C twice, still ends it within
    seconds, with exit code 130, one line and nothing left behind."""
    temp = tmp_path / "temp"
    temp.mkdir()
    process = subprocess.Popen([python, "-m", "ssdo_blender", "render", "sample_blends/cornell_box.blend",
                                "--out", str(tmp_path / "out"), "--pass-samples", "4096", "--no-denoise-passes"],
                               cwd=ROOT, env=dict(os.environ, TMPDIR=str(temp)), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not any(temp.glob("blender_*/ssdo_passes_*")):       # the pass render began (in Blender's folder)
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.1)
    time.sleep(1.0)                                            # inside Cycles' sampling now
    start = time.monotonic()
    for signum in signals:
        process.send_signal(signum)
        time.sleep(0.3)
    try:
        _, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("the render still ran 30 s after it was stopped")
    assert time.monotonic() - start < 10
    assert process.returncode == 130, err[-2000:]
    assert err.strip().splitlines() == ["ssdo: interrupted; frames finished so far are complete, "
                                        "no partial file was left"]
    assert list(temp.iterdir()) == []
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_an_8_bit_world_map_is_decoded_from_srgb_with_a_note(workdir, capfd):
    import OpenImageIO as oiio

    pixels = np.full((8, 16, 3), 188, np.uint8)              # sRGB 188/255 is linear 0.5
    spec = oiio.ImageSpec(16, 8, 3, "uint8")
    out = oiio.ImageOutput.create("sky.png")
    assert out.open("sky.png", spec) and out.write_image(pixels)
    out.close()
    assert main(["passes", "in.exr", "-o", "out.exr", "--direct-without-world", "--world-map", "sky.png",
                 "--bounce", "0", "--radius", "0.5"]) == 0     # a short radius: the far floor is open
    assert "decoded from sRGB to linear" in capfd.readouterr().err
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(workdir / "out.exr")
    direct = exr.read("ViewLayer.SSDO Direct.R")
    exr.close()
    assert abs(float(direct.max()) - 0.5) < 0.05          # an open patch sees the linear sky, not 0.74


def _session_processes(session_id: int) -> list[int]:
    """Processes still alive in a session (a worker the interrupted command left behind)."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session_id and fields[0] != "Z":
            alive.append(int(stat.parent.name))
    return alive


@pytest.fixture
def big_passes(tmp_path):
    """A 640x480 frame that takes seconds at full resolution and 16 slices on two cores."""
    camera, scene = wall_scene(640, 480, wall_color=(0.8, 0.2, 0.1))
    albedo = np.where(scene.mask[..., None], np.float32([0.8, 0.3, 0.2]), 0).astype(np.float32)
    direct = np.repeat(scene.mask[..., None].astype(np.float32), 3, axis=-1)
    write_blender_4x(tmp_path / "in.exr", camera, {"Position": scene.position, "Normal": scene.normal,
                                                   "Diffuse Color": albedo, "Diffuse Direct": direct})
    return tmp_path / "in.exr"


@pytest.mark.skipif(not hasattr(os, "fork"), reason="workers are forked only where fork exists")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "kill"])
@pytest.mark.parametrize("to", ["group", "parent"])
def test_passes_interrupted_while_lighting_says_one_line_and_leaves_nothing(tmp_path, big_passes, signum, to):
    """Ctrl-C reaches the whole process group (the forked workers too), a farm's kill the parent
    alone: either way no worker prints a traceback or outlives the command."""
    temp = tmp_path / "temp"
    temp.mkdir()
    before = snapshot(tmp_path)
    process = subprocess.Popen([sys.executable, "-m", "ssdo_addon", "passes", str(big_passes), "-o",
                                str(tmp_path / "out.exr"), "--resolution", "full", "--samples", "16",
                                "--threads", "3"], cwd=ROOT, env=dict(os.environ, TMPDIR=str(temp)),
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = []
    while not any("lighting" in line for line in lines):     # the workers are running
        line = process.stderr.readline()
        assert line, f"passes ended before it was interrupted: {''.join(lines)}"
        lines.append(line)
    time.sleep(0.5)
    (os.killpg if to == "group" else os.kill)(process.pid, signum)
    try:
        rest = process.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("passes still running 60 s after it was interrupted")
    err = "".join(lines) + rest
    assert process.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert [line for line in err.splitlines() if "lighting" not in line] == \
        ["ssdo: interrupted; no partial file was left"], err
    assert _session_processes(process.pid) == []
    assert snapshot(tmp_path) == before                # no output, no temporary file, nothing in TMPDIR


def test_an_unused_world_map_is_checked_and_said_to_be_unused(workdir, capfd):
    assert main(["passes", "in.exr", "-o", "out.exr", "--world-map", "sky.exr"]) == 0
    err = capfd.readouterr().err
    assert err.count("--world-map sky.exr is not used") == 1, err


def test_render_in_a_python_without_bpy_names_the_python_and_the_pip_command(tmp_path):
    """bpy made unimportable (sys.modules['bpy'] = None is how Python marks a module as absent)."""
    script = ("import sys; sys.modules['bpy'] = None; from ssdo_blender.commands.main import main; "
              "sys.exit(main(sys.argv[1:]))")
    completed = subprocess.run([sys.executable, "-c", script, "render", "sample_blends/cornell_box.blend", "--out",
                                str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    lines = completed.stderr.strip().splitlines()
    assert completed.returncode == 2 and len(lines) == 1, completed.stderr
    assert lines[0].startswith(f"ssdo: error: {sys.executable} (Python ") and "has no bpy" in lines[0]
    assert f"{sys.executable} -m pip install bpy" in lines[0]
    assert not (tmp_path / "out").exists()


def _bare_python(folder: Path) -> Path:
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    return folder / "bin" / "python"


def test_the_requirements_check_runs_where_numpy_is_missing(tmp_path):
    python = _bare_python(tmp_path / "venv")
    completed = subprocess.run([str(python), "ssdo_addon/commands/requirements.py", "numpy", "OpenImageIO"], cwd=ROOT,
                               capture_output=True, text=True, timeout=60)
    assert completed.returncode == 2 and "Traceback" not in completed.stderr
    assert completed.stderr.strip().splitlines() == [
        f"ssdo: error: {python} (Python {'.'.join(map(str, sys.version_info[:3]))}) has no numpy, OpenImageIO, "
        f"which SSDO for Blender needs; install with `{python} -m pip install numpy openimageio`, or run a Python "
        "that has them (the project's .venv/bin/python)"]


def test_python_m_ssdo_addon_without_numpy_says_so_in_one_line(tmp_path):
    python = _bare_python(tmp_path / "venv")
    completed = subprocess.run([str(python), "-m", "ssdo_addon", "passes", "in.exr", "-o", "out.exr"], cwd=ROOT,
                               capture_output=True, text=True, timeout=60)
    lines = completed.stderr.strip().splitlines()
    assert completed.returncode == 2 and len(lines) == 1, completed.stderr
    assert lines[0].startswith(f"ssdo: error: {python} (Python ") and "-m pip install numpy openimageio" in lines[0]


@pytest.mark.skipif(not PYTHONS, reason="no Python with bpy (pip install bpy)")
def test_render_refuses_a_million_frames_of_a_short_scene_before_the_first_frame(tmp_path):
    temp = tmp_path / "temp"
    temp.mkdir()
    code, out, err = _render(PYTHONS[0], ["sample_blends/cornell_box.blend", "--out", str(tmp_path / "out"),
                                          "--frames", "1-1000000"], temp, timeout=30)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err[-2000:]
    assert lines[0].startswith("ssdo: error: --frames asks for 1000000 frames") and "outside scene" in lines[0]
    assert not (tmp_path / "out").exists() and list(temp.iterdir()) == []


def test_passes_with_a_blend_camera_points_at_the_camera_command(tmp_path):
    """The bpy-free passes never opens a .blend: one line saying how to get its camera."""
    script = ("import sys; sys.modules['bpy'] = None; from ssdo_addon.commands.cli import main; "
              "sys.exit(main(sys.argv[1:]))")
    completed = subprocess.run([sys.executable, "-c", script, "passes", "sample_blends/cornell_passes.exr", "-o",
                                str(tmp_path / "out.exr"), "--camera", "sample_blends/cornell_box.blend"], cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
    lines = completed.stderr.strip().splitlines()
    assert completed.returncode == 2 and len(lines) == 1, completed.stderr
    assert "python -m ssdo_blender camera sample_blends/cornell_box.blend -o camera.json" in lines[0], lines[0]
    assert not (tmp_path / "out.exr").exists()


@pytest.mark.parametrize("command", [["passes"], ["render"], ["camera"], []])
def test_every_help_is_shown_whole(command):
    """--help of each command of both entry points prints and exits 0: argparse %-formats help
    texts, and a declared option's "25 %" once made `render --help` a traceback."""
    entry = "ssdo_addon" if command == ["passes"] else "ssdo_blender"
    completed = subprocess.run([sys.executable, "-m", entry] + command + ["--help"], cwd=ROOT, capture_output=True,
                               text=True, timeout=120)
    assert completed.returncode == 0 and not completed.stderr, completed.stderr
    assert "usage:" in completed.stdout
    if command == ["render"]:
        assert "render a 25 % context view" in " ".join(completed.stdout.split())      # the % kept


def test_camera_of_a_frame_blender_cannot_have_is_one_line_before_blender_opens(tmp_path):
    completed = subprocess.run([sys.executable, "-m", "ssdo_blender", "camera", "sample_blends/cornell_box.blend",
                                "-o", str(tmp_path / "camera.json"), "--frame", "2147483648"], cwd=ROOT,
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2, completed.stderr
    assert completed.stderr.strip().splitlines() == [
        "ssdo: error: --frame 2147483648 is beyond Blender's frames (-1048574..1048574)"]
    assert list(tmp_path.iterdir()) == []


def test_a_frame_whose_lighting_cannot_fit_is_refused_with_its_size_and_memory():
    """The check Render SSDO, the render command and Apply on Render make before any render: a
    frame at 10000 % of 1080p needs terabytes; 4K fits a machine with 2 GB free."""
    from ssdo_addon.base.memory import check_frame_fits, lighting_memory

    with pytest.raises(SSDOInputError, match=r"the frame is 192000x108000: lighting it takes about 3\.4 TB of "
                                             r"memory and this machine has 16\.0 GB free"):
        check_frame_fits(192000, 108000, available=16 * 10 ** 9)
    check_frame_fits(3840, 2160, available=2 * 10 ** 9)
    assert lighting_memory(1920, 1080, context_cells=720 * 406) > lighting_memory(1920, 1080)
