"""Automatic mode and cache invalidation, through Blender's application handlers.

With "Apply on Render" on, every F12 or animation render (also `blender -b file.blend -a`) gets
SSDO per frame: the needed passes are switched on for the render and captured, with the render's
own image, to a temporary EXR per frame (frame_capture.py), everything is switched back when the
render ends, and after each frame the passes are lit and written as `<output>/ssdo_####.exr`
(SSDO layers, the finished frame `SSDO Combined`, camera; the passes with EXR Passes) and a PNG of the finished frame
in the scene's view transform, numbered as Blender numbers frames; the SSDO images are updated.
Every view layer rendered and every view (Stereo 3D's eyes, Multi-View's views) is captured and
lit on its own, with the camera of that view; their frames carry the layer's name (when there are
several) and the view's suffix after the number, as Blender names its per-view files.

The finished frame is the render's own image with its diffuse bounce swapped for SSDO's. The
render keeps its world, so its Diffuse Direct holds the world's light, traced: the recipe adds
the bounce only (world light counted once) and no world bake is needed, so nothing renders from
inside a render handler. The compositor runs for a frame before `render_post`, so the SSDO group
is bypassed during the job (the render's own output files hold the render as it is); when the job
ends in the UI, the group is wired back and the compositor runs again on the last frame, so the
Render Result shows that frame finished. An output that cannot be written stops the job before
its first frame (in `blender -b`, with exit code 2).
"""

import functools
import os
import shutil
import tempfile
from dataclasses import dataclass, replace

import bpy
from bpy.app.handlers import persistent

from ssdo_addon import SSDOInputError
from ssdo_addon.base.memory import check_frame_fits
from ssdo_addon.estimators.compiled_steps import load_compiled_steps_early
from ssdo_addon.files import exr_io, provenance
from ssdo_addon.files.passes import load_passes, with_denoised_indirect, with_world_direct
from ssdo_addon.lighting.frame_path import light_frame
from ssdo_addon.lighting.recipe import NORMAL_RENDER
from ssdo_addon.shot.records import ShotRecord

from .. import compat
from ..pipeline import pass_render, run, scene_inputs, world_apart, writeback
from ..pipeline.scene_state import SettingsGuard
from . import frame_capture, frame_context, main_thread
from .render_shot import ALONE_NOTE, RenderShot

_captures: dict = {}   # scene -> (guard, folder, names of the view layers rendered) while its render runs
_failed: dict = {}     # scene -> frames that could not be lit, while its render runs
_lit: dict = {}        # scene -> (frame, EXR path) of each frame lit, while its render runs
_shots: dict = {}      # scene -> render_shot.RenderShot, while its render runs with a Shot Window
_worlds: dict = {}     # scene -> its own world, hidden from surfaces while its Eevee render runs (or None)
_cancelled: set = set()   # scenes whose render was cancelled: steps still queued finish nothing
_IGNORED_PREFIX = "SSDO"
EXIT_INPUT_ERROR = 2


def _active(scene) -> bool:
    settings = getattr(scene, "ssdo", None)
    return settings is not None and settings.apply_on_render and not run.STATE.running


@persistent
def on_depsgraph_update(scene, depsgraph):
    """Any edit of the scene's data but our own images and node groups makes the cache stale."""
    if run.STATE.running:
        return
    world_tree = scene.world.node_tree if scene.world is not None else None
    for update in depsgraph.updates:
        data = update.id
        if isinstance(data, (bpy.types.Scene, bpy.types.World)) or (world_tree is not None and
                                                                    data.original == world_tree):
            continue  # scene settings and the world (its nodes too) are in the fingerprint / world key
        if data.name.startswith(_IGNORED_PREFIX):
            continue
        run.mark_dirty(scene.name_full)
        return


@persistent
def on_render_init(scene, *_):
    if run.STATE.running:
        return      # the add-on's own render (passes, Calibrate's reference): the user's nodes stay as set
    writeback.follow_engine(scene)          # every user's render: Eevee's frame passes the group unchanged
    if not _active(scene):
        return
    try:
        writeback.check_writable(writeback.frame_output_path(scene.ssdo.output_path, scene.frame_start, True))
    except SSDOInputError as error:
        _stop_job(scene, f"Apply on Render cannot write its frames: {error}")
        return
    try:
        check_frame_fits(*scene_inputs.render_size(scene), what=f"the render of scene '{scene.name}'")
    except SSDOInputError as error:
        _stop_job(scene, f"Apply on Render cannot light its frames: {error}")
        return
    layers = rendered_view_layers(scene)
    clash = _clashing_layer_names(layers)
    if clash:
        _stop_job(scene, f"Apply on Render cannot write its frames: view layers {clash} would write the same "
                         "files; rename one")
        return
    guard = SettingsGuard()
    folder = tempfile.mkdtemp(prefix="ssdo_frames_", dir=bpy.app.tempdir or None)
    try:
        # a shot needs the Vector pass, which Blender writes only without motion blur
        shot = scene.ssdo.shot_window > 0 and not scene.render.use_motion_blur
        if scene.ssdo.shot_window > 0 and not shot:
            print(f"SSDO: {ALONE_NOTE}", flush=True)
        for layer in layers:
            pass_render.enable_passes(guard, layer, frame=True)
            if shot:
                guard.set(layer, "use_pass_vector", True)      # what moves on its own (render_shot.py)
        frame_capture.install(guard, scene, layers, folder)
        writeback.bypass_group(guard, scene)
        world = _world_apart(guard, scene)
    except Exception:
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)
        raise
    _captures[scene.name_full] = (guard, folder, [layer.name for layer in layers])
    _worlds[scene.name_full] = world
    _cancelled.discard(scene.name_full)
    _failed[scene.name_full] = []
    _lit[scene.name_full] = []
    if shot:
        _shots[scene.name_full] = RenderShot(folder, scene.ssdo.shot_window)
    load_compiled_steps_early(scene.ssdo.kernel_settings())   # numba set up while the frames render


def _world_apart(guard, scene):
    """An Eevee render's world hidden from its surfaces for the job (world_apart.py): returns
    the scene's own world, which Cycles traces after each frame, or None where Eevee's frame
    keeps its world light (and is kept as rendered)."""
    reason = world_apart.reason_not_apart(scene, scene.ssdo)
    if reason is None:
        world = scene.world
        world_apart.hide_world_from_surfaces(guard, scene)
        return world
    if scene.render.engine.startswith("BLENDER_EEVEE"):
        print(f"SSDO: Eevee's frames are kept as rendered ({reason}): its world light cannot be "
              "traced apart", flush=True)
    return None


def rendered_view_layers(scene) -> list:
    """The view layers a render of `scene` makes: with Render Single Layer the active one, else
    every one switched on (none switched on: the first, which the capture then reads)."""
    context = bpy.context
    if scene.render.use_single_layer and context.scene == scene and context.view_layer is not None:
        return [context.view_layer]
    return [layer for layer in scene.view_layers if layer.use] or [scene.view_layers[0]]


def _layer_suffix(layer_names: list, name: str) -> str:
    """A view layer's part of its finished frames' names: none when it is the only one rendered,
    else '_' and its name made safe for a file name (bpy.path.clean_name)."""
    return "" if len(layer_names) == 1 else "_" + bpy.path.clean_name(name)


def _clashing_layer_names(layers) -> str:
    """'A.B' and 'A_B' where two layers' names are the same once made safe for a file name."""
    names = [layer.name for layer in layers]
    seen = {}
    for name in names:
        other = seen.setdefault(_layer_suffix(names, name), name)
        if other != name:
            return f"'{other}' and '{name}'"
    return ""


def _stop_job(scene, message: str) -> None:
    """A job that cannot deliver its frames fails visibly: in `blender -b` the process ends with
    exit code 2 before any frame renders (an exception in a handler is printed and ignored);
    in the UI the message goes to the panel's last report and the console."""
    print(f"SSDO: error: {message}", flush=True)
    scene.ssdo.last_report, scene.ssdo.last_summary = f"error: {message}", ""
    if bpy.app.background:
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        shutil.rmtree(bpy.app.tempdir, ignore_errors=True)
        os._exit(EXIT_INPUT_ERROR)


@persistent
def on_render_post(scene, *_):
    capture = _captures.get(scene.name_full)
    if capture is None or run.STATE.running:
        return
    _, folder, layer_names = capture
    frame, world = scene.frame_current, _worlds.get(scene.name_full)
    # a context view is rendered after the frame (frame_context.py), as the world traced apart is
    renders_after = frame_context.may_render(scene, scene.ssdo.kernel_settings())
    depsgraph = bpy.context.evaluated_depsgraph_get()
    # every layer's every view; the first layer's first view last, so that the SSDO images hold
    # it: the one the compositor group reads once the job ends. Every view's camera is read
    # before any is lit: in -b a view lit at once renders its context view, whose widened camera
    # the evaluated depsgraph would still hold
    frames_in = []
    for index, layer_name in reversed(list(enumerate(layer_names))):
        for view, view_suffix in reversed(scene_inputs.render_views(scene)):
            what = ", ".join(part for part in (layer_name if len(layer_names) > 1 else "", view) if part)
            frames_in.append((f"{frame} ({what})" if what else str(frame),
                              _FrameIn(frame, scene_inputs.rendered_camera(scene, depsgraph, view),  # a border: its window
                                       frame_capture.captured_file(folder, frame, index, view_suffix), layer_name,
                                       _layer_suffix(layer_names, layer_name) + view_suffix, world, folder)))
    for label, frame_in in frames_in:
        light = functools.partial(_light_or_record, scene, label, functools.partial(_light_frame, scene, frame_in))
        if world is None and not renders_after:
            light()          # NumPy alone on this thread; what changes Blender's data is handed over
        else:                # rendered once the render job has ended (at once in -b)
            main_thread.call(functools.partial(_unless_cancelled, scene, label, light, frame_in), after_render=True)


def _unless_cancelled(scene, label: str, step, frame_in) -> None:
    """A frame's step once the job has ended: after Esc, a frame that needs no render of its own
    (the world in its passes) is still lit, without the context view it was waiting for, as it
    was lit during the job before; one whose world is traced apart is left (the cancel returns)."""
    if scene.name_full not in _cancelled:
        step()
    elif frame_in.world is None:
        _light_or_record(scene, label, functools.partial(_light_frame, scene, frame_in, context_allowed=False))
    else:
        print(f"SSDO: frame {label}: not finished (the render was cancelled)", flush=True)


def _light_or_record(scene, label: str, light) -> None:
    """Run `light()`; a failure is printed and recorded, and the job goes on (it fails at its end)."""
    try:
        light()
    except SSDOInputError as error:
        print(f"SSDO: error: frame {label}: {error}", flush=True)
        _failed.setdefault(scene.name_full, []).append(label)
    except Exception as error:       # a full disk, a stuck worker, a bug: the job still fails visibly
        import traceback

        traceback.print_exc()
        print(f"SSDO: error: frame {label}: {type(error).__name__}: {error}", flush=True)
        _failed.setdefault(scene.name_full, []).append(label)


@persistent
def on_render_cancel(scene, *_):
    """Esc: the frames written stay as they are (each lit alone or already finished); none is
    finished now, so the cancel returns at once."""
    if run.STATE.running:
        return
    _cancelled.add(scene.name_full)
    on_render_done(scene, cancelled=True)


@persistent
def on_render_done(scene, *_, cancelled: bool = False):
    """The job's end, on the main thread once every frame handed over before it is done."""
    if run.STATE.running:
        return      # the add-on's own render (passes, the world traced apart): not a job of the user's
    main_thread.call(functools.partial(_job_done, scene, cancelled), after_render=True)
    if bpy.app.background:
        main_thread.run_pending()       # Blender 5: the frames' renders, now that the job has ended


def _job_done(scene, cancelled: bool) -> None:
    world_apart_job = _worlds.pop(scene.name_full, None) is not None
    shot = _shots.pop(scene.name_full, None)
    if shot is not None and scene.name_full in _captures and not cancelled:
        _light_or_record(scene, "of the shot", lambda: shot.finish_all(_publisher(scene)))
        if shot.alone:
            print(f"SSDO: {ALONE_NOTE}", flush=True)
    capture = _captures.pop(scene.name_full, None)
    failed = _failed.pop(scene.name_full, [])
    lit = _lit.pop(scene.name_full, [])
    if lit and not failed:       # the panel's Last Run: what the job lit and where it went
        frames = sorted({frame for frame, _ in lit})
        span = str(frames[0]) if len(frames) == 1 else f"{frames[0]}-{frames[-1]}"
        scene.ssdo.last_summary = ""
        scene.ssdo.last_report = (f"Apply on Render: {len(frames)} frame(s) lit ({span}); the last written to "
                                  f"{lit[-1][1]} and its PNG")
    if capture is not None:
        guard, folder, layer_names = capture
        guard.restore()
        shutil.rmtree(folder, ignore_errors=True)
        if scene.ssdo.output_compositor and not failed and compat.compositing_enabled(scene):
            # the group in place with the last frame's images (a scene where Render SSDO never ran
            # has none), so that the next composite of that frame is its finished frame; in the UI
            # the compositor runs again at once, on the Render Result. A scene that does not
            # composite is left so (4.x: wiring the group would switch its use_nodes on)
            wiring = writeback.setup_compositor(scene, writeback.scene_images(scene),
                                                scene.view_layers.get(layer_names[0]), world_apart=world_apart_job)
            for note in wiring.notes(scene):
                print(f"SSDO: {note}", flush=True)
            if not bpy.app.background:
                _recomposite(scene.name_full)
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


@dataclass
class _FrameIn:
    """One view layer's view of a frame the user's render made, as its handler captured it."""

    frame: int
    camera: object           # the camera of that view (a cropped border: its window)
    passes_path: str
    layer_name: str
    suffix: str              # after the frame number in the files' names
    world: object            # the scene's world, hidden from its Eevee render, for Cycles to trace; or None
    folder: str


def _light_frame(scene, frame_in: _FrameIn, context_allowed: bool = True):
    """Light one view layer's view of a frame the user's render made and write its finished frame."""
    settings, frame = scene.ssdo, frame_in.frame
    passes = pass_render.without_glossy_unless_sent(scene, load_passes(frame_in.passes_path))
    denoised = _denoised_indirect_light(frame_in.passes_path)
    if denoised is not None:
        passes = with_denoised_indirect(passes, denoised)
    os.unlink(frame_in.passes_path)
    kernel_settings = settings.kernel_settings()
    source = None
    if frame_in.world is not None:          # Eevee's lamps in the frame, Cycles' world apart
        with run.running():                 # the add-on's own render: its handlers stay out
            world = world_apart.traced_world_light(scene, frame_in.world, frame_in.layer_name, frame,
                                                   settings.pass_samples, settings.denoise_passes, frame_in.folder)
        passes = with_world_direct(passes, world)
        # the world apart (passes.frame_source), and still seen as the render's background
        source = replace(passes.frame_source(world_in_image=False), background_in_image=True,
                         film_transparent=scene.render.film_transparent)
    context, share, context_note = frame_context.context_view(
        scene, passes, frame_in.camera, kernel_settings, world=frame_in.world, layer_name=frame_in.layer_name,
        frame=frame, folder=frame_in.folder) if context_allowed else (None, 0.0, "no context view: cancelled")
    lit = light_frame(passes, frame_in.camera, kernel_settings, NORMAL_RENDER, frame=source,
                      film_transparent=scene.render.film_transparent, context=context,
                      own_light_inseparable=scene.render.engine != "CYCLES", ao=settings.ao_layer, reuse=True)
    path = writeback.frame_output_path(settings.output_path, frame, number_always=True, suffix=frame_in.suffix)
    lit.passes.layer = frame_in.layer_name
    lit_with = provenance.header(None, kernel_settings)
    if context is not None:
        lit_with[provenance.CONTEXT_VIEW_ATTRIBUTE] = share
    said = "; ".join(part for part in (context_note, lit.lighting.frame_note) if part)
    _write(scene, lit, path, lit_with, f"SSDO: frame {frame}: wrote {path} ({said})", context=context)
    _lit.setdefault(scene.name_full, []).append((frame, path))
    shot = _shots.get(scene.name_full)
    if shot is not None:
        extra = {"path": path, "lit_with": lit_with, "context": context}    # the context view: in its EXR again
        shot.add(frame_in.suffix, ShotRecord(frame, lit, extra=extra),
                 _publisher(scene))


def _write(scene, lit, path, lit_with, said: str, context=None) -> None:
    """A lit frame's images, EXR and PNG, as Apply on Render writes them, on the main thread (the
    compositor's group is wired once the job ends); `said` printed once they are written. context:
    the frame's context view, in the EXR with EXR Passes (as Render SSDO writes it)."""
    def write():
        writeback.publish(scene, lit.passes, lit.lighting, NORMAL_RENDER, lit.camera, path, compositor=False,
                          frame=lit.frame, lit_with=lit_with, context=context,
                          bounce_with_world=lit.frame is not None and lit.frame.world_light is not None)
        print(said, flush=True)
    main_thread.call(write)


def _publisher(scene):
    """How a frame finished with its shot's light is written over the one lit alone."""
    def publish(record, lit):
        _write(scene, lit, record.extra["path"], record.extra["lit_with"],
               f"SSDO: frame {record.frame}: {lit.notes[-1]}; wrote {record.extra['path']} again",
               context=record.extra.get("context"))
    return publish


# Settings renamed since files were saved with them: old name -> new (same type, same enum order).
RENAMED_SETTINGS = {"gbuffer_samples": "pass_samples", "gbuffer_engine": "pass_engine"}


@persistent
def on_load(*_):
    """File > Open and Revert: another file's (or the saved file's) passes must never come back,
    nor a step handed over for a scene of the file before; settings saved under their old names
    are carried over."""
    run.clear_cache()
    main_thread.clear()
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
             ("render_cancel", on_render_cancel))


def register():
    for name, function in _HANDLERS:
        getattr(bpy.app.handlers, name).append(function)


def unregister():
    for name, function in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while function in handlers:
            handlers.remove(function)
    main_thread.clear()
    run.clear_cache()
