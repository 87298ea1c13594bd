"""The context view of a frame the user's own render made (Apply on Render), decided as Render
SSDO decides it: the user's Context View, or Auto Context from the frame's own passes (surfaces
running on past its border, estimators/beyond_frame.py).

F12 renders the frame alone, so the view around it is rendered once the frame is: by Cycles
(the scene's lamps and world, no bounce, the context view's samples), in a copy of the scene
that shares its objects (world_apart.scene_apart), since a render handler in background mode may
render another scene but never its own, and Cycles is what renders there (the world traced
apart is rendered the same way). Its cells are the traced grid's, so it costs a fraction of the
frame. Without it a street or a room seen from inside lit on F12 lacked the light Render SSDO
brings from past the frame: 1.03-1.18x Render SSDO's error (bench/results/eevee_frames_apply.md).
Blender 5 in background mode crashes on an animation's next frame once a handler has rendered
another scene inside the job, so there it gets none (main_thread.py).
"""

from __future__ import annotations

import os

import bpy

from ssdo_addon import SSDOInputError
from ssdo_addon.estimators.beyond_frame import continuing_share
from ssdo_addon.lighting.compute import trace_camera
from ssdo_addon.lighting.recipe import NORMAL_RENDER, context_share
from ssdo_addon.scene.context import border_of

from ..pipeline import run, scene_inputs, world_apart
from . import main_thread

CONTEXT_SCENE = "SSDO Context View"
# Cycles renders every context view of the user's renders: Eevee cannot render from inside a
# render handler in background mode, and one render brings the lamps and the world together.
CONTEXT_ENGINE = "CYCLES"


def reason_not_rendered(scene, kernel_settings) -> str | None:
    """Why no frame of this render job can get a context view, or None."""
    why = run.context_refused(scene, kernel_settings)
    if why:
        return why
    if scene.render.use_multiview:
        return "the render has several views"
    if scene_inputs.cropped_window(scene) is not None:
        return "the render is cropped to its border"
    if bpy.app.background and main_thread.RENDERS_AFTER_THE_JOB_IN_BACKGROUND:
        # it could render only once the job has ended (main_thread.py), and a shot's frames lit
        # then did not blend (5.3, under investigation): as before, lit at once without it
        return "Blender 5 in background mode renders nothing inside the render job"
    return None


def _asked(scene, kernel_settings) -> bool:
    """One is asked for (Context View), or Auto Context decides."""
    settings = scene.ssdo
    return settings.context_view > 0 or run.auto_context_measures(scene, settings, kernel_settings)


def may_render(scene, kernel_settings) -> bool:
    """Whether a frame of this job may get a context view (decided per frame once its passes are
    read): one is asked for, or Auto Context decides, and one can be rendered for this render."""
    return _asked(scene, kernel_settings) and reason_not_rendered(scene, kernel_settings) is None


def context_view(scene, passes, camera, kernel_settings, *, world, layer_name: str, frame: int, folder: str):
    """(ContextView or None, its share in %, a note for the frame's line) for one frame of the job
    whose `passes` were rendered from `camera`. world: the scene's own world when the job hides
    it from its surfaces (world_apart.py), else None (the scene's world as it is)."""
    settings = scene.ssdo
    if not _asked(scene, kernel_settings):
        return None, 0.0, ""
    why_not = reason_not_rendered(scene, kernel_settings)
    if why_not:
        return None, 0.0, f"no context view: {why_not}"
    measured = run.auto_context_measures(scene, settings, kernel_settings)
    continuing = continuing_share(passes.position, passes.normal, camera, passes.mask) if measured else None
    share = context_share(settings.context_view, settings.auto_context, continuing)
    said = f"Auto Context {100 * continuing:.1f} %: " if measured else ""
    if share <= 0:
        return None, 0.0, said + "no context view"
    grid = run.context_grid(camera, kernel_settings, share)
    path = os.path.join(folder, f"context_{frame:04d}.exr")
    with run.running(), world_apart.scene_apart(scene, world, frame, CONTEXT_SCENE) as copied:
        context, samples = run.render_context_view(copied, copied.view_layers[layer_name], settings,
                                                   NORMAL_RENDER.direct_has_world, grid, path, engine=CONTEXT_ENGINE)
    try:
        border_of(context.camera, trace_camera(camera, kernel_settings))
    except SSDOInputError:       # an animated or driven lens or shift won over the view's set-up
        return None, 0.0, said + "context view off (the camera rendered is not the frame's widened)"
    return context, share, said + f"context view {context.camera.width}x{context.camera.height}, {samples} samples"
