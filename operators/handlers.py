"""Automatic mode and cache invalidation, through Blender's application handlers.

With "Apply on Render" on, every F12 or animation render (also `blender -b file.blend -a`) gets
SSDO per frame: the needed passes are switched on for the render and captured, with the render's
own image, to a temporary EXR per frame (frame_capture.py), everything is switched back when the
render ends, and after each frame the passes are lit and written as `<output>/ssdo_####.exr`
(SSDO layers, the finished frame `SSDO Combined`, camera; the passes with EXR Passes) and a PNG of the finished frame
in the scene's view transform, numbered as Blender numbers frames; the SSDO images are updated.

The finished frame is the render's own image with its diffuse bounce swapped for SSDO's. The
render keeps its world, so its Diffuse Direct holds the world's light, traced: the recipe adds
the bounce only (world light counted once) and no world bake is needed, so nothing renders from
inside a render handler. The compositor runs for a frame before `render_post`, so the SSDO group
is bypassed during the job (the render's own output files hold the render as it is); when the job
ends in the UI, the group is wired back and the compositor runs again on the last frame, so the
Render Result shows that frame finished. An output that cannot be written stops the job before
its first frame (in `blender -b`, with exit code 2).
"""

import os
import shutil
import tempfile

import bpy
from bpy.app.handlers import persistent

from dataclasses import replace

from ..ssdo_addon import SSDOInputError, exr_io, provenance
from ..ssdo_addon.passes import load_passes, with_denoised_indirect
from ..ssdo_addon.recipe import NORMAL_RENDER, light_passes
from . import compat, frame_capture, pass_render, pipeline, scene_inputs, writeback
from .scene_state import SettingsGuard

_captures: dict = {}   # scene -> (guard, folder, view layer name) while its render runs
_failed: dict = {}     # scene -> frames that could not be lit, while its render runs
_IGNORED_PREFIX = "SSDO"
EXIT_INPUT_ERROR = 2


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
    if pipeline.STATE.running:
        return      # the add-on's own render (passes, Calibrate's reference): the user's nodes stay as set
    writeback.follow_engine(scene)          # every user's render: Eevee's frame passes the group unchanged
    if not _active(scene):
        return
    try:
        writeback.check_writable(writeback.frame_output_path(scene.ssdo.output_path, scene.frame_start, True))
    except SSDOInputError as error:
        _stop_job(scene, f"Apply on Render cannot write its frames: {error}")
        return
    guard = SettingsGuard()
    layer = next((l for l in scene.view_layers if l.use), scene.view_layers[0])
    folder = tempfile.mkdtemp(prefix="ssdo_frames_", dir=bpy.app.tempdir or None)
    try:
        pass_render.enable_passes(guard, layer, frame=True)
        frame_capture.install(guard, scene, layer, folder)
        writeback.bypass_group(guard, scene)
    except Exception:
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)
        raise
    _captures[scene.name_full] = (guard, folder, layer.name)
    _failed[scene.name_full] = []


def _stop_job(scene, message: str) -> None:
    """A job that cannot deliver its frames fails visibly: in `blender -b` the process ends with
    exit code 2 before any frame renders (an exception in a handler is printed and ignored);
    in the UI the message goes to the panel's last report and the console."""
    print(f"SSDO: error: {message}", flush=True)
    scene.ssdo.last_report = f"error: {message}"
    if bpy.app.background:
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        shutil.rmtree(bpy.app.tempdir, ignore_errors=True)
        os._exit(EXIT_INPUT_ERROR)


@persistent
def on_render_post(scene, *_):
    capture = _captures.get(scene.name_full)
    if capture is None or pipeline.STATE.running:
        return
    _, folder, layer_name = capture
    try:
        _light_frame(scene, frame_capture.captured_file(folder, scene.frame_current), layer_name)
    except SSDOInputError as error:
        print(f"SSDO: error: frame {scene.frame_current}: {error}", flush=True)
        _failed.setdefault(scene.name_full, []).append(scene.frame_current)
    except Exception as error:       # a full disk, a stuck worker, a bug: the job still fails visibly
        import traceback

        traceback.print_exc()
        print(f"SSDO: error: frame {scene.frame_current}: {type(error).__name__}: {error}", flush=True)
        _failed.setdefault(scene.name_full, []).append(scene.frame_current)


@persistent
def on_render_done(scene, *_):
    capture = _captures.pop(scene.name_full, None)
    failed = _failed.pop(scene.name_full, [])
    if capture is not None:
        guard, folder, layer_name = capture
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)
        if scene.ssdo.output_compositor and not failed and compat.compositing_enabled(scene):
            # the group in place with the last frame's images (a scene where Render SSDO never ran
            # has none), so that the next composite of that frame is its finished frame; in the UI
            # the compositor runs again at once, on the Render Result. A scene that does not
            # composite is left so (4.x: wiring the group would switch its use_nodes on)
            writeback.setup_compositor(scene, writeback.scene_images(scene), scene.view_layers.get(layer_name))
            if not bpy.app.background:
                bpy.app.timers.register(lambda: _recomposite(scene.name_full), first_interval=0.1)
    if failed:
        _stop_job(scene, f"Apply on Render could not light frame(s) {', '.join(map(str, failed))}")


def _recomposite(scene_name: str):
    """Run the compositor again on the Render Result, now that the SSDO images hold the last
    frame's layers (as Blender does when a node changes after a render)."""
    scene = bpy.data.scenes.get(scene_name)
    tree = compat.compositor_tree_or_none(scene) if scene is not None else None
    if tree is not None:
        node = tree.nodes.get(writeback.NODE_PREFIX + "Group")
        if node is not None:
            node.mute = node.mute        # tags the tree: the compositor re-executes in the UI
        tree.update_tag()
    return None


def _denoised_indirect_light(path):
    """The captured render's denoised Diffuse Indirect x Diffuse Color, if it was denoised."""
    exr = exr_io.open_exr(path)
    try:
        names = [f"{frame_capture.DENOISED_INDIRECT_SLOT}.{c}" for c in "RGB"]
        return exr_io.read_passes(exr, {"light": names})["light"] if all(n in exr.channels for n in names) else None
    finally:
        exr.close()


def _light_frame(scene, passes_path, layer_name):
    settings = scene.ssdo
    frame = scene.frame_current
    passes = load_passes(passes_path)
    denoised = _denoised_indirect_light(passes_path)
    if denoised is not None:
        passes = with_denoised_indirect(passes, denoised)
    os.unlink(passes_path)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene_inputs.rendered_camera(scene, depsgraph)        # a cropped border: its window
    source = passes.frame_source(world_in_image=True)
    if source is not None:
        source = replace(source, film_transparent=scene.render.film_transparent,
                         own_light_inseparable=scene.render.engine != "CYCLES")
    kernel_settings = settings.kernel_settings()
    lighting = light_passes(passes, camera, kernel_settings, NORMAL_RENDER, frame=source, ao=settings.ao_layer,
                            reuse=True)
    path = writeback.frame_output_path(settings.output_path, frame, number_always=True)
    passes.layer = layer_name
    writeback.publish(scene, passes, lighting, NORMAL_RENDER, camera, path, compositor=False, frame=source,
                      lit_with=provenance.header(None, kernel_settings))
    print(f"SSDO: frame {frame}: wrote {path} ({lighting.frame_note})", flush=True)


# Settings renamed since files were saved with them: old name -> new (same type, same enum order).
RENAMED_SETTINGS = {"gbuffer_samples": "pass_samples", "gbuffer_engine": "pass_engine"}


@persistent
def on_load(*_):
    """File > Open and Revert: another file's (or the saved file's) passes must never come back;
    settings saved under their old names are carried over."""
    pipeline.clear_cache()
    for scene in bpy.data.scenes:
        stored = scene.get("ssdo")
        if stored is None:
            continue
        for old, new in RENAMED_SETTINGS.items():
            if old in stored and new not in stored:
                stored[new] = stored[old]
                del stored[old]


_HANDLERS = (("load_post", on_load), ("depsgraph_update_post", on_depsgraph_update), ("render_init", on_render_init),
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
