"""The Blender half of the benchmark: sample scenes, Cycles renders, the add-on's own pipeline.

Imports bpy; loads the add-on from this source tree (as `python -m ssdo_blender render` runs it).
"""

from __future__ import annotations

import importlib
import os
import sys
import time
from pathlib import Path

import bpy
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_blends"
# Cycles Fast GI's AO distance for its contender, in scene units: pinned, so that its row does not
# move with the add-on's defaults (16 m covers the sample scenes).
FAST_GI_DISTANCE = 16.0

def addon():
    """The add-on package (`ssdo_blender`, installed by `pip install -e .`, else imported from this
    source tree under that name), registered once."""
    try:
        import ssdo_blender
    except ImportError:
        import importlib.util

        spec = importlib.util.spec_from_file_location("ssdo_blender", ROOT / "__init__.py",
                                                      submodule_search_locations=[str(ROOT)])
        ssdo_blender = importlib.util.module_from_spec(spec)
        sys.modules["ssdo_blender"] = ssdo_blender
        spec.loader.exec_module(ssdo_blender)
    if not hasattr(bpy.types.Scene, "ssdo"):
        ssdo_blender.register()
    import ssdo_blender.pipeline.overscan  # noqa: F401
    import ssdo_blender.pipeline.pass_render  # noqa: F401
    import ssdo_blender.pipeline.run  # noqa: F401  (the modules callers reach through the package)
    import ssdo_blender.pipeline.scene_inputs  # noqa: F401
    import ssdo_blender.pipeline.writeback  # noqa: F401
    return ssdo_blender


def open_scene(name: str, width: int, height: int):
    """A sample scene at the benchmark's resolution, specular off so every image is diffuse."""
    bpy.ops.wm.open_mainfile(filepath=str(SAMPLES / f"{name}.blend"))
    addon()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.cycles.device = "CPU"
    for material in bpy.data.materials:
        if material.use_nodes:
            for node in material.node_tree.nodes:
                if node.bl_idname == "ShaderNodeBsdfPrincipled":
                    for socket in ("Specular IOR Level", "Specular"):
                        if socket in node.inputs:
                            node.inputs[socket].default_value = 0.0
    return scene


def scene_file(name: str) -> Path:
    return SAMPLES / f"{name}.blend"


def _passes(path: str) -> dict:
    from ssdo_addon.files import exr_io

    exr = exr_io.open_exr(path)
    try:
        layer = exr_io.view_layers(exr)[0]
        out = {}
        for kind in ("combined", "position", "normal", "diffuse_color", "diffuse_direct", "diffuse_indirect",
                     "emission"):
            names = exr_io.find_pass(exr, layer, kind)
            if names:
                out[kind] = exr_io.read_pass(exr, names)[..., :3]
        return out
    finally:
        exr.close()


def _render_to_exr(scene, folder, tag, read=None) -> tuple[dict, float]:
    """Render the scene as it is set into a 32-bit multilayer EXR, read its passes back, remove it
    (`read(path)`, when given, is what is read instead)."""
    render = scene.render
    settings = render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    render.use_compositing = False
    path = os.path.join(folder, f"{tag}.exr")
    render.filepath = path
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - start
    passes = (read or _passes)(path)
    os.unlink(path)
    return passes, seconds


def render_production(scene, folder, samples, max_bounces) -> tuple:
    """A studio's own render: Cycles at `samples` with adaptive sampling and OpenImageDenoise on
    and Blender's default pixel filter, diffuse bounces only (specular is off in every benchmark
    scene), with the passes SSDO reads, as Apply on Render finds them. Returns (combined image,
    RenderPasses, wall seconds of the render, seconds of reading the passes as the add-on does)."""
    cycles = _diffuse_bounces_only(scene, samples, max_bounces, adaptive=True)
    cycles.use_denoising = True
    layer = scene.view_layers[0]
    _enable_read_passes(layer)
    package = addon()
    read_seconds = []

    def read(path):
        start = time.perf_counter()
        passes = importlib.import_module("ssdo_addon.files.passes").load_passes(path, view_layer=layer.name)
        read_seconds.append(time.perf_counter() - start)
        return _passes(path)["combined"], passes

    (combined, passes), seconds = _render_to_exr(scene, folder, f"production_{max_bounces}", read=read)
    return combined, passes, seconds, read_seconds[0]


def _diffuse_bounces_only(scene, samples, max_bounces, adaptive):
    """Cycles at `samples` with `max_bounces` diffuse bounces and nothing else (no glossy,
    transmission, volume or caustics); returns scene.cycles for the caller's own settings."""
    cycles = scene.cycles
    cycles.samples = samples
    cycles.use_adaptive_sampling = adaptive
    cycles.max_bounces = cycles.diffuse_bounces = max_bounces
    cycles.glossy_bounces = cycles.transmission_bounces = cycles.volume_bounces = 0
    cycles.caustics_reflective = cycles.caustics_refractive = False
    return cycles


def _enable_read_passes(layer, *extra):
    """The passes the add-on reads (its own list), and any others a contender scores."""
    for flag in addon().pipeline.pass_render.PASS_FLAGS + extra:
        setattr(layer, flag, True)


def render_cycles(scene, folder, samples, max_bounces=1, denoise=False, fast_gi=False, seed=0,
                  lamps=True, tag="render") -> tuple[dict, float]:
    """One Cycles render with the diffuse passes; returns (passes, wall seconds of the render)."""
    cycles = _diffuse_bounces_only(scene, samples, max_bounces, adaptive=False)
    cycles.seed = seed
    cycles.transparent_max_bounces = 8
    cycles.use_denoising = denoise
    cycles.filter_width = 0.01
    cycles.use_fast_gi = fast_gi
    if fast_gi:
        cycles.ao_bounces_render = 1
        scene.world.light_settings.distance = FAST_GI_DISTANCE
    for obj in scene.objects:
        if obj.type == "LIGHT":
            obj.hide_render = not lamps
    layer = scene.view_layers[0]
    _enable_read_passes(layer, "use_pass_diffuse_indirect")
    return _render_to_exr(scene, folder, tag)


def render_eevee(scene, folder, raytracing=False, tag="eevee") -> tuple[dict, float]:
    """Eevee's own image at its default settings (its GI: the world probe with horizon scan; with
    raytracing on, screen-space traced diffuse too); (passes, wall seconds, on software GL here)."""
    render = scene.render
    render.engine = addon().compat.eevee_engine_id()
    scene.eevee.use_raytracing = raytracing
    layer = scene.view_layers[0]
    _enable_read_passes(layer)
    return _render_to_exr(scene, folder, tag)


def ssdo_pass_render(scene, folder, samples, guard_band=0.0, keep_world=True, denoise=True, engine="CYCLES",
                     timing=None):
    """The add-on's own pass render (the product path), timed; keep_world as world light "traced".

    Returns (RenderPasses, seconds, border pixels, the camera the passes were rendered with).
    Given a dict as `timing`, sets timing["read"] to the seconds one more read of the pass file
    takes (the part of the pass render that is file I/O on this side)."""
    package = addon()
    scene.ssdo.pass_samples = samples
    path = os.path.join(folder, "ssdo_passes.exr")
    start = time.perf_counter()
    passes, border, camera = package.pipeline.pass_render.render_passes(
        scene, scene.view_layers[0], engine, samples, path, guard_band=guard_band, keep_world=keep_world,
        denoise=denoise)
    seconds = time.perf_counter() - start
    if timing is not None:
        start = time.perf_counter()
        importlib.import_module("ssdo_addon.files.passes").load_passes(path, view_layer=scene.view_layers[0].name)
        timing["read"] = time.perf_counter() - start
    os.unlink(path)
    return passes, seconds, border, camera


def crop(array, border):
    return importlib.import_module("ssdo_addon.lighting.crop").crop(array, border)


def ssdo_inputs(scene):
    """Camera and world light as the add-on reads them."""
    package = addon()
    inputs = package.pipeline.scene_inputs
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return inputs.camera_from_scene(scene, depsgraph), inputs.world_light(scene)[0]


def write_back_seconds(result, diffuse_color) -> float:
    package = addon()
    start = time.perf_counter()
    package.pipeline.writeback.write_images(bpy.context.scene, result, diffuse_color)
    return time.perf_counter() - start


def write_exr_seconds(path, passes, result, contents, camera) -> float:
    """The multilayer EXR a run writes (panel EXR on, the `render` command, a farm task) and its
    PNG preview of SSDO Lit, timed."""
    package = addon()
    start = time.perf_counter()
    package.pipeline.writeback.write_exr(path, passes, result, contents, camera)
    importlib.import_module("ssdo_addon.files.preview").write_preview(path + ".png", result.lit)
    seconds = time.perf_counter() - start
    os.unlink(path)
    os.unlink(path + ".png")
    return seconds


def mean_world_color(environment) -> np.ndarray:
    color = getattr(environment, "color", None)
    if color is not None:
        return np.asarray(color, np.float32)
    return np.asarray(environment.planes.mean(axis=1), np.float32)


def run_as_script(main) -> None:
    """A Blender benchmark's `__main__`: run main(), print what failed, remove Blender's session
    folder (its exit handlers are skipped), and leave by os._exit: bpy 4.5 can hang in its exit
    handlers (as bench/__main__.py)."""
    import traceback

    try:
        code = main()
    except BaseException:
        traceback.print_exc()
        code = 1
    from ssdo_blender.pipeline.console import remove_blender_session_folder

    remove_blender_session_folder()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code or 0)
