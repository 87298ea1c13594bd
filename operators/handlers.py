"""Automatic mode and cache invalidation, through Blender's application handlers.

With "Apply on Render" on, every F12 or animation render (also `blender -b file.blend -a`) gets
SSDO per frame: the needed passes are switched on for the render and captured to a temporary
EXR per frame (frame_capture.py), everything is switched back when the render ends, and after
each frame the passes are lit and written as `<output>/ssdo_####.exr` (passes, SSDO layers,
`SSDO Lit`, camera) plus a PNG of `SSDO Lit`, and the SSDO images are updated.

The user's render keeps its world, so its Diffuse Direct holds the world's light, traced: the
recipe adds the bounce only (world light counted once) and no world bake is needed, so nothing
renders from inside a render handler. The compositor runs for a frame before `render_post`, so
the SSDO group is bypassed during the job: the composite holds the render as it is, and each
frame's SSDO lighting is in that frame's files.
"""

import os
import shutil
import tempfile

import bpy
from bpy.app.handlers import persistent

from ..ssdo_addon import SSDOInputError, exr_io
from ..ssdo_addon.passes import load_passes
from ..ssdo_addon.recipe import NORMAL_RENDER, light_passes
from . import frame_capture, pass_render, pipeline, scene_inputs, writeback
from .scene_state import SettingsGuard

_captures: dict = {}   # scene -> (guard, folder, view layer name) while its render runs
_IGNORED_PREFIX = "SSDO"


def _active(scene) -> bool:
    settings = getattr(scene, "ssdo", None)
    return settings is not None and settings.apply_on_render and not pipeline.STATE.running


@persistent
def on_depsgraph_update(scene, depsgraph):
    """Any edit of the scene's data but our own images and node groups makes the cache stale."""
    if pipeline.STATE.running:
        return
    for update in depsgraph.updates:
        data = update.id
        if isinstance(data, (bpy.types.Scene, bpy.types.World)):
            continue  # scene settings and world light are part of the fingerprint / world key
        if data.name.startswith(_IGNORED_PREFIX):
            continue
        pipeline.mark_dirty(scene.name_full)
        return


@persistent
def on_render_init(scene, *_):
    if not _active(scene):
        return
    guard = SettingsGuard()
    layer = next((l for l in scene.view_layers if l.use), scene.view_layers[0])
    folder = tempfile.mkdtemp(prefix="ssdo_frames_", dir=bpy.app.tempdir or None)
    try:
        pass_render.enable_passes(guard, layer)
        frame_capture.install(guard, scene, layer, folder)
        writeback.bypass_group(guard, scene)
    except Exception:
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)
        raise
    _captures[scene.name_full] = (guard, folder, layer.name)


@persistent
def on_render_post(scene, *_):
    capture = _captures.get(scene.name_full)
    if capture is None or pipeline.STATE.running:
        return
    _, folder, layer_name = capture
    try:
        _light_frame(scene, frame_capture.captured_file(folder, scene.frame_current), layer_name)
    except SSDOInputError as error:
        print(f"SSDO: frame {scene.frame_current}: {error}", flush=True)


@persistent
def on_render_done(scene, *_):
    capture = _captures.pop(scene.name_full, None)
    if capture is not None:
        guard, folder, _ = capture
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)


def _light_frame(scene, passes_path, layer_name):
    settings = scene.ssdo
    frame = scene.frame_current
    passes = load_passes(passes_path)
    os.unlink(passes_path)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene_inputs.camera_from_scene(scene, depsgraph)
    lighting = light_passes(passes, camera, settings.kernel_settings(), NORMAL_RENDER)
    path = writeback.frame_output_path(settings.output_path, frame)
    passes.layer = layer_name
    writeback.publish(scene, passes, lighting, NORMAL_RENDER, camera, path, compositor=False)
    exr_io.write_preview(os.path.splitext(path)[0] + ".png", lighting.lit)
    print(f"SSDO: frame {frame}: wrote {path}", flush=True)


_HANDLERS = (("depsgraph_update_post", on_depsgraph_update), ("render_init", on_render_init),
             ("render_post", on_render_post), ("render_complete", on_render_done),
             ("render_cancel", on_render_done))


def register():
    for name, function in _HANDLERS:
        getattr(bpy.app.handlers, name).append(function)


def unregister():
    for name, function in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while function in handlers:
            handlers.remove(function)
    pipeline.clear_cache()
