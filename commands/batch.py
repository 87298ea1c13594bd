"""`python -m ssdo_blender render SCENE.blend --out DIR`: the pipeline over frames, headless.

The command line checks what the user typed before Blender starts, then calls `main`, which
opens the scene, renders and lights each frame, and always cleans up after itself: the cached
passes, Blender's own temporary folder, and the scene file is never saved. Each frame gets
DIR/<scene>_<frame>.exr (SSDO layers, the finished frame SSDO Combined, camera; the passes with --exr-passes) and a PNG
of the finished frame through the scene's view transform.
"""

import contextlib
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
from ..pipeline.shot import Records, finish, job_folder, shot_key, trace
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
    """The frames of a shot, each finished with its window's light (render_frames' stages). A
    frame that fails is reported in one line where it fails (its stage's task then fails) and
    keeps no record: its neighbours go on without it."""
    window = scene.ssdo.shot_window
    view_layer = bpy.context.view_layer
    # a job's records apart from another's that shares the output folder (pipeline/shot.job_folder)
    records = Records(job_folder(records_folder or tempfile.mkdtemp(prefix="shot_", dir=STATE.temp_folder()), key), key)
    index = {frame: position for position, frame in enumerate(shot)}
    paths = lambda frame: frame_outputs(out_dir, scene.name, frame)
    complete = lambda frame: all(os.path.isfile(path) for path in paths(frame))
    window_frames = lambda frame: [frame] + [other for _, other in window_of(shot, index[frame], window)]
    failed, written = [], []

    def traced(frame) -> None:
        """`frame` rendered and lit alone into its record, or its failure said."""
        console.raise_if_interrupted()
        start = time.perf_counter()
        record = trace(scene, view_layer, frame, paths(frame)[0],
                       report=lambda level, message: console.raise_if_interrupted())      # between stages
        if record.lit is None:
            log(f"ssdo: error: frame {frame}: {record.extra['error']}")
            failed.append(frame)
            records.failed.add(frame)
            return
        records.save(record)
        log(f"ssdo: frame {frame}: rendered and lit in {time.perf_counter() - start:.2f} s")

    if stage == "trace":
        for frame in frames:
            # needed while a frame of its window (itself included) is still to be written; a
            # re-run (--skip-existing) keeps the records this job already has
            if skip_existing and (all(complete(other) for other in window_frames(frame))
                                  or has_record(records.folder, frame, key)):
                continue
            traced(frame)
    else:
        todo = [frame for frame in frames if not (skip_existing and complete(frame))]
        for frame in sorted(set(frames) - set(todo), key=index.get):
            log(f"ssdo: frame {frame}: complete already, skipped ({os.path.basename(paths(frame)[0])})")
        done: set = set()
        for frame in todo:
            if stage == "all":
                # this frame's window traced (each frame once, in shot order), the records no
                # frame still to finish needs dropped
                for other in shot[max(0, index[frame] - window):index[frame] + window + 1]:
                    if other not in done:
                        traced(other)
                        done.add(other)
                for other in shot[max(0, index[frame] - 2 * window - 1):max(0, index[frame] - window)]:
                    records.drop(other)
            if frame not in records.failed and _finished(scene, view_layer, records, shot, frame, window,
                                                         paths(frame), log, failed):
                written.append(paths(frame)[0])
    if stage == "all":
        shutil.rmtree(records.folder, ignore_errors=True)
    if failed:
        raise FramesFailed(sorted(set(failed), key=index.get))
    return written


def _finished(scene, view_layer, records, shot, frame, window, paths, log, failed) -> bool:
    """One frame finished with its window's light and written (True), or its failure said."""
    console.raise_if_interrupted()
    start = time.perf_counter()
    try:
        summary = finish(scene, view_layer, records.load(frame), records.neighbours(shot, frame, window), paths[0])
    except SSDOInputError as error:
        log(f"ssdo: error: frame {frame}: {error}")
        failed.append(frame)
        return False
    log(f"ssdo: frame {frame}: wrote {paths[0]} and {os.path.basename(paths[1])} in "
        f"{time.perf_counter() - start:.2f} s ({summary})")
    return True


class FramesFailed(Exception):
    """Some frames failed (each already reported in its own line)."""

    def __init__(self, frames):
        super().__init__(f"{len(frames)} frame(s) failed: {', '.join(map(str, frames))}")
        self.frames = frames


def main(blend_path, out_dir, frames, overrides, verbose=False, skip_existing=False, shot=None, stage="all",
         records=None) -> int:
    """The render command's exit code: 0 done, 2 the user's input, 130 interrupted, 1 a bug."""
    def work():
        if stage == "clean":          # the job's records alone: no scene opens
            shutil.rmtree(job_folder(records, shot_key(blend_path, overrides)), ignore_errors=True)
            with contextlib.suppress(OSError):
                os.rmdir(records)      # the folder, once no other job's records are in it
            return 0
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
