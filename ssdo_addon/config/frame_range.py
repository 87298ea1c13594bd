"""Frames asked for against the scene's own frame range, once the scene is open and before any render.

Blender renders a frame outside Start..End without complaint, and a few past the end are common (a
hold, a pre-roll), so those are rendered as asked, with one warning line. A request that lies
mostly far outside, `--frames 1-1000000` on a 250-frame scene, is a typing mistake that would keep a
machine busy for weeks: refused, before the first frame renders.
"""

from __future__ import annotations

from ..errors import SSDOInputError

# Refused when more frames than this many scene lengths lie outside the scene (never for fewer
# than MIN_REFUSED frames: 20 frames asked of a one-frame scene are a plausible hold, not a typo).
MAX_OUTSIDE_SCENE_LENGTHS = 10
MIN_REFUSED = 100


def describe(frames) -> str:
    """'1-3, 7, 9-11' for a list of frame numbers (sorted, runs collapsed)."""
    runs, ordered = [], sorted(set(frames))
    for frame in ordered:
        if runs and frame == runs[-1][1] + 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def check_in_scene(frames, frame_start: int, frame_end: int, scene_name: str, warn=print) -> None:
    """`frames` (None: the scene's current frame) against the scene's Start..End.

    Raises SSDOInputError when more than MAX_OUTSIDE_SCENE_LENGTHS x the scene's length (and at
    least MIN_REFUSED) of them lie outside it; else calls warn("ssdo: warning: ...") once when any do."""
    if not frames:
        return
    outside = [frame for frame in frames if not frame_start <= frame <= frame_end]
    if not outside:
        return
    length = max(1, frame_end - frame_start + 1)
    scene = f"scene '{scene_name}' (frames {frame_start}-{frame_end})"
    if len(outside) > max(MAX_OUTSIDE_SCENE_LENGTHS * length, MIN_REFUSED - 1):
        raise SSDOInputError(f"--frames asks for {len(frames)} frames, {len(outside)} of them outside {scene}; "
                             f"nothing was rendered: give frames within it, e.g. --frames {frame_start}-{frame_end}")
    shown = describe(outside)
    if len(shown) > 60:
        shown = shown[:57].rsplit(",", 1)[0] + ", ..."
    warn(f"ssdo: warning: {len(outside)} of the frames asked for lie outside {scene}: {shown}; "
         "rendering them as asked")
