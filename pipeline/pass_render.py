"""Render the passes SSDO reads, as cheaply as they allow, and leave the scene as it was.

One render gives everything: Position, Normal, Diffuse Color, Depth and Emission need a single
sample without pixel filtering, and Diffuse Direct needs lamps with shadows but no bounces. So
the render uses the user's lamps, zero bounces, a pixel filter too narrow to blend neighbours
(every sample then sees the pixel centre, so the passes stay consistent at any sample count),
no Cycles denoiser, user compositing, sequencer, motion blur or border, and only the active
view layer. With Denoise Pass Light the compositor runs only the add-on's own denoising nodes
(pass_denoise.py; the user's nodes are muted for that render).

The world stays when its light is to be traced by the engine (world light "traced": Diffuse
Direct then holds it, with ray-traced shadows) and is swapped for a black one when SSDO brings
it in screen space (world light "screen"); recipe.PassContents states which the passes hold.
"""

from __future__ import annotations

import os
from dataclasses import replace

import bpy

from ssdo_addon.files import exr_io
from ssdo_addon.files.passes import as_rgba, load_passes, with_denoised_direct, with_world_direct

from .. import compat
from . import console, overscan, pass_denoise, scene_inputs
from .scene_state import SettingsGuard

PASS_FLAGS = ("use_pass_position", "use_pass_normal", "use_pass_diffuse_color", "use_pass_diffuse_direct",
              "use_pass_emit", "use_pass_z", "use_pass_glossy_color")
# Passes the user's view layer may have on that SSDO never reads: off for the pass render, so the
# file it writes and reads back holds only what is read (and Combined, which Blender always writes).
UNREAD_PASS_FLAGS = ("use_pass_mist", "use_pass_diffuse_indirect", "use_pass_glossy_direct",
                     "use_pass_glossy_indirect", "use_pass_transmission_direct",
                     "use_pass_transmission_indirect", "use_pass_transmission_color", "use_pass_ambient_occlusion",
                     "use_pass_shadow", "use_pass_uv", "use_pass_vector", "use_pass_object_index",
                     "use_pass_material_index", "use_pass_environment", "use_pass_cryptomatte_object",
                     "use_pass_cryptomatte_material", "use_pass_cryptomatte_asset")
NARROWEST_PIXEL_FILTER = 0.01
# The pass file is written once and read once, on this machine, straight away: compressing it
# only costs time (ZIP took a large part of the pass render's file time at 1280x960).
PASS_FILE_CODEC = "NONE"


# On the user's own render (Apply on Render) also its diffuse bounce, which SSDO's replaces.
FRAME_PASS_FLAGS = ("use_pass_diffuse_indirect",)


def sends_glossy(scene) -> bool:
    """Whether the senders' glossy side bounces (RenderPasses.sent): as in the scene's own Cycles
    render, where Reflective Caustics off leaves a glossy lobe out of its neighbours' bounce."""
    return scene.render.engine != "CYCLES" or getattr(scene.cycles, "caustics_reflective", True)


def without_glossy_unless_sent(scene, passes):
    """`passes` with their Glossy Color dropped where the scene sends no glossy light (sends_glossy)."""
    return passes if sends_glossy(scene) or passes.glossy_color is None else replace(passes, glossy_color=None)


def enable_passes(guard: SettingsGuard, view_layer, frame: bool = False) -> None:
    """Turn on the passes SSDO reads (the user's others stay as they are: this is also used on
    the user's own render, for Apply on Render, with `frame`: its diffuse bounce too)."""
    for flag in PASS_FLAGS + (FRAME_PASS_FLAGS if frame else ()):
        if hasattr(view_layer, flag):
            guard.set(view_layer, flag, True)


def only_read_passes(guard: SettingsGuard, view_layer) -> None:
    """For the add-on's own pass render: the passes SSDO reads and no others."""
    enable_passes(guard, view_layer)
    for flag in UNREAD_PASS_FLAGS:
        if getattr(view_layer, flag, False):
            guard.set(view_layer, flag, False)


def engine_settings(guard, scene, engine_choice: str, samples: int) -> None:
    """The pass engine at `samples`, with no sequencer, motion blur, border or Stereo 3D: the
    whole frame as the camera itself sees it, one view in one file (also Calibrate's reference,
    which must hold the same pixels)."""
    render = scene.render
    guard.set(render, "engine", compat.engine_id(engine_choice))
    if engine_choice == "CYCLES":
        guard.set(scene.cycles, "samples", samples)
    else:
        guard.set(scene.eevee, "taa_render_samples", samples)
    guard.set(render, "use_sequencer", False)
    guard.set(render, "use_motion_blur", False)
    guard.set(render, "use_border", False)
    guard.set(render, "use_multiview", False)      # a view per eye: files named per view, cameras offset
    guard.set(render, "use_single_layer", False)


def only_layer(guard, scene, view_layer) -> None:
    for layer in scene.view_layers:
        guard.set(layer, "use", layer == view_layer)


def _swap_in_black_world(guard, scene) -> None:
    """The scene's world swapped for one that gives no light; `guard` puts the world back, then
    removes the black one (registered first, so it runs last)."""
    world = compat.new_black_world("SSDO Black World")
    guard.on_restore(lambda: bpy.data.worlds.remove(world))
    guard.set(scene, "world", world)


def restore(guard) -> None:
    """Undo `guard`'s changes; one that cannot be undone is an error, never silent."""
    problems = guard.restore()
    if problems:
        raise RuntimeError("could not restore scene settings: " + "; ".join(problems))


def _render_to(scene, view_layer, path: str) -> None:
    if os.path.exists(path):
        os.unlink(path)
    with console.engine_output():
        bpy.ops.render.render(write_still=True, scene=scene.name, layer=view_layer.name)
    if not os.path.isfile(path):
        raise RuntimeError(f"the render did not write {path}")


def render_frame(scene, view_layer, engine_choice: str, samples: int, path: str, keep_world: bool = True):
    """The frame's own image for the finished frame: the scene's pixel filter, world, glossy,
    transmission and volume bounces and film, with no diffuse bounce (SSDO's takes its place), the
    pass engine at the pass samples, motion blur off, and Cycles' denoiser on (its settings the
    scene's). Returns a frame.FrameSource.

    keep_world False (a screen-space world light): the world's light must not reach diffuse
    surfaces, SSDO Direct brings it. Cycles hides the world from diffuse rays alone (the background,
    glossy and transmission still see it); Eevee renders with the pass render's black world and a
    transparent film, and the finished frame puts the world's radiance behind each pixel's coverage."""
    guard = SettingsGuard()
    hide_from_diffuse = not keep_world and engine_choice == "CYCLES" and scene.world is not None
    # Eevee's frame with the world kept has the world's light traced apart (render_passes): the
    # frame keeps Eevee's lamps, and the finished frame adds the world's light (FrameSource.world_light)
    eevee_world_apart = keep_world and engine_choice == "EEVEE"
    keep_world = keep_world and not eevee_world_apart
    black_world = not (keep_world or hide_from_diffuse)
    film_transparent = scene.render.film_transparent
    try:
        render = scene.render
        engine_settings(guard, scene, engine_choice, samples)
        if engine_choice == "CYCLES":
            guard.set(scene.cycles, "diffuse_bounces", 0)
            guard.set(scene.cycles, "use_denoising", True)
        if hide_from_diffuse:
            guard.set(scene.world.cycles_visibility, "diffuse", False)
        if black_world:
            _swap_in_black_world(guard, scene)
            guard.set(render, "film_transparent", True)
        guard.set(render, "use_compositing", False)
        only_layer(guard, scene, view_layer)
        for flag in PASS_FLAGS + UNREAD_PASS_FLAGS:
            if getattr(view_layer, flag, False):
                guard.set(view_layer, flag, False)
        guard.set(view_layer, "use_pass_diffuse_color", True)
        compat.set_multilayer_exr(guard, render.image_settings, codec=PASS_FILE_CODEC)
        guard.set(render, "use_file_extension", True)
        guard.set(render, "filepath", path)
        _render_to(scene, view_layer, path)
        frame = load_passes_frame(path, view_layer.name)
        os.unlink(path)
    finally:
        restore(guard)
    from ssdo_addon.files.passes import FrameSource

    return FrameSource(image=frame["combined"], diffuse_color=frame["diffuse_color"], diffuse_indirect=None,
                       world_in_image=keep_world, film_transparent=film_transparent,
                       background_in_image=keep_world or hide_from_diffuse)


def world_light_by_cycles(scene, view_layer, samples: int, path: str, guard_band: float, denoise: bool,
                          context_view=None):
    """(H, W, 3): the world's light on each pixel, before albedo, with Cycles' exact shadows (no
    lamp, no bounce, denoised as the pass render's light is), on the grid of the pass render with
    the same guard band or context view: what Eevee's passes lack."""
    passes, _, _ = render_passes(scene, view_layer, "CYCLES", samples, path, guard_band, True, denoise, context_view,
                                 lamps=False)
    return passes.diffuse_direct


def _world_alone(guard, scene) -> None:
    """No lamp renders, and no emitting surface is sampled as a light: the world's light alone.
    Every lamp's strength is 0 (its data: also the lamps of collection instances), and a lamp
    whose data is linked from a library, which cannot be changed, does not render."""
    for light in bpy.data.lights:
        if light.library is None and light.energy != 0.0:
            guard.set(light, "energy", 0.0)
    for obj in scene.objects:
        if obj.type == "LIGHT" and obj.data is not None and obj.data.library is not None and not obj.hide_render:
            guard.set(obj, "hide_render", True)
    for material in bpy.data.materials:
        settings = getattr(material, "cycles", None)
        if settings is not None and getattr(settings, "emission_sampling", "NONE") != "NONE":
            guard.set(settings, "emission_sampling", "NONE")


def load_passes_frame(path: str, layer: str) -> dict:
    """Combined (RGBA) and Diffuse Color of one view layer of a frame render's EXR."""
    exr = exr_io.open_exr(path)
    try:
        found = {kind: exr_io.find_pass(exr, layer, kind) for kind in ("combined", "diffuse_color")}
        missing = [kind for kind, names in found.items() if names is None]
        if missing:
            raise RuntimeError(f"the frame render wrote no {', '.join(missing)} pass to {path}")
        out = exr_io.read_passes(exr, found)
    finally:
        exr.close()
    out["combined"] = as_rgba(out["combined"])
    return out


def render_passes(scene, view_layer, engine_choice: str, samples: int, path: str, guard_band: float = 0.0,
                  keep_world: bool = True, denoise: bool = True, context_view=None, motion: bool = False,
                  lamps: bool = True):
    """Render `scene` from its camera into a multilayer EXR at `path` and read it.

    guard_band: border in percent of the frame (see overscan.py). context_view: (trace factor,
    cells per side): render the context view around the traced grid instead of the frame
    (overscan.apply_context). keep_world: False swaps the
    world for a black one, so that Diffuse Direct holds the lamps' light alone. denoise: Cycles'
    Diffuse Direct denoised by OpenImageDenoise (pass_denoise.py). motion: the Vector pass too
    (a shot's frames: what moves on its own, ssdo_addon/shot/motion.py). Returns (RenderPasses, border
    pixels, the camera the passes were rendered with), the camera read while the border is in place.

    Eevee with the world kept renders the lamps alone (Eevee's world light has no shadows) and
    Cycles the world's light beside it (world_light_by_cycles): Diffuse Direct is their sum, the
    world's share in RenderPasses.world_direct. lamps False: the world's light alone.
    """
    glossy = sends_glossy(scene)           # the scene's own, before the pass engine is set
    if engine_choice == "EEVEE" and keep_world:
        passes, border, camera = render_passes(scene, view_layer, engine_choice, samples, path, guard_band, False,
                                               denoise, context_view, motion)
        world = world_light_by_cycles(scene, view_layer, samples, path.replace(".exr", "_world.exr"), guard_band,
                                      denoise, context_view)
        return with_world_direct(passes, world), border, camera
    guard = SettingsGuard()
    try:
        render = scene.render
        engine_settings(guard, scene, engine_choice, samples)
        if engine_choice == "CYCLES":
            cycles = scene.cycles
            guard.set(cycles, "use_denoising", False)
            guard.set(cycles, "max_bounces", 0)
            guard.set(cycles, "filter_width", NARROWEST_PIXEL_FILTER)
            if hasattr(cycles, "use_adaptive_sampling"):     # every pixel its samples: even noise
                guard.set(cycles, "use_adaptive_sampling", False)
        else:
            guard.set(render, "filter_size", NARROWEST_PIXEL_FILTER)
        if not keep_world:
            _swap_in_black_world(guard, scene)
            guard.set(render, "film_transparent", True)    # its Combined's alpha: where the world shows
        if not lamps:
            _world_alone(guard, scene)
        guard.set(render, "use_compositing", False)
        only_layer(guard, scene, view_layer)
        only_read_passes(guard, view_layer)
        if motion:
            guard.set(view_layer, "use_pass_vector", True)
        compat.set_multilayer_exr(guard, render.image_settings, codec=PASS_FILE_CODEC)
        guard.set(render, "use_file_extension", True)
        guard.set(render, "filepath", path)  # a still gets no frame number: written as given
        width, height = scene_inputs.render_size(scene)
        if context_view is not None:
            overscan.apply_context(guard, scene, width, height, *context_view)
            border = (0, 0)
        else:
            border = overscan.apply(guard, scene, width, height, guard_band)
        denoised = denoise and engine_choice == "CYCLES"
        if denoised:
            pass_denoise.install(guard, scene, view_layer, os.path.dirname(path))
        view_layer.update()     # the evaluated camera, from this layer's depsgraph (a timer's step has no window)
        camera = scene_inputs.camera_from_scene(scene, view_layer.depsgraph)
        _render_to(scene, view_layer, path)
        passes = load_passes(path, view_layer=view_layer.name)
        if denoised:
            denoised_path = pass_denoise.written(os.path.dirname(path))
            if denoised_path is None:
                raise RuntimeError("the pass render's denoiser wrote no file")
            exr = exr_io.open_exr(denoised_path)
            try:
                light = exr_io.read_pass(exr, [f"{pass_denoise.SLOT}.{c}" for c in "RGB"])
            finally:
                exr.close()
                os.unlink(denoised_path)
            passes = with_denoised_direct(passes, light)
        return (passes if glossy else replace(passes, glossy_color=None)), border, camera
    finally:
        try:
            restore(guard)
        finally:
            pass_denoise.clear(os.path.dirname(path))
