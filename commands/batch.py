"""`python -m ssdo_blender render SCENE.blend --out DIR`: the pipeline over frames, headless.

The command line checks what the user typed before Blender starts, then calls `main`, which
opens the scene, renders and lights each frame, and always cleans up after itself: the cached
passes, Blender's own temporary folder, and the scene file is never saved. Each frame gets
DIR/<scene>_<frame>.exr (SSDO layers, the finished frame SSDO Combined, camera; the passes with --exr-passes) and a PNG
of the finished frame through the scene's view transform.
"""

import os
import sys
import time

import bpy

from ssdo_addon import SSDOInputError
from ssdo_addon.commands.exits import EXIT_INPUT_ERROR, exit_code
from ssdo_addon.config import frame_range

from ..pipeline import console, scene_inputs
from ..pipeline.run import SSDORun, clear_cache
from ..properties import set_from_command

INTERRUPTED = "interrupted; frames finished so far are complete, no partial file was left"


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def frame_outputs(out_dir, scene_name, frame) -> tuple[str, str]:
    """The EXR and PNG of one frame. Both are written atomically, the EXR first: a frame whose
    PNG exists is complete."""
    path = os.path.join(out_dir, f"{bpy.path.clean_name(scene_name)}_{frame:04d}.exr")
    return path, os.path.splitext(path)[0] + ".png"


def render_frames(blend_path, out_dir, frames=None, overrides=None, log=_log, skip_existing=False) -> list[str]:
    """Render and light `frames` (None: the current frame) of the .blend; returns the EXRs written.

    A frame that fails with an input error is reported in one line and the others still run
    (a farm task then fails as a whole, with every reason in its log); skip_existing leaves
    frames whose outputs are complete alone, so a re-run does only what is missing."""
    with console.engine_output():
        bpy.ops.wm.open_mainfile(filepath=str(blend_path), load_ui=False)
    scene = bpy.context.scene
    for name, value in (overrides or {}).items():
        if value is not None:
            set_from_command(scene.ssdo, name, value)
    scene.ssdo.kernel_settings()  # the scene's own settings too, before any render
    scene_inputs.check_camera(scene)
    frame_range.check_in_scene(frames, scene.frame_start, scene.frame_end, scene.name, warn=log)
    os.makedirs(out_dir, exist_ok=True)
    written, failed = [], []
    for frame in frames or [scene.frame_current]:
        path, preview = frame_outputs(out_dir, scene.name, frame)
        if skip_existing and os.path.isfile(path) and os.path.isfile(preview):
            log(f"ssdo: frame {frame}: complete already, skipped ({os.path.basename(path)})")
            continue
        start = time.perf_counter()
        console.raise_if_interrupted()
        try:
            scene.frame_set(frame)
            run = SSDORun(scene, bpy.context.view_layer, output_path=path,
                          report=lambda level, message: console.raise_if_interrupted())   # between stages
            run.run()              # writes the EXR, then the finished frame's PNG beside it
        except SSDOInputError as error:
            log(f"ssdo: error: frame {frame}: {error}")
            failed.append(frame)
            continue
        log(f"ssdo: frame {frame}: wrote {path} and {os.path.basename(preview)} in "
            f"{time.perf_counter() - start:.2f} s ({run.summary(paths=False)})")
        written.append(path)
    if failed:
        raise FramesFailed(failed)
    return written


class FramesFailed(Exception):
    """Some frames failed (each already reported in its own line)."""

    def __init__(self, frames):
        super().__init__(f"{len(frames)} frame(s) failed: {', '.join(map(str, frames))}")
        self.frames = frames


def main(blend_path, out_dir, frames, overrides, verbose=False, skip_existing=False) -> int:
    """The render command's exit code: 0 done, 2 the user's input, 130 interrupted, 1 a bug."""
    def work():
        try:
            render_frames(blend_path, out_dir, frames, overrides, skip_existing=skip_existing)
        except FramesFailed:         # each said in its own line already
            return EXIT_INPUT_ERROR

    try:
        with console.batch_output(verbose), console.stopped_at_once(out_dir, f"ssdo: {INTERRUPTED}"):
            return exit_code(work, log=_log, interrupted=INTERRUPTED)
    finally:
        clear_cache()
