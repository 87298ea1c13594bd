"""`python -m ssdo_blender render SCENE.blend --out DIR`: the pipeline over frames, headless.

The command line checks what the user typed before Blender starts, then calls `main`, which
opens the scene, renders and lights each frame, and always cleans up after itself: the cached
passes, Blender's own temporary folder, and the scene file is never saved. Each frame gets
DIR/<scene>_<frame>.exr (SSDO layers, the finished frame SSDO Combined, camera; the passes with --exr-passes) and a PNG
of the finished frame through the scene's view transform.
"""

import os
import shutil
import sys
import tempfile
import time

import bpy

from ssdo_addon import SSDOInputError
from ssdo_addon.commands.exits import EXIT_INPUT_ERROR, exit_code
from ssdo_addon.config import frame_range

from ..pipeline import console, scene_inputs
from ssdo_addon.shot.records import has_record
from ssdo_addon.shot.shot_path import window_of

from ..pipeline.run import STATE, SSDORun, clear_cache
from ..pipeline.shot import Records, finish, shot_key, trace
from ..properties import set_from_command

INTERRUPTED = "interrupted; frames finished so far are complete, no partial file was left"


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def frame_outputs(out_dir, scene_name, frame) -> tuple[str, str]:
    """The EXR and PNG of one frame. Both are written atomically, the EXR first: a frame whose
    PNG exists is complete."""
    path = os.path.join(out_dir, f"{bpy.path.clean_name(scene_name)}_{frame:04d}.exr")
    return path, os.path.splitext(path)[0] + ".png"


def render_frames(blend_path, out_dir, frames=None, overrides=None, log=_log, skip_existing=False, shot=None,
                  stage="all", records=None) -> list[str]:
    """Render and light `frames` (None: the current frame) of the .blend; returns the EXRs written.

    A frame that fails with an input error is reported in one line and the others still run
    (a farm task then fails as a whole, with every reason in its log); skip_existing leaves
    frames whose outputs are complete alone, so a re-run does only what is missing.

    Several frames are a shot (`shot`: all its frames, when `frames` is a farm task's part of
    it): with Shot Window above 0 each is finished with its window's light (pipeline/shot.py).
    stage "trace" renders and lights `frames` alone into `records` (a folder), "finish" finishes
    and writes them from there; "all" does both, here."""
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
    frames = frames or [scene.frame_current]
    shot = shot or frames
    if stage != "all" or (len(shot) > 1 and scene.ssdo.shot_window > 0):
        key = shot_key(blend_path, overrides)
        return _render_shot(scene, frames, shot, out_dir, log, skip_existing, stage, records, key)
    written, failed = [], []
    for frame in frames:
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


def _render_shot(scene, frames, shot, out_dir, log, skip_existing, stage, records_folder, key) -> list[str]:
    """The frames of a shot, each finished with its window's light (render_frames' stages)."""
    window = scene.ssdo.shot_window
    view_layer = bpy.context.view_layer
    records = Records(records_folder or tempfile.mkdtemp(prefix="shot_", dir=STATE.temp_folder()), key)
    report = lambda level, message: console.raise_if_interrupted()      # between stages
    complete = lambda frame: all(os.path.isfile(path) for path in frame_outputs(out_dir, scene.name, frame))
    if stage == "trace":
        for frame in frames:
            console.raise_if_interrupted()
            # needed while a frame of its window (itself included) is still to be written
            window_frames = [frame] + [other for _, other in window_of(shot, shot.index(frame), window)]
            if skip_existing and all(complete(other) for other in window_frames):
                continue
            if not has_record(records.folder, frame, key):
                records.save(_traced(scene, view_layer, frame, report, log))
        return []
    todo = [frame for frame in frames if not (skip_existing and complete(frame))]
    for frame in sorted(set(frames) - set(todo), key=shot.index):
        log(f"ssdo: frame {frame}: complete already, skipped ({os.path.basename(frame_outputs(out_dir, scene.name, frame)[0])})")
    traced: set = set()
    written, failed = [], []
    for frame in todo:
        console.raise_if_interrupted()
        index = shot.index(frame)
        if stage == "all":
            # this frame's window traced (each frame once, in shot order), the records no frame
            # still to finish needs dropped
            for other in shot[:index + window + 1]:
                if other not in traced and abs(shot.index(other) - index) <= window:
                    records.save(_traced(scene, view_layer, other, report, log))
                    traced.add(other)
            for other in [f for f in traced if shot.index(f) < index - window]:
                records.drop(other)
                traced.discard(other)
        start = time.perf_counter()
        record = records.load(frame)
        if record.lit is None:
            log(f"ssdo: error: frame {frame}: {record.extra['error']}")
            failed.append(frame)
            continue
        path, preview = frame_outputs(out_dir, scene.name, frame)
        summary = finish(scene, view_layer, record, records.neighbours(shot, frame, window), path)
        log(f"ssdo: frame {frame}: wrote {path} and {os.path.basename(preview)} in "
            f"{time.perf_counter() - start:.2f} s ({summary})")
        written.append(path)
    if stage == "all":
        shutil.rmtree(records.folder, ignore_errors=True)
    if failed:
        raise FramesFailed(failed)
    return written


def _traced(scene, view_layer, frame, report, log):
    start = time.perf_counter()
    record = trace(scene, view_layer, frame, report)
    if record.lit is not None:
        log(f"ssdo: frame {frame}: rendered and lit in {time.perf_counter() - start:.2f} s")
    return record


class FramesFailed(Exception):
    """Some frames failed (each already reported in its own line)."""

    def __init__(self, frames):
        super().__init__(f"{len(frames)} frame(s) failed: {', '.join(map(str, frames))}")
        self.frames = frames


def main(blend_path, out_dir, frames, overrides, verbose=False, skip_existing=False, shot=None, stage="all",
         records=None) -> int:
    """The render command's exit code: 0 done, 2 the user's input, 130 interrupted, 1 a bug."""
    def work():
        try:
            render_frames(blend_path, out_dir, frames, overrides, skip_existing=skip_existing, shot=shot,
                          stage=stage, records=records)
        except FramesFailed:         # each said in its own line already
            return EXIT_INPUT_ERROR

    try:
        with console.batch_output(verbose), console.stopped_at_once(out_dir, f"ssdo: {INTERRUPTED}"):
            return exit_code(work, log=_log, interrupted=INTERRUPTED)
    finally:
        clear_cache()
