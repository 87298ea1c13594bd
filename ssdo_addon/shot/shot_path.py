"""A shot's frames, each finished with its window's light: what `render --frames`, Apply on Render
over an animation and the farm's lighting step share.

A shot is the list of frames asked for, in order; a frame's window is the frames up to `window`
places either side in that list (fewer at the shot's ends). Each frame is lit alone first
(frame_path.light_frame, kept as a records.ShotRecord), then finished with the light its window
gives the same surfaces (blend.py). A frame's result depends on its window's records alone, read
in the order of their offsets, so any split of the shot into tasks gives the same bits.
"""

from __future__ import annotations

from ..lighting.frame_path import relit
from .blend import blended_light
from .motion import with_surroundings
from .surfaces import SurfaceView

# Frames either side whose light a frame is blended with; the benchmark (bench/shot.py) measured
# 1 to 4 on its camera moves: docs/animation.md. 0 lights each frame alone.
DEFAULT_WINDOW = 3


def window_of(frames: list, index: int, window: int) -> list[tuple[int, int]]:
    """(offset, frame) of the other frames in frames[index]'s window, nearest first, earlier before later."""
    found = []
    for distance in range(1, window + 1):
        for offset in (-distance, distance):
            if 0 <= index + offset < len(frames):
                found.append((offset, frames[index + offset]))
    return found


def finished_in_shot(record, neighbours):
    """The centre record's frame (a frame_path.LitFrame) finished with the light of `neighbours`,
    an iterable of (offset, ShotRecord) that may read each record only when it is reached."""
    centre = SurfaceView.of(record.lit, record.environment, with_surroundings(record.moving), record.lights_key)
    views = ((offset, SurfaceView.of(other.lit, other.environment, with_surroundings(other.moving), other.lights_key))
             for offset, other in neighbours)
    blended = blended_light(centre, views)
    return relit(record.lit, blended.direct, blended.indirect, record.environment, blended.note())
