"""Apply on Render over an animation: a shot, not a frame (ssdo_addon/shot).

Each frame is lit alone as it renders and written at once, so a cancelled job keeps every frame
it rendered. Once the frames of its Shot Window after it have rendered too, it is finished again
with its window's light and written over (atomically, as before); the job's last frames are
finished when it ends. Only a window's records wait on disk (in the capture folder), so a long
animation holds 2 x window + 1 frames at most.

What moves on its own comes from the render's Vector pass, turned on for the job, against the
cameras of the frames just before and after (the neighbouring records when the animation steps
one frame at a time). Where the render has no Vector pass (motion blur on: Blender writes none)
or the frames step by more than one, what moves cannot be told, and each frame stays lit alone.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from ssdo_addon.shot.motion import moving_mask
from ssdo_addon.shot.records import ShotRecord, load_record, record_path, save_record
from ssdo_addon.shot.shot_path import finished_in_shot, window_of

KEY = "apply on render"
ALONE_NOTE = ("Shot Window: each frame lit alone (motion blur is on, so the render has no Vector pass, or its "
              "frames step by more than one: what moves cannot be told)")


@dataclass
class Stream:
    """One view layer's view of the animation: its frames in render order, which are finished."""

    folder: str
    frames: list = field(default_factory=list)
    finished: set = field(default_factory=set)
    cameras: dict = field(default_factory=dict)     # frame: the camera it was seen with
    first: object = None        # the first frame's record, in memory until a second frame comes

    def motion_of(self, record: ShotRecord):
        """What moves on its own in `record`, from the cameras of the frames one before and after."""
        return moving_mask(record.lit.passes, record.lit.camera, self.cameras.get(record.frame - 1),
                           self.cameras.get(record.frame + 1))


class RenderShot:
    """The records of one render job, per stream (a view layer's view), finished as windows fill."""

    def __init__(self, folder: str, window: int):
        self.folder, self.window = folder, window
        self.streams: dict[str, Stream] = {}
        self.alone = False          # some frame could not be told what moves in it

    def add(self, stream_key: str, record: ShotRecord, publish) -> None:
        """A frame lit alone (and written); finishes the frame whose window it completes. A job's
        first frame waits in memory: a still (F12) saves nothing."""
        stream = self.streams.setdefault(stream_key, Stream(os.path.join(self.folder, f"shot_{len(self.streams)}")))
        if stream.first is not None:
            save_record(stream.folder, stream.first, KEY)
            stream.first = None
        if stream.frames:
            save_record(stream.folder, record, KEY)
        else:
            stream.first = record
        stream.frames.append(record.frame)
        stream.cameras[record.frame] = record.lit.camera
        ready = len(stream.frames) - 1 - self.window
        if ready >= 0:
            self._finish(stream, ready, publish)

    def finish_all(self, publish) -> None:
        """The job ended: every frame not finished yet, with the frames its window has (a still's
        one frame has none: it stays as written)."""
        for stream in self.streams.values():
            if len(stream.frames) < 2:
                continue
            for index in range(len(stream.frames)):
                if stream.frames[index] not in stream.finished:
                    self._finish(stream, index, publish)

    def _finish(self, stream: Stream, index: int, publish) -> None:
        frames = stream.frames
        frame = frames[index]
        record = load_record(stream.folder, frame, KEY)
        record.moving = stream.motion_of(record)
        if record.moving is None:
            self.alone = True
        else:
            others = ((offset, _with_motion(load_record(stream.folder, other, KEY), stream))
                      for offset, other in window_of(frames, index, self.window))
            publish(record, finished_in_shot(record, others))
        stream.finished.add(frame)
        # the next frame to finish needs none from a window before this one
        if index - self.window >= 0:
            _remove(record_path(stream.folder, frames[index - self.window]))


def _with_motion(record: ShotRecord, stream: Stream) -> ShotRecord:
    """`record` with what moves in it; all of it where nothing can be said (none of it is taken)."""
    record.moving = stream.motion_of(record)
    if record.moving is None:
        record.moving = record.lit.passes.mask.copy()
    return record


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except FileNotFoundError:
        pass
