"""A shot in Blender: each frame's passes rendered and lit alone and kept (a record), then each
frame finished with the light its window of frames gives the same surfaces, and written
(ssdo_addon/shot). `render --frames` does both in one process, holding a window's records at a
time; the farm does them as two steps (records in the output folder), with the same bits."""

from __future__ import annotations

import functools
import hashlib
import os
import time
from dataclasses import replace
from pathlib import Path

import bpy

from ssdo_addon import SSDOInputError
from ssdo_addon.shot.motion import moving_mask
from ssdo_addon.shot.records import ShotRecord, load_record, record_path, save_record, source_digest
from ssdo_addon.shot.shot_path import finished_in_shot, window_of

from . import scene_inputs
from .run import SSDORun, publish_lit
from .world_fingerprint import world_key


def shot_key(blend_path: str, overrides: dict) -> str:
    """What a shot's records depend on besides the engine's code (records.engine_build): the scene
    file, every setting given but the window (the finish step's own), Blender's version and the
    add-on's own code. What the file links from elsewhere (textures, libraries) is not in it: a
    re-run keeps its records only with --skip-existing."""
    digest = hashlib.sha1()
    with open(blend_path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    given = {name: value for name, value in (overrides or {}).items() if name != "shot_window"}
    digest.update(repr((sorted(given.items()), bpy.app.version_string, _addon_build())).encode())
    return digest.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _addon_build() -> str:
    """A digest of the Blender side's own source (the engine's is records.engine_build)."""
    return source_digest(Path(__file__).resolve().parents[1], ("pipeline", "handlers", "commands", "operators"))


def job_folder(root: str, key: str) -> str:
    """Where a job's records wait: a folder of its own under `root` (--records), so that jobs
    sharing an output folder never read or remove each other's."""
    return os.path.join(root, key)


def trace(scene, view_layer, frame: int, output_path: str, report) -> ShotRecord:
    """`frame` rendered and lit alone, as Render SSDO lights it, kept to be finished in its shot
    and written to `output_path` (checked now, before the work). An input error comes back as a
    record with no frame and its `error` (the caller says it; its neighbours go on without it)."""
    scene.frame_set(frame)
    run = SSDORun(scene, view_layer, report=report, write=False, motion=True, output_path=output_path)
    try:
        run.run()
    except SSDOInputError as error:
        return ShotRecord(frame, None, extra={"error": str(error)})
    lit = run.lit
    before, after = (_camera_at(scene, frame + step, lit.window) for step in (-1, 1))
    scene.frame_set(frame)
    moving = moving_mask(lit.passes, lit.camera, before, after)
    if moving is None:           # no Vector pass: what moves cannot be told, so nothing is shared
        moving = lit.passes.mask.copy()
    return ShotRecord(frame, _kept(lit), run.written_by["environment"], moving=moving,
                      lights_key=world_key(scene.world) if scene.world is not None else "",
                      extra={"written_by": _written_by(scene, run.written_by), "notes": run.notes,
                             "timings": run.timings})


def _kept(lit):
    """What of a lit frame its record keeps: not what finishing it makes again (its lit image and
    finished frame, frame_path.relit) nor the Vector pass once read (the record's `moving`)."""
    return replace(lit, passes=replace(lit.passes, vector=None),
                   lighting=replace(lit.lighting, lit=None, combined=None))


def _written_by(scene, written_by: dict) -> dict:
    """What writing the frame takes; the context view only where its EXR carries it (EXR Passes)."""
    return written_by if scene.ssdo.exr_passes else dict(written_by, context=None)


def _camera_at(scene, frame: int, window):
    """The render camera at `frame` (the Vector pass's frames either side), cut to the render
    border's `window` as the lit frame's camera is."""
    scene.frame_set(frame)
    camera = scene_inputs.camera_from_scene(scene, bpy.context.evaluated_depsgraph_get())
    return camera.window(*window).as_stored() if window is not None else camera


def finish(scene, view_layer, record: ShotRecord, neighbours, path: str) -> str:
    """The record's frame finished with its neighbours' light ((offset, record) pairs; records
    whose frame failed are left out) and written to `path` and its PNG; returns the summary."""
    start = time.perf_counter()
    lit = finished_in_shot(record, ((offset, other) for offset, other in neighbours if other.lit is not None))
    blend_seconds = time.perf_counter() - start
    scene.frame_set(record.frame)
    start = time.perf_counter()
    publish_lit(scene, view_layer, lit, path, **record.extra["written_by"])
    timings = dict(record.extra["timings"], shot=blend_seconds, write=time.perf_counter() - start)
    stages = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in timings.items())
    return "; ".join([stages] + record.extra["notes"] + lit.notes[len(record.lit.notes):])


class Records:
    """A shot's records in `folder` under `key`, each read from disk when asked for."""

    def __init__(self, folder: str, key: str):
        self.folder, self.key = folder, key
        self.failed: set = set()       # frames whose trace failed in this process: no record

    def save(self, record: ShotRecord) -> None:
        save_record(self.folder, record, self.key)

    def load(self, frame: int) -> ShotRecord:
        return load_record(self.folder, frame, self.key)

    def drop(self, frame: int) -> None:
        try:
            os.remove(record_path(self.folder, frame))
        except FileNotFoundError:
            pass

    def neighbours(self, shot: list, frame: int, window: int):
        """(offset, record) of `frame`'s window in `shot`, each read when the blend reaches it."""
        for offset, other in window_of(shot, shot.index(frame), window):
            if other not in self.failed:
                yield offset, self.load(other)
