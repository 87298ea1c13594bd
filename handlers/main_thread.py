"""Work a render handler hands to Blender's main thread.

While Blender's UI renders, render handlers run on the render job's thread, and changing Blender
data there (SSDO's images, the compositor, the settings put back, a scene made to trace the
world) can crash Blender (bpy.app.handlers, "Note on Altering Data"). So in the UI each such step
is queued and run in order by a timer on the main thread, one step per tick so the interface
redraws between them; a step that renders waits until the render job has ended. In background
mode (`blender -b`, the bpy module) there is one thread and no timer fires: a step runs at once.
"""

from __future__ import annotations

import traceback
from collections import deque

import bpy

WAIT_SECONDS = 0.25
_queue: deque = deque()      # (step, after_render), in the order handed over
_running = [False]           # a step is running now, on the main thread


def call(step, after_render: bool = False) -> None:
    """Run `step()` on the main thread: now in background mode or from a step already running
    there, else queued behind every step handed over before it. after_render: only once no
    render job is running (a step that renders)."""
    if bpy.app.background or _running[0]:
        step()
        return
    _queue.append((step, after_render))
    if not bpy.app.timers.is_registered(_drain):
        bpy.app.timers.register(_drain, first_interval=0.0)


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
    _running[0] = True
    try:
        step()
    except Exception:      # one step's failure is printed; the steps after it still run
        traceback.print_exc()
    finally:
        _running[0] = False
    return 0.0 if _queue else None
