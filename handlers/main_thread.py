"""Work a render handler hands to Blender's main thread.

While Blender's UI renders, render handlers run on the render job's thread, and changing Blender
data there (SSDO's images, the compositor, the settings put back, a scene made to trace the
world) can crash Blender (bpy.app.handlers, "Note on Altering Data"). So in the UI each such step
is queued and run in order by a timer on the main thread, one step per tick so the interface
redraws between them; a step that renders waits until the render job has ended. In background
mode (`blender -b`, the bpy module) there is one thread and no timer fires: a step runs at once,
but for a step that renders under Blender 5, which waits for the job's end (run_pending).
"""

from __future__ import annotations

import traceback
from collections import deque

import bpy

WAIT_SECONDS = 0.25
_queue: deque = deque()      # (step, after_render), in the order handed over
_running = [False]           # a step is running now, on the main thread


# Blender 5 in background mode segfaults on an animation's next frame once a render handler has
# rendered another scene inside the job (5.3: the world traced apart, the context view); 4.x does
# not. There a step that renders waits for the job's end (run_pending, from render_complete).
RENDERS_AFTER_THE_JOB_IN_BACKGROUND = bpy.app.version >= (5, 0, 0)


def call(step, after_render: bool = False) -> None:
    """Run `step()` on the main thread: now in background mode or from a step already running
    there, else queued behind every step handed over before it. after_render: only once no
    render job is running (a step that renders; in background mode under Blender 5, at the job's
    end, run_pending)."""
    deferred = after_render and RENDERS_AFTER_THE_JOB_IN_BACKGROUND
    if _running[0] or (bpy.app.background and not (deferred or _queue)):
        step()
        return
    _queue.append((step, after_render))
    if not bpy.app.background and not bpy.app.timers.is_registered(_drain):
        bpy.app.timers.register(_drain, first_interval=0.0)


def run_pending() -> None:
    """Background mode, once the render job has ended: every step still queued, in order."""
    while _queue:
        step, _ = _queue.popleft()
        _run(step)


def _run(step) -> None:
    _running[0] = True
    try:
        step()
    except Exception:      # one step's failure is printed; the steps after it still run
        traceback.print_exc()
    finally:
        _running[0] = False


def pending() -> int:
    return len(_queue)


def clear() -> None:
    _queue.clear()


def _drain():
    """The timer: the next step, or wait while a render job runs and the next step renders."""
    if not _queue:
        return None
    step, after_render = _queue[0]
    if after_render and bpy.app.is_job_running("RENDER"):
        return WAIT_SECONDS
    _queue.popleft()
    _run(step)
    return 0.0 if _queue else None
