"""The SSDO pipeline in Blender: passes -> kernel -> layers, as one plain synchronous call.

`SSDORun.stages()` is a generator that does one stage per step, so the interactive operator can
step it from a timer (and stop between stages on Esc) while batch jobs, farms and headless bpy
simply call `run()`. The passes of the last render are cached per scene and reused while only
kernel parameters change; any edit to the scene's data (seen by the depsgraph handler), its frame,
camera, resolution, view layer or pass settings invalidates them.
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import bpy

from ssdo_addon import ContextView, SSDOInputError
from ssdo_addon.base.memory import check_frame_fits as check_frame_fits_in_memory
from ssdo_addon.estimators import compiled_steps
from ssdo_addon.estimators.beyond_frame import continuing_share
from ssdo_addon.estimators.resolution import trace_factor
from ssdo_addon.files import provenance
from ssdo_addon.lighting.compute import trace_camera
from ssdo_addon.lighting.crop import crop
from ssdo_addon.lighting.frame_path import light_frame, report_lines
from ssdo_addon.lighting.recipe import AUTO_CONTEXT_VIEW, PassContents, context_share
from ssdo_addon.options import OPTIONS, pass_render_values
from ssdo_addon.scene.context import border_of

from . import overscan, pass_render, scene_inputs, writeback
from .scene_state import plain_copy
from .world_fingerprint import world_key

# The context view renders with this many times fewer samples than the pass render: its cells
# are the traced grid's, each the size of many frame pixels, and its light is far and second-order.
CONTEXT_SAMPLE_DIVISOR = 4
# Stereo 3D renders a view per eye; the pass render turns it off and renders the camera's own view.
STEREO_NOTE = "Stereo 3D: lit the camera's own view, which the composite gives to each eye"


@dataclass
class CachedPasses:
    fingerprint: tuple
    passes: object         # as rendered, with the guard band
    camera: object         # the camera they were rendered with
    border: tuple = (0, 0)
    frame_camera: object = None   # the frame's own camera (written to EXRs)
    frame: object = None          # frame.FrameSource: the image the finished frame is made from
    context: object = None        # ssdo_addon.ContextView around the frame, for `context_key`
    context_key: tuple = ()
    continuing: float | None = None   # beyond_frame.continuing_share of the passes, once measured


@dataclass
class _State:
    running: bool = False
    dirty: set = field(default_factory=set)
    cache: dict = field(default_factory=dict)
    renders: int = 0            # pass renders done this session (tests and the panel read it)
    folder: str | None = None

    def temp_folder(self) -> str:
        """Inside Blender's own session folder, which Blender removes when it quits (add-ons are
        not unregistered then), so cached passes never outlive the session."""
        if self.folder is None or not os.path.isdir(self.folder):
            self.folder = tempfile.mkdtemp(prefix="ssdo_passes_", dir=bpy.app.tempdir or None)
        return self.folder


STATE = _State()
# The settings the pass render's cache key reads (options.pass_render_values picks among them).
PASS_OPTION_NAMES = tuple(option.name for option in OPTIONS if option.group == "passes")


def clear_cache() -> None:
    STATE.cache.clear()
    STATE.dirty.clear()
    if STATE.folder and os.path.isdir(STATE.folder):
        shutil.rmtree(STATE.folder, ignore_errors=True)
    STATE.folder = None


class KernelCancelled(Exception):
    """Esc while the kernel ran on its worker thread."""


@contextlib.contextmanager
def running():
    """While the add-on renders for itself (its handlers then stay out), whatever happens; nested
    uses leave it as the outer one set it."""
    outer, STATE.running = STATE.running, True
    try:
        yield
    finally:
        STATE.running = outer


def has_cached(scene) -> bool:
    return scene.name_full in STATE.cache


def mark_dirty(scene_key: str) -> None:
    STATE.dirty.add(scene_key)


def context_refused(scene, kernel_settings) -> str | None:
    """Why no context view can be rendered for `scene` with these kernel settings, or None."""
    camera = scene.camera.data if scene.camera is not None else None
    return "it needs mode Bitmask" if kernel_settings.mode != "bitmask" else \
        "a panoramic camera has no wider view" if camera is not None and camera.type == "PANO" else \
        "it needs square pixels" if scene.render.pixel_aspect_x != scene.render.pixel_aspect_y else None


def auto_context_measures(scene, settings, kernel_settings) -> bool:
    """Whether Auto Context decides this run's context view from the pass render: it is on, no
    Context View and no Guard Band is set (the user's own choices of what lies past the border),
    and a context view can be rendered here."""
    return (settings.auto_context and settings.context_view <= 0 and settings.guard_band <= 0
            and context_refused(scene, kernel_settings) is None)


def check_frame_fits(scene, settings, kernel_settings) -> None:
    """Refused in one line, before any render, where the frame's lighting (with its guard band, and
    the largest context view this run could render) could not fit in the memory free here."""
    width, height = scene_inputs.render_size(scene)
    border_x, border_y = overscan.border_pixels(width, height, guard_band_rendered(scene, settings, kernel_settings))
    share = settings.context_view if settings.context_view > 0 else \
        AUTO_CONTEXT_VIEW if auto_context_measures(scene, settings, kernel_settings) else 0
    cells = 0
    if share > 0 and context_refused(scene, kernel_settings) is None:
        _, (side_x, side_y) = context_grid(SimpleNamespace(width=width, height=height), kernel_settings, share)
        factor = trace_factor(kernel_settings.resolution, height)
        cells = (-(-width // factor) + 2 * side_x) * (-(-height // factor) + 2 * side_y)
    check_frame_fits_in_memory(width + 2 * border_x, height + 2 * border_y, cells, what=f"the frame of scene '{scene.name}'")


def context_grid(camera, kernel_settings, share: float) -> tuple:
    """(trace factor, (cells per side)) of the context view `share` % around a frame seen by
    `camera`: the traced grid's cells, widened (overscan.context_cells)."""
    factor = trace_factor(kernel_settings.resolution, camera.height)
    return factor, overscan.context_cells(-(-camera.width // factor), -(-camera.height // factor), share)


def render_context_view(scene, view_layer, settings, keep_world: bool, grid: tuple, path: str, engine=None):
    """(ContextView, samples): the context view on `grid` (context_grid) rendered as the pass render
    is, with CONTEXT_SAMPLE_DIVISOR times fewer samples (`settings`: the scene's SSDO settings), by
    `engine` (default the run's pass engine)."""
    samples = max(1, settings.pass_samples // CONTEXT_SAMPLE_DIVISOR)
    engine = engine or pass_engine(scene, settings)
    passes, _, camera = pass_render.render_passes(scene, view_layer, engine, samples, path,
                                                  keep_world=keep_world, denoise=settings.denoise_passes,
                                                  context_view=grid)
    return ContextView(position=passes.position, normal=passes.normal, camera=camera, radiance=passes.sent,
                       mask=passes.mask, albedo=passes.reflectance), samples


def guard_band_rendered(scene, settings, kernel_settings) -> float:
    """The guard band the pass render gets: none where a context view set by the user covers it."""
    covered = settings.context_view > 0 and context_refused(scene, kernel_settings) is None
    return 0.0 if covered else settings.guard_band


def _fingerprint(scene, view_layer, settings, kernel_settings, camera, contents) -> tuple:
    """What the cached passes depend on: the file (another file's scene may share the name; the
    cache is also cleared on File > Open and Revert), the scene's settings and camera, and the
    world wherever a render holds it (world_rendered). Edits of the scene's data mark it dirty
    (handlers); the world's own edits are judged here, by what they do to its light."""
    # whether the passes hold the world's light (a traced world) is its own key: it decides what
    # SSDO adds, whatever the world is
    world = (contents.direct_has_world, world_key(scene.world) if world_rendered(scene, settings, contents) else None)
    declared = {name: getattr(settings, name) for name in PASS_OPTION_NAMES}
    declared["guard_band"] = round(guard_band_rendered(scene, settings, kernel_settings), 6)   # as rendered
    declared["pass_engine"] = pass_engine(scene, settings)
    return (bpy.data.filepath, render_settings_key(scene), scene.name_full, scene.frame_current, view_layer.name,
            pass_render_values(declared), scene.render.film_transparent, camera.width, camera.height,
            camera.world_to_camera.round(9).tobytes(), camera.world_to_ndc.round(9).tobytes(), world)


ENGINE_NAMES = {"CYCLES": "Cycles", "EEVEE": "Eevee"}


def pass_engine(scene, settings) -> str:
    """"CYCLES" or "EEVEE": the Pass Engine setting's, or with Scene's (the default) the scene's
    own, Eevee's passes for an Eevee scene and Cycles' for Cycles and any other engine."""
    if settings.pass_engine != "SCENE":
        return settings.pass_engine
    return "EEVEE" if scene.render.engine.startswith("BLENDER_EEVEE") else "CYCLES"


def world_rendered(scene, settings, contents) -> bool:
    """Whether the cached renders hold the world's light: a traced world's passes, and Cycles'
    filtered frame, whose background, glossy and transmission see the world in either world mode
    (pass_render.render_frame); Eevee's screen-space frame renders with a black world."""
    return contents.direct_has_world or (settings.filtered_frame and pass_engine(scene, settings) == "CYCLES")


# Render settings that change no pixel of the passes or the frame render.
_UNRENDERED = {"filepath", "frame_path", "use_lock_interface", "use_persistent_data", "threads_mode", "threads",
               "use_save_buffers", "preview_pixel_size", "display_mode"}


def render_settings_key(scene) -> str:
    """A digest of the scene's render, Cycles and Eevee settings: glossy bounces, the pixel filter,
    clamping, the denoiser... all reach the frame render (and some the pass render), and a scene's
    settings are not seen by the depsgraph handler."""
    import hashlib

    digest = hashlib.sha1()
    for owner in (scene.render, getattr(scene, "cycles", None), getattr(scene, "eevee", None)):
        if owner is None:
            continue
        for prop in owner.bl_rna.properties:
            if prop.identifier in _UNRENDERED or prop.type in ("POINTER", "COLLECTION") or prop.identifier == "rna_type":
                continue
            value = getattr(owner, prop.identifier, None)
            digest.update(repr((prop.identifier, plain_copy(value))).encode())
    return digest.hexdigest()


def _console(message: str) -> None:
    print(f"SSDO: {message}", flush=True)


def publish_lit(scene, view_layer, lit, path, contents, environment, context, lit_with):
    """A lit frame (frame_path.LitFrame) into the scene's images and compositor and, with `path`,
    its EXR and PNG (writeback.publish), as SSDORun lit it: `contents`, `environment`, `context`
    and `lit_with` are its SSDORun.written_by."""
    # a window's EXR holds no context view: it lines up with the whole frame's grid, and `passes`
    # then says it is left out
    return writeback.publish(scene, lit.passes, lit.lighting, contents, lit.camera, path, frame=lit.frame,
                             view_layer=view_layer, lit_with=lit_with,
                             context=context if lit.window is None else None)


class SSDORun:
    """One run for one scene and frame. report(level, message) shows messages to the user."""

    STAGES = ("Checking the scene", "Reading the world light", "Rendering passes", "Lighting", "Writing layers")

    def __init__(self, scene, view_layer=None, report=None, rerun_only=False, output_path=None,
                 progress=None, write: bool = True, motion: bool = False, lighting_in_thread: bool = False):
        self.scene = scene
        self.view_layer = view_layer or scene.view_layers[0]
        self.report = report or (lambda level, message: _console(message))
        self.rerun_only = rerun_only
        self.output_path = output_path
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.notes: list[str] = []
        self.written = None
        self.context_share = 0.0     # the context view's share this run rendered (or kept)
        self.lit = None              # frame_path.LitFrame: the passes, layers and frame it lit
        # write False: the run stops once the frame is lit, and `written_by` holds what writing it
        # takes (a shot finishes it with its neighbours' light first: pipeline/shot.py)
        self.write = write
        self.motion = motion         # the pass render's Vector pass too (a shot's frames)
        self.written_by: dict = {}
        # the kernel on a worker thread, its progress in `fraction` (the UI's modal run: _light)
        self.lighting_in_thread = lighting_in_thread
        self.fraction = 0.0
        self.cancel = False

    # What callers read of the frame lit (None before the Lighting stage).
    result = property(lambda self: self.lit.lighting if self.lit else None)
    passes = property(lambda self: self.lit.passes if self.lit else None)
    frame = property(lambda self: self.lit.frame if self.lit else None)

    @property
    def key(self) -> str:
        return self.scene.name_full

    def stages(self):
        """Do the work, one stage per step; always leaves the scene as it was. Each step's work is
        the add-on's own (its handlers stay out, its updates flushed before the step ends); between
        steps, where the modal operator lets the user edit, the handlers see the user's edits, so
        one then makes the cached passes stale for the next run."""
        settings = self.scene.ssdo
        kernel_settings = settings.kernel_settings()
        contents = PassContents.for_world_light(settings.world_light.lower(), pass_engine(self.scene, settings))
        work = self._stages(settings, kernel_settings, contents)
        try:
            while True:
                with running():
                    stage = next(work, None)
                    if stage is None:
                        return
                    self.view_layer.update()     # our own changes' updates, seen while running
                yield stage
        finally:
            with running():
                work.close()           # stopped between steps (Esc): its finally restores, as ours

    def _stages(self, settings, kernel_settings, contents):
        try:
            compiled_steps.load_compiled_steps_early(kernel_settings)   # numba set up beside the pass render
            yield self.STAGES[0]
            camera, fingerprint, fresh = self._check(settings, kernel_settings, contents)
            yield self.STAGES[1]
            environment = self._world_light(contents)
            if not fresh:
                yield self.STAGES[2]
                cached = self._render_passes(settings, kernel_settings, contents, camera, fingerprint)
            else:
                cached = STATE.cache[self.key]
                self.notes.append("passes: cached")
            context = self._context_view(settings, kernel_settings, contents, cached)
            yield self.STAGES[3]
            lit = yield from self._light(settings, kernel_settings, contents, environment, cached, context)
            self.written_by = dict(contents=contents, environment=environment, context=context,
                                   lit_with=self._lit_with(kernel_settings, environment, context))
            if not self.write:
                return
            yield self.STAGES[4]
            self.publish(lit)
        finally:
            # Restoring settings re-evaluates the scene; those updates are ours, not the user's.
            self.view_layer.update()

    def _check(self, settings, kernel_settings, contents):
        """The camera, the cache's fingerprint and whether the cached passes are fresh; everything
        that can refuse the run does so here, before any render."""
        start = time.perf_counter()
        check_frame_fits(self.scene, settings, kernel_settings)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        camera = scene_inputs.camera_from_scene(self.scene, depsgraph)
        fingerprint = _fingerprint(self.scene, self.view_layer, settings, kernel_settings, camera, contents) + \
            (self.motion,)
        cached = STATE.cache.get(self.key)
        fresh = cached is not None and cached.fingerprint == fingerprint and self.key not in STATE.dirty
        if self.rerun_only and not fresh:
            raise SSDOInputError("the scene changed since the last SSDO render (or there was none): "
                                 "use Render SSDO")
        output = self._output_path()
        if output:
            writeback.check_writable(output)      # before any render: never fail after the work
        if self.scene.render.use_multiview:
            self.notes.append(STEREO_NOTE)
        self.timings["check"] = time.perf_counter() - start
        return camera, fingerprint, fresh

    def _world_light(self, contents):
        """The world light SSDO brings (None where the passes trace it)."""
        start = time.perf_counter()
        environment = None
        if contents.direct_has_world and pass_engine(self.scene, self.scene.ssdo) == "EEVEE":
            # traced by Cycles beside Eevee's lamps (pass_render.render_passes); the world's own
            # radiance is still the background, which Eevee's black-world frame lacks
            environment, _ = scene_inputs.world_light(self.scene, report=lambda m: self.report("INFO", m))
            self.notes.append("world: traced by Cycles beside Eevee's lamps")
        elif contents.direct_has_world:
            self.notes.append("world: traced by the engine")
        else:
            environment, kind = scene_inputs.world_light(self.scene, report=lambda m: self.report("INFO", m))
            self.notes.append(f"world: screen space, {kind}")
        self.timings["world"] = time.perf_counter() - start
        return environment

    def _render_passes(self, settings, kernel_settings, contents, camera, fingerprint) -> CachedPasses:
        """The pass render (and the filtered frame's, when asked), cached for the next runs."""
        start = time.perf_counter()
        path = os.path.join(STATE.temp_folder(), f"passes_{abs(hash(self.key))}.exr")
        engine = pass_engine(self.scene, settings)
        self.notes.append(f"passes: {ENGINE_NAMES[engine]}")
        passes, border, render_camera = pass_render.render_passes(
            self.scene, self.view_layer, engine, settings.pass_samples, path,
            guard_band=guard_band_rendered(self.scene, settings, kernel_settings),
            keep_world=contents.direct_has_world,
            denoise=settings.denoise_passes, motion=self.motion)
        STATE.renders += 1
        self.timings["render"] = time.perf_counter() - start
        start = time.perf_counter()
        frame = None
        if settings.filtered_frame:
            frame = pass_render.render_frame(self.scene, self.view_layer, engine,
                                             settings.pass_samples, path.replace(".exr", "_frame.exr"),
                                             keep_world=contents.direct_has_world)
        if frame is not None and passes.world_direct is not None:      # the world's light, traced apart
            frame = replace(frame, world_light=crop(passes.world_direct, border))
        cached = CachedPasses(fingerprint, passes, render_camera, border, camera, frame)
        STATE.cache[self.key] = cached
        STATE.dirty.discard(self.key)
        if frame is not None:
            self.timings["frame render"] = time.perf_counter() - start
        return cached

    def _light(self, settings, kernel_settings, contents, environment, cached, context):
        """The frame lit and finished through the engine's one frame path (frame_path.light_frame):
        cropped to the frame inside the guard band, and to the render border's window when F12
        renders that alone. A generator: with `lighting_in_thread` the kernel runs on a worker
        thread (NumPy and numba release the GIL) and the stage is yielded again until it is done,
        so the UI's timer steps return at once: the interface redraws, the progress moves and Esc
        is read while the kernel runs (Esc stops it at its next tile: `cancel`)."""
        start = time.perf_counter()
        if not cached.passes.mask.any():
            raise SSDOInputError("nothing is visible from the camera: every pixel is background")
        # what is read of Blender's data is read here, on the main thread; the kernel reads none
        window = scene_inputs.cropped_window(self.scene)
        film_transparent, ao = self.scene.render.film_transparent, settings.ao_layer
        # without a frame render, the pass render's own image: aliased edges, no glossy bounce
        light = functools.partial(light_frame, cached.passes, cached.camera, kernel_settings, contents, environment,
                                  frame=cached.frame, film_transparent=film_transparent, ao=ao, context=context,
                                  reuse=True, border=cached.border, frame_camera=cached.frame_camera, window=window)
        if not self.lighting_in_thread:
            lit = light(progress=self.progress)
        else:
            with ThreadPoolExecutor(1, thread_name_prefix="ssdo-kernel") as worker:
                done = worker.submit(light, progress=self._kernel_progress)
                try:
                    while not done.done():
                        yield self.STAGES[3]
                except GeneratorExit:       # Esc: the kernel stops at its next tile, then the pool is left
                    self.cancel = True
                    raise
                lit = done.result()
        self.lit = lit
        self.notes += lit.notes
        self.timings["kernel"] = time.perf_counter() - start
        return lit

    def _kernel_progress(self, fraction: float) -> None:
        """The worker's progress, kept for the UI's timer to show; an Esc meanwhile stops the kernel."""
        if self.cancel:
            raise KernelCancelled("cancelled")
        self.fraction = fraction

    def _lit_with(self, kernel_settings, environment, context) -> dict:
        """What the frame was lit with, for its EXR's header (provenance.py)."""
        return {**provenance.header(environment, kernel_settings),
                **({provenance.CONTEXT_VIEW_ATTRIBUTE: self.context_share} if context is not None else {})}

    def publish(self, lit) -> None:
        """The Writing stage: `lit` (this run's frame, or it finished again with its shot's light)
        into the images, the compositor and the files, and the run's report."""
        if self.lit is not None and lit is not self.lit:
            self.notes += lit.notes[len(self.lit.notes):]      # what the shot added (frame_path.relit)
        self.lit = lit
        start = time.perf_counter()
        path = self._output_path()
        wiring = publish_lit(self.scene, self.view_layer, lit, path, **self.written_by)
        self.notes += wiring.notes(self.scene)
        self.written = path if not wiring.png else f"{path} and {os.path.basename(wiring.png)}"
        self.timings["write"] = time.perf_counter() - start
        settings = self.scene.ssdo
        settings.last_report = self.summary()
        settings.last_summary = "\n".join(report_lines(self.timings, self.notes, self.written))

    def _context_view(self, settings, kernel_settings, contents, cached):
        """The context view around the frame (rendered, or kept from the last run when the frame's
        passes and the traced grid are the same), or None when off or not possible here."""
        share = self._context_share(settings, kernel_settings, cached)
        if share <= 0:
            return None
        why_not = context_refused(self.scene, kernel_settings)
        if why_not:
            if settings.context_view > 0:          # asked for, not Auto Context's: say why not
                self.notes.append(f"context view: off ({why_not})")
            return None
        if settings.guard_band > 0:
            self.notes.append("guard band: not rendered, the context view covers it")
        grid = context_grid(cached.camera, kernel_settings, share)
        key = (cached.fingerprint,) + grid
        if cached.context_key == key:
            return cached.context
        if self.rerun_only:
            raise SSDOInputError("the context view must be rendered again (its Resolution or share changed): "
                                 "use Render SSDO")
        start = time.perf_counter()
        path = os.path.join(STATE.temp_folder(), f"context_{abs(hash(self.key))}.exr")
        context, samples = render_context_view(self.scene, self.view_layer, settings, contents.direct_has_world,
                                               grid, path)
        self.timings["context render"] = time.perf_counter() - start
        try:
            border_of(context.camera, trace_camera(cached.camera, kernel_settings))
        except SSDOInputError:
            # the render drew another camera than the one set up: an animated or driven lens or
            # shift wins over the settings guard, or a lens under Blender's 1 mm
            self.notes.append("context view: off (the camera rendered is not the frame's widened: "
                              "an animated or driven lens or shift?)")
            return None
        cached.context, cached.context_key = context, key
        self.notes.append(f"context view: {context.camera.width}x{context.camera.height}, {samples} samples")
        return cached.context

    def _context_share(self, settings, kernel_settings, cached) -> float:
        """Context View's share, or Auto Context's from the passes' continuing share (measured once
        per pass render, with the probe's own settings: beyond_frame.py), said in the report."""
        measured = auto_context_measures(self.scene, settings, kernel_settings)
        if measured and cached.continuing is None:
            passes = cached.passes
            cached.continuing = continuing_share(passes.position, passes.normal, cached.camera, passes.mask)
        self.context_share = context_share(settings.context_view, settings.auto_context,
                                           cached.continuing if measured else None)
        if measured:
            self.notes.append(f"Auto Context: {100 * cached.continuing:.1f} % of the view leaves the frame over "
                              "surfaces running past its border, " + (f"a {self.context_share:.0f} % context view"
                                                                     if self.context_share else "no context view"))
        return self.context_share

    def _output_path(self):
        settings = self.scene.ssdo
        return self.output_path or (writeback.frame_output_path(settings.output_path, self.scene.frame_current)
                                    if settings.output_exr else None)

    def run(self):
        for stage in self.stages():
            self.report("INFO", f"{stage}...")
        return self.result

    def summary(self, paths: bool = True) -> str:
        """Seconds per stage and what was done; `paths` False leaves out the file written (for a
        caller that names it itself)."""
        stages = ", ".join(f"{name} {seconds:.2f} s" for name, seconds in self.timings.items())
        notes = self.notes + ([f"wrote {self.written}"] if paths and self.written else [])
        return "; ".join([stages] + notes)
