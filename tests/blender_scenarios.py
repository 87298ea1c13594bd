"""Scenarios run in a fresh Python with PyPI bpy: install the built extension zip the way a user
does, then drive it. Each prints one JSON line `RESULT {...}` that tests/test_blender.py checks.

    python tests/blender_scenarios.py SCENARIO ZIP WORKDIR
"""

import importlib
import json
import os
import sys
import time
from pathlib import Path

SCENARIO, ZIP, WORKDIR = sys.argv[1], sys.argv[2], Path(sys.argv[3])
os.environ["BLENDER_USER_RESOURCES"] = str(WORKDIR / "user")   # keep away from the real profile

import bpy  # noqa: E402
import numpy as np  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[1] / "sample_blends"
result: dict = {"version": bpy.app.version_string}


def install():
    bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
    result["enabled"] = "bl_ext.user_default.ssdo" in bpy.context.preferences.addons
    addon = importlib.import_module("bl_ext.user_default.ssdo")
    engines = sorted(name for name, module in sys.modules.items()
                     if name.split(".")[-1] == "ssdo_addon" and module is not None)
    result["engine_names"] = engines                # one: the wheel's `ssdo_addon`, never a copy in the add-on
    result["engine_file"] = sys.modules["ssdo_addon"].__file__ if "ssdo_addon" in sys.modules else None
    return addon


def open_sample(name, width=64, height=48):
    bpy.ops.wm.open_mainfile(filepath=str(SAMPLES / f"{name}.blend"))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.ssdo.pass_samples = 4
    scene.ssdo.samples = 8
    scene.ssdo.ao_layer = True          # the tests read it
    scene.ssdo.exr_passes = True        # and re-light the EXRs
    return scene


# Switched on for good when the compositor group is wired in: it reads them from every render.
COMPOSITOR_PASSES = ("use_pass_diffuse_color", "use_pass_diffuse_indirect", "use_pass_normal")


def snapshot(scene):
    """Everything the pipeline touches temporarily; must be identical before and after."""
    render, cycles = scene.render, scene.cycles
    kept = COMPOSITOR_PASSES if getattr(getattr(scene, "ssdo", None), "output_compositor", False) else ()
    layers = {layer.name: {flag: getattr(layer, flag) for flag in dir(layer) if flag.startswith("use_pass")
                           and flag not in kept} | {"use": layer.use} for layer in scene.view_layers}
    return {"engine": render.engine, "samples": cycles.samples, "filter": round(cycles.filter_width, 6),
            "bounces": cycles.max_bounces, "denoise": cycles.use_denoising, "filepath": render.filepath,
            "format": render.image_settings.file_format, "depth": render.image_settings.color_depth,
            "codec": getattr(render.image_settings, "exr_codec", None),
            "compositing": render.use_compositing, "sequencer": render.use_sequencer,
            "border": render.use_border, "motion_blur": render.use_motion_blur,
            "film_transparent": render.film_transparent, "diffuse_bounces": cycles.diffuse_bounces,
            "view": (scene.view_settings.view_transform, scene.view_settings.look),
            "world": scene.world.name if scene.world else None, "worlds": len(bpy.data.worlds),
            "scenes": len(bpy.data.scenes), "layers": layers, "eevee_samples": scene.eevee.taa_render_samples,
            "resolution": (render.resolution_x, render.resolution_y, render.resolution_percentage),
            "camera": (scene.camera.data.lens, scene.camera.data.shift_x, scene.camera.data.shift_y,
                       scene.camera.data.ortho_scale) if scene.camera else None}


def image_pixels(name):
    image = bpy.data.images[name]
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    return pixels


def image_stats(name):
    image = bpy.data.images.get(name)
    if image is None:
        return None
    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(-1, 4)[:, :3]
    return {"size": list(image.size), "finite": bool(np.isfinite(rgb).all()), "max": float(rgb.max()),
            "mean": rgb.mean(axis=0).tolist(), "min": float(rgb.min())}


def compositor_tree_of(scene):
    return scene.compositing_node_group if hasattr(scene, "compositing_node_group") else scene.node_tree


def compositor(scene):
    tree = compositor_tree_of(scene)
    if tree is None:
        return None
    group = tree.nodes.get("SSDO Group")
    outputs = [n for n in tree.nodes if n.bl_idname in ("CompositorNodeComposite", "NodeGroupOutput")]
    # the group feeds the output, straight or through nodes after it (4.x's own Reroute, the user's)
    output_fed_by_group = group is not None and any(group.name in nodes_upstream(n) for n in outputs)
    return {"nodes": sorted(n.name for n in tree.nodes), "links": len(tree.links),
            "group": group is not None and group.node_tree is not None, "wired": output_fed_by_group}


def nodes_upstream(node):
    """The names of the nodes that feed `node` through any chain of links."""
    found, todo = set(), [link.from_node for s in node.inputs for link in s.links]
    while todo:
        feeder = todo.pop()
        if feeder.name not in found:
            found.add(feeder.name)
            todo.extend(link.from_node for s in feeder.inputs for link in s.links)
    return found


def run_operator(name):
    try:
        getattr(bpy.ops.ssdo, name)()
        return "ok"
    except RuntimeError as error:
        return str(error)


def scenario_render():
    """Every sample scene: layers present and finite, compositor wired, settings restored,
    cached passes reused, no duplicate nodes."""
    addon = install()
    pipeline = addon.pipeline.run
    scenes = {}
    for name in ("cornell_box", "outdoor_sky", "object_on_ground"):
        scene = open_sample(name)
        # passes SSDO does not read are off for its pass render, and back on afterwards
        scene.view_layers[0].use_pass_mist = scene.view_layers[0].use_pass_glossy_direct = True
        before = snapshot(scene)
        renders = pipeline.STATE.renders
        entry = {"run": run_operator("render")}
        entry["restored"] = snapshot(scene) == before
        entry["renders"] = pipeline.STATE.renders - renders
        entry["images"] = {n: image_stats(n) for n in ("SSDO Direct", "SSDO Indirect", "SSDO AO", "SSDO Lit")}
        entry["compositor"] = compositor(scene)
        entry["report"] = scene.ssdo.last_report
        scene.ssdo.samples = 12                       # a kernel parameter only
        entry["update"] = run_operator("update")
        entry["render_again"] = run_operator("render")
        entry["renders_after_reruns"] = pipeline.STATE.renders - renders
        entry["compositor_again"] = compositor(scene)
        entry["restored_after_reruns"] = snapshot(scene) == before
        scene.ssdo.world_light = "SCREEN"
        entry["screen"] = run_operator("render")
        entry["screen_direct"] = image_stats("SSDO Direct")
        entry["screen_report"] = scene.ssdo.last_report
        scenes[name] = entry
    result["scenes"] = scenes


def scenario_guard_band():
    """With a guard band the passes are rendered wider and the layers cropped to the frame; the
    border changes the image near the frame edges only, and every setting comes back."""
    install()
    scene = open_sample("cornell_box")
    scene.camera.data.shift_x = 0.05          # shift must be kept right through the overscan
    run_operator("render")
    plain = image_stats("SSDO AO")
    albedo_plain = image_pixels("SSDO Diffuse Color")
    before = snapshot(scene)
    scene.ssdo.guard_band = 20.0
    result["run"] = run_operator("render")
    result["restored"] = snapshot(scene) == before
    result["plain"], result["guarded"] = plain, image_stats("SSDO AO")
    # The albedo is noise-free: if the crop is aligned to the pixel, both frames hold the same one.
    result["albedo_difference"] = float(np.abs(image_pixels("SSDO Diffuse Color") - albedo_plain).mean())
    result["report"] = scene.ssdo.last_report


def scenario_calibrate():
    """Calibrate fits radius, bounce and thickness to a small reference, lowering the error, and
    changes nothing else."""
    install()
    scene = open_sample("cornell_box")
    scene.ssdo.radius, scene.ssdo.bounce = 0.1, 0.5
    result["start_thickness"] = scene.ssdo.thickness
    before = snapshot(scene)
    result["run"] = run_operator("calibrate")
    result["restored"] = snapshot(scene) == before
    result["radius"], result["bounce"] = scene.ssdo.radius, scene.ssdo.bounce
    result["thickness"] = scene.ssdo.thickness
    result["report"] = scene.ssdo.last_report


def scenario_calibrate_held_out():
    """Calibrate at the defaults (four bounces), then both settings scored on a view it was not
    fitted on (the camera turned 12 degrees), against a Cycles render with the same bounces."""
    import math
    import tempfile

    addon = install()                  # before the engine is imported: the extension's own
    from ssdo_addon.base.metrics import interior_mask, relative_rmse
    from ssdo_addon.lighting.recipe import PassContents, light_passes

    scene = open_sample("cornell_box", 96, 72)
    scene.ssdo.pass_samples = 16
    default = scene.ssdo.kernel_settings()
    result["run"] = run_operator("calibrate")
    calibrated = scene.ssdo.kernel_settings()
    result["fitted"] = [calibrated.radius, calibrated.bounce, calibrated.thickness]
    scene.camera.rotation_euler[2] += math.radians(12)
    layer = scene.view_layers[0]
    pass_render, calibrate = addon.pipeline.pass_render, addon.operators.calibrate
    contents = PassContents.for_world_light(scene.ssdo.world_light.lower(), "CYCLES")
    with tempfile.TemporaryDirectory(dir=WORKDIR) as folder:
        passes, _, camera = pass_render.render_passes(scene, layer, "CYCLES", 16, os.path.join(folder, "passes.exr"),
                                                      keep_world=contents.direct_has_world, denoise=True)
        scene.cycles.samples = 256
        reference = calibrate._reference(scene, layer, folder, default.diffuse_bounces)
    environment = None if contents.direct_has_world else addon.pipeline.scene_inputs.world_light(scene)[0]
    scored = interior_mask(passes.mask)
    error = lambda settings: relative_rmse(light_passes(passes, camera, settings, contents, environment).lit,
                                           reference, scored)
    result["default_error"], result["calibrated_error"] = error(default), error(calibrated)


def scenario_calibrate_border():
    """Calibrate fits the whole frame whatever the render border (cropped or not), and puts the
    border and every other setting back."""
    addon = install()
    settings_key = addon.pipeline.run.render_settings_key
    scene = open_sample("cornell_box", 64, 48)
    scene.ssdo.pass_samples = 2
    render = scene.render
    render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y = 0.25, 0.75, 0.25, 0.75
    result["fits"], result["runs"], result["restored"] = {}, {}, {}
    for name, border, crop in (("none", False, False), ("cropped", True, True), ("uncropped", True, False)):
        render.use_border, render.use_crop_to_border = border, crop
        scene.ssdo.radius, scene.ssdo.bounce, scene.ssdo.thickness = 0.5, 1.0, 0.1
        before = (snapshot(scene), settings_key(scene))
        result["runs"][name] = run_operator("calibrate")
        result["restored"][name] = (snapshot(scene), settings_key(scene)) == before
        result["fits"][name] = [scene.ssdo.radius, scene.ssdo.bounce, scene.ssdo.thickness]


def scenario_stereo():
    """With Stereo 3D on, Render SSDO lights the camera's own view, as with it off, says so, and
    turns Stereo 3D back on."""
    addon = install()
    scene = open_sample("cornell_box", 32, 24)
    scene.render.use_multiview = True
    before = (snapshot(scene), addon.pipeline.run.render_settings_key(scene))
    result["stereo"] = run_operator("render")
    result["restored"] = (snapshot(scene), addon.pipeline.run.render_settings_key(scene)) == before
    result["stereo_report"] = scene.ssdo.last_report
    stereo = image_pixels("SSDO Lit").copy()
    scene.render.use_multiview = False
    result["mono"] = run_operator("render")
    result["mono_report"] = scene.ssdo.last_report
    result["lit_stereo_vs_mono"] = float(np.abs(image_pixels("SSDO Lit") - stereo).max())
    result["lit_mean"] = float(stereo.reshape(-1, 4)[:, :3].mean())


def scenario_own_renders_keep_the_mutes():
    """The add-on's own renders (Calibrate's, a Render SSDO without the compositor) leave the SSDO
    group's Indirect Denoise as the user's last render set it."""
    install()
    scene = open_sample("cornell_box", 32, 24)
    scene.cycles.use_denoising = True
    result["render"] = run_operator("render")
    denoise = compositor_tree_of(scene).nodes["SSDO Indirect Denoise"]
    result["muted"] = {"after render": denoise.mute}
    result["calibrate"] = run_operator("calibrate")
    result["muted"]["after calibrate"] = denoise.mute
    scene.ssdo.output_compositor = False
    result["render_without_compositor"] = run_operator("render")
    result["muted"]["after render without compositor"] = denoise.mute


def rerun_after_each(edits: dict) -> dict:
    """{name: what Re-run Kernel says} after each edit, each made on a freshly rendered scene."""
    said = {}
    for name, edit in edits.items():
        run_operator("render")
        edit()
        bpy.context.view_layer.update()
        said[name] = run_operator("update")
    return said


def scenario_cache():
    """A scene edit invalidates the cache; kernel-only changes do not."""
    addon = install()
    pipeline = addon.pipeline.run
    scene = open_sample("cornell_box")
    result["first"] = run_operator("render")
    renders = pipeline.STATE.renders
    scene.ssdo.radius = 0.3
    result["kernel_change"] = run_operator("update")
    bpy.data.objects["Tall Block"].location.x += 0.2
    bpy.context.view_layer.update()
    result["update_after_edit"] = run_operator("update")
    result["render_after_edit"] = run_operator("render")
    result["renders"] = pipeline.STATE.renders - renders
    # hiding, re-materialising and re-lighting are edits too
    edits = {"hide": lambda: setattr(bpy.data.objects["Tall Block"], "hide_render", True),
             "material": lambda: _first_principled(bpy.data.materials[0]).inputs["Base Color"]
             .__setattr__("default_value", (0.1, 0.9, 0.1, 1.0)),
             "light": lambda: setattr(next(l for l in bpy.data.lights), "energy",
                                      next(l for l in bpy.data.lights).energy * 2),
             "glossy bounces": lambda: setattr(scene.cycles, "glossy_bounces", scene.cycles.glossy_bounces + 1),
             "pixel filter": lambda: setattr(scene.cycles, "filter_width", 2.5)}
    result["edits"] = rerun_after_each(edits)
    scene.frame_set(scene.frame_current + 1)
    result["update_after_frame_change"] = run_operator("update")


def scenario_world_edits():
    """Screen-space world light, Cycles passes and the filtered frame (whose background sees the
    world): moving a world node renders nothing again; a world setting that reaches the frame
    (the background hidden from the camera, its strength) makes the cached renders stale."""
    install()
    scene = open_sample("outdoor_sky", 32, 24)
    scene.ssdo.world_light = "SCREEN"
    world = scene.world
    background = next(node for node in world.node_tree.nodes if node.bl_idname == "ShaderNodeBackground")
    result["first"] = run_operator("render")
    edits = {"moved node": lambda: setattr(background, "location", (background.location.x + 80, 0)),
             "camera visibility": lambda: setattr(world.cycles_visibility, "camera", False),
             "strength": lambda: setattr(background.inputs["Strength"], "default_value",
                                         background.inputs["Strength"].default_value * 2)}
    result["edits"] = rerun_after_each(edits)


def scenario_edit_between_stages():
    """Stepped as the modal operator steps it (one stage per timer event), a run's own changes
    leave the cache fresh, and an edit of the user's between two stages makes it stale."""
    addon = install()
    pipeline = addon.pipeline.run
    scene = open_sample("cornell_box", 32, 24)

    def step(edit_at=None):
        for stage in pipeline.SSDORun(scene, bpy.context.view_layer).stages():
            if stage == edit_at:                   # the passes are rendered; the UI takes events now
                bpy.data.objects["Tall Block"].hide_render = True
                bpy.context.view_layer.update()
        return scene.name_full in pipeline.STATE.dirty

    result["dirty_after_plain_run"] = step()
    result["update_after_plain_run"] = run_operator("update")
    result["dirty_after_edit"] = step(edit_at="Lighting")
    lit = image_pixels("SSDO Lit").copy()
    result["update_after_edit"] = run_operator("update")
    renders = pipeline.STATE.renders
    result["render_after_edit"] = run_operator("render")
    result["renders"] = pipeline.STATE.renders - renders
    result["lit_changed"] = float(np.abs(image_pixels("SSDO Lit") - lit).max())
    # Esc after the pass render (more samples: rendered again): settings back, and no edit seen
    scene.ssdo.pass_samples += 1
    before = snapshot(scene)
    stages = pipeline.SSDORun(scene, bpy.context.view_layer).stages()
    result["cancelled_at"] = next(stage for stage in stages if stage == "Lighting")
    stages.close()
    result["restored_after_cancel"] = snapshot(scene) == before
    result["dirty_after_cancel"] = scene.name_full in pipeline.STATE.dirty
    kernel_on_a_worker_thread(pipeline, scene)


def kernel_on_a_worker_thread(pipeline, scene):
    """The modal run's kernel on a worker thread: the Lighting stage comes back while it runs, the
    bits are the synchronous run's, and Esc (the generator closed) stops it with the scene restored."""
    scene.ssdo.samples = 12
    run_operator("render")
    synchronous = image_pixels("SSDO Lit").copy()
    scene.ssdo.samples = 16
    run_operator("update")                  # another frame lit in between: nothing reused below
    scene.ssdo.samples = 12
    stages = list(pipeline.SSDORun(scene, bpy.context.view_layer, lighting_in_thread=True).stages())
    result["thread_lighting_steps"] = stages.count("Lighting")
    result["thread_same_bits"] = bool(np.array_equal(image_pixels("SSDO Lit"), synchronous))
    scene.ssdo.samples = 20
    before = snapshot(scene)
    run = pipeline.SSDORun(scene, bpy.context.view_layer, lighting_in_thread=True)
    stages = run.stages()
    while next(stages) != "Lighting":
        pass
    next(stages)                            # the kernel is running on its thread now
    start = time.perf_counter()
    stages.close()
    result["thread_cancel_seconds"] = time.perf_counter() - start
    result["thread_cancelled"] = run.cancel and run.lit is None
    result["thread_restored"] = snapshot(scene) == before


def _first_principled(material):
    return next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")


def scenario_failure():
    """A failure mid-run (the pass render cannot write its file) leaves every setting as it was."""
    addon = install()
    pipeline = addon.pipeline.run
    scene = open_sample("cornell_box")
    before = snapshot(scene)
    blocker = WORKDIR / "not_a_folder"
    blocker.write_text("")
    pipeline.STATE.folder = str(blocker)                # the passes EXR cannot be written there
    pipeline.STATE.temp_folder = lambda: str(blocker / "x")
    result["run"] = run_operator("render")
    result["restored"] = snapshot(scene) == before
    result["before"], result["after"] = before, snapshot(scene)
    # the images failing while the EXR is written beside them (writeback.publish): no EXR is left,
    # neither where it goes nor where it was staged
    pipeline.STATE.folder = None
    del pipeline.STATE.temp_folder                      # the method again
    out = WORKDIR / "published"
    scene.ssdo.output_exr = True
    scene.ssdo.output_path = str(out) + "/"
    writeback = addon.pipeline.writeback
    make_images = writeback.write_images
    writeback.write_images = lambda *args: (_ for _ in ()).throw(RuntimeError("the images failed"))
    result["images_failed_run"] = run_operator("render")
    result["after_images_failed"] = sorted(p.name for p in out.iterdir()) if out.exists() else []
    writeback.write_images = make_images
    result["published_run"] = run_operator("render")
    result["published"] = sorted(p.name for p in out.iterdir())


def scenario_errors():
    addon = install()
    unsaved = bpy.context.scene                  # the startup file, never saved: '//' is nowhere yet
    unsaved.ssdo.output_exr = True
    result["unsaved_output"] = run_operator("render")
    scene = open_sample("cornell_box")
    blocker = WORKDIR / "a_file"
    blocker.write_text("")
    scene.ssdo.output_exr = True
    scene.ssdo.output_path = str(blocker / "out.exr")          # a folder that cannot exist
    before = snapshot(scene)
    renders = addon.pipeline.run.STATE.renders
    result["unwritable"] = run_operator("render")
    result["unwritable_renders"] = addon.pipeline.run.STATE.renders - renders   # none: checked first
    result["unwritable_restored"] = snapshot(scene) == before
    scene.ssdo.output_path = ""                                  # not the process's working folder
    result["empty_output"] = run_operator("render")
    result["empty_output_renders"] = addon.pipeline.run.STATE.renders - renders
    scene.ssdo.output_exr = False
    camera = scene.camera
    scene.camera = None
    result["no_camera"] = run_operator("render")
    scene.camera = camera
    camera.data.type = "PANO"
    result["panoramic"] = run_operator("render")
    camera.data.type = "PERSP"
    camera.rotation_euler = (-1.5707963, 0, 0)         # looking straight up, out of the box: nothing
    scene.camera.location = (0, 0, 50)
    result["nothing_visible"] = run_operator("render")


def scenario_world_bake():
    """A non-uniform world is baked once and cached until it changes."""
    install()
    scene = open_sample("object_on_ground")
    scene.ssdo.world_light = "SCREEN"            # a traced world needs no bake at all
    nodes = scene.world.node_tree.nodes
    sky = nodes.new("ShaderNodeTexGradient")
    scene.world.node_tree.links.new(sky.outputs["Color"], nodes["Background"].inputs["Color"])
    result["first"] = run_operator("render")
    result["first_report"] = scene.ssdo.last_report
    result["second"] = run_operator("render")
    result["second_report"] = scene.ssdo.last_report
    result["direct"] = image_stats("SSDO Direct")


def _world_light_chain(scene):
    """Gradient -> Color Ramp -> RGB Curves -> a node group (Mix inside) -> Background, and an
    environment image on a Mix's second input: the nodes whose settings world_key must read."""
    tree = scene.world.node_tree
    nodes = tree.nodes
    gradient, ramp, curves = (nodes.new(kind) for kind in ("ShaderNodeTexGradient", "ShaderNodeValToRGB",
                                                              "ShaderNodeRGBCurve"))
    ramp.color_ramp.elements[0].color = (0.1, 0.1, 0.1, 1)
    ramp.color_ramp.elements[1].color = (0.2, 0.2, 0.2, 1)
    group_tree = bpy.data.node_groups.new("Tint", "ShaderNodeTree")
    group_tree.interface.new_socket("Color", in_out="INPUT", socket_type="NodeSocketColor")
    group_tree.interface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    inside = group_tree.nodes.new("ShaderNodeMix")
    inside.name, inside.data_type = "Tint Mix", "RGBA"
    inside.inputs["Factor"].default_value = 0.0
    group_in, group_out = group_tree.nodes.new("NodeGroupInput"), group_tree.nodes.new("NodeGroupOutput")
    group_tree.links.new(group_in.outputs[0], inside.inputs[6])
    group_tree.links.new(inside.outputs[2], group_out.inputs[0])
    group = nodes.new("ShaderNodeGroup")
    group.node_tree = group_tree
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = bpy.data.images.new("Sky Image", 8, 4, float_buffer=True)
    tree.links.new(gradient.outputs["Fac"], ramp.inputs["Fac"])
    tree.links.new(ramp.outputs["Color"], curves.inputs["Color"])
    tree.links.new(curves.outputs["Color"], group.inputs[0])
    tree.links.new(group.outputs[0], nodes["Background"].inputs["Color"])
    return {"gradient": gradient, "ramp": ramp, "curves": curves, "group": group, "inside": inside,
            "environment": environment}


def scenario_world_fingerprint():
    """The world key changes with every setting that can change the world's light and not with the
    editor's layout; end to end, a Color Ramp made brighter re-bakes the world map."""
    addon = install()
    world_key = addon.pipeline.world_fingerprint.world_key
    scene = open_sample("object_on_ground", 32, 24)
    scene.ssdo.world_light = "SCREEN"
    chain = _world_light_chain(scene)
    ramp, curves, inside = chain["ramp"], chain["curves"], chain["inside"]
    layout = {"location": lambda: setattr(ramp, "location", (300.0, -120.0)),
              "label": lambda: setattr(ramp, "label", "Sky Ramp"),
              "select": lambda: setattr(ramp, "select", not ramp.select),
              "width": lambda: setattr(curves, "width", curves.width + 40),
              "hide": lambda: setattr(curves, "hide", True),
              "custom colour": lambda: setattr(ramp, "use_custom_color", True),
              "group inside moved": lambda: setattr(inside, "location", (50.0, 50.0))}
    light = {"ramp stop colour": lambda: setattr(ramp.color_ramp.elements[1], "color", (4.0, 4.0, 4.0, 1)),
             "ramp stop position": lambda: setattr(ramp.color_ramp.elements[1], "position", 0.6),
             "ramp interpolation": lambda: setattr(ramp.color_ramp, "interpolation", "CONSTANT"),
             "gradient type": lambda: setattr(chain["gradient"], "gradient_type", "RADIAL"),
             "texture mapping": lambda: setattr(chain["gradient"].texture_mapping, "rotation", (0.0, 0.0, 1.0)),
             "curve point": lambda: setattr(curves.mapping.curves[3].points[1], "location", (1.0, 0.5)),
             "group's mix blend": lambda: setattr(inside, "blend_type", "MULTIPLY"),
             "group's mix factor": lambda: setattr(inside.inputs["Factor"], "default_value", 0.5),
             "image's file": lambda: setattr(chain["environment"].image, "filepath", "//sky.exr"),
             "image's colour space": lambda: setattr(chain["environment"].image.colorspace_settings, "name",
                                                     "Non-Color"),
             "link muted": lambda: setattr(scene.world.node_tree.links[0], "is_muted", True),
             "world camera visibility": lambda: setattr(scene.world.cycles_visibility, "camera", False)}
    key = world_key(scene.world)
    result["layout_changes_key"], result["light_changes_key"] = {}, {}
    for table, changed in ((layout, result["layout_changes_key"]), (light, result["light_changes_key"])):
        for name, edit in table.items():
            edit()
            changed[name], key = world_key(scene.world) != key, world_key(scene.world)
    # end to end, the reviewer's case: the ramp alone, its stops made 20x brighter
    scene = open_sample("object_on_ground", 32, 24)
    scene.ssdo.world_light = "SCREEN"
    ramp = _world_light_chain(scene)["ramp"]
    result["first"] = run_operator("render")
    result["first_report"] = scene.ssdo.last_report
    lit = image_pixels("SSDO Lit").reshape(-1, 4)[:, :3].copy()
    ramp.location = (500.0, 500.0)
    result["moved"] = run_operator("render")
    result["moved_report"] = scene.ssdo.last_report
    ramp.color_ramp.elements[0].color = (2.0, 2.0, 2.0, 1)
    ramp.color_ramp.elements[1].color = (4.0, 4.0, 4.0, 1)
    result["brighter"] = run_operator("render")
    result["brighter_report"] = scene.ssdo.last_report
    brighter = image_pixels("SSDO Lit").reshape(-1, 4)[:, :3]
    result["lit_mean"], result["brighter_lit_mean"] = float(lit.mean()), float(brighter.mean())


def scenario_animation():
    """Apply on Render: an animation render writes SSDO per frame, numbered, and restores passes."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.ssdo.apply_on_render = True
    scene.ssdo.exr_passes = False        # the default: the layers and the finished frame, no passes
    scene.ssdo.exr_codec = "PIZ"
    scene.ssdo.output_path = str(WORKDIR / "frames") + "/"
    scene.frame_start, scene.frame_end = 1, 2
    scene.cycles.samples = 2
    scene.render.filepath = str(WORKDIR / "render_")
    scene.render.image_settings.file_format = "PNG"
    before = snapshot(scene)
    bpy.ops.render.render(animation=True)
    result["frames"] = sorted(p.name for p in (WORKDIR / "frames").iterdir())
    result["restored"] = snapshot(scene) == before
    result["leftover_capture_nodes"] = [n.name for n in (compositor_tree_of(scene).nodes if compositor_tree_of(scene)
                                                         else []) if n.name.startswith("SSDO Capture")]
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(WORKDIR / "frames" / "ssdo_0002.exr")
    result["channels"] = sorted(exr.channels)
    result["has_camera"] = exr_io.camera_from_attributes(exr) is not None
    ao = exr.read(next(n for n in exr.channels if n.endswith("SSDO AO.X")))
    exr.close()
    import OpenImageIO as oiio
    reader = oiio.ImageInput.open(str(WORKDIR / "frames" / "ssdo_0002.exr"))
    result["compression"] = reader.spec().getattribute("compression")
    reader.close()
    result["ao_range"] = [float(ao.min()), float(ao.max())]


def scenario_animation_shot():
    """Apply on Render over a camera move with a sliding crate (moving_crate.blend): with the
    Shot Window (3, the default) and without (0), the same render otherwise."""
    install()
    from ssdo_addon.files import exr_io
    from ssdo_addon.files.passes import load_passes

    layers = {}
    for window in (3, 0):
        scene = open_sample("moving_crate", 64, 36)
        scene.ssdo.apply_on_render = True
        scene.ssdo.shot_window = window
        scene.ssdo.output_path = str(WORKDIR / f"window_{window}") + "/"
        scene.frame_start, scene.frame_end = 1, 3
        scene.cycles.samples = 4
        scene.render.filepath = str(WORKDIR / f"render_{window}_")
        scene.render.image_settings.file_format = "PNG"
        before = snapshot(scene)
        bpy.ops.render.render(animation=True)
        result[f"restored_{window}"] = snapshot(scene) == before
        result[f"files_{window}"] = sorted(p.name for p in (WORKDIR / f"window_{window}").iterdir())
        path = WORKDIR / f"window_{window}" / "ssdo_0002.exr"
        exr = exr_io.open_exr(path)
        layers[window] = np.stack([exr.read(f"ViewLayer.SSDO Indirect.{c}") for c in "RGB"], -1)
        exr.close()
        colour = load_passes(path, frame=False).diffuse_color
    # the crate's colour (0.8, 0.8, 0.78) is the only one with less blue than red; its inside pixels
    crate = (colour[..., 0] > 0.76) & (colour[..., 2] < 0.99 * colour[..., 0])
    inside = crate & np.roll(crate, 1, 0) & np.roll(crate, -1, 0) & np.roll(crate, 1, 1) & np.roll(crate, -1, 1)
    room = (colour.max(axis=-1) > 0) & ~crate
    result["crate_pixels"] = int(inside.sum())
    result["crate_difference"] = float(np.abs(layers[3][inside] - layers[0][inside]).max())
    result["room_difference"] = float(np.abs(layers[3][room] - layers[0][room]).mean() / layers[0][room].mean())


def scenario_static_frames():
    """A static camera on a static scene gives bit-identical SSDO frames (no flicker): the
    sample pattern is fixed in screen space and the pass render's noise does not move."""
    install()
    scene_path = WORKDIR / "static.blend"
    open_sample("object_on_ground", 48, 36)
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_path))
    import importlib
    batch = importlib.import_module("bl_ext.user_default.ssdo.commands.batch")
    written = batch.render_frames(str(scene_path), str(WORKDIR / "frames"), [1, 2], log=lambda message: None)
    from ssdo_addon.files import exr_io
    layers = []
    for path in written:
        exr = exr_io.open_exr(path)
        layers.append({n: exr.read(n).tobytes() for n in exr.channels if "SSDO" in n})
        exr.close()
    result["frames"] = [Path(p).name for p in written]
    frame_channels = [n for n in layers[0] if not n.startswith(exr_io.CONTEXT_LAYER + ".")]
    result["identical"] = layers[0] == layers[1] and len(frame_channels) == 14   # 3 + 3 + 1 + 3 + RGBA
    # Auto Context's view around the frame (the ground runs past its border), held in the EXR alike
    result["context_channels"] = len(layers[0]) - len(frame_channels)


def scenario_pass_file():
    """The pass render's own file: uncompressed (written once, read once) and holding only the
    passes SSDO reads (and Combined), whatever else the user's view layer has on."""
    import OpenImageIO as oiio

    addon = install()
    scene = open_sample("cornell_box")
    layer = scene.view_layers[0]
    layer.use_pass_mist = layer.use_pass_diffuse_indirect = True
    path = str(WORKDIR / "passes.exr")
    passes, _, _ = addon.pipeline.pass_render.render_passes(scene, layer, "CYCLES", 2, path, denoise=False)
    source = oiio.ImageInput.open(path)
    channels = []
    subimage = 0
    while source.seek_subimage(subimage, 0):
        channels += list(source.spec().channelnames)
        result.setdefault("compression", []).append(source.spec().getattribute("compression"))
        subimage += 1
    source.close()
    result["channels"] = channels
    result["mask_pixels"] = int(passes.mask.sum())
    # the senders' glossy side (Glossy Color): what they send beyond their diffuse light and emission
    result["glossy_share"] = float(passes.sent[passes.mask].sum() / passes.radiance[passes.mask].sum() - 1.0)
    scene.cycles.caustics_reflective = False         # the scene's own bounce leaves the glossy lobe out
    plain, _, _ = addon.pipeline.pass_render.render_passes(scene, layer, "CYCLES", 2, path, denoise=False)
    result["glossy_share_without_caustics"] = float(plain.sent[plain.mask].sum() / plain.radiance[plain.mask].sum() - 1)
    result["user_passes_back"] = bool(layer.use_pass_mist and layer.use_pass_diffuse_indirect and layer.use_pass_combined)


def scenario_eevee():
    """The passes rendered by Eevee (small: software GL is slow here), for an Eevee scene at the
    default Pass Engine (the scene's), then Cycles' once the scene renders with Cycles: the room
    lit by the sun through a window, whose sky reaches it through the window alone."""
    addon = install()
    scene = open_sample("window_interior", 48, 36)
    scene.render.engine = addon.compat.eevee_engine_id()
    result["pass_engine"] = scene.ssdo.pass_engine
    before = snapshot(scene)
    result["run"] = run_operator("render")
    result["restored"] = snapshot(scene) == before
    result["ao"] = image_stats("SSDO AO")
    result["world_light"] = scene.ssdo.world_light
    result["context_view"] = scene.ssdo.context_view
    result["report"] = scene.ssdo.last_report
    result["eevee_mean"] = float(image_pixels("SSDO Combined").reshape(-1, 4)[:, :3].mean())
    eevee_frames_by_apply_on_render(scene)
    scene.render.engine = "CYCLES"
    result["cycles_run"] = run_operator("render")
    result["cycles_report"] = scene.ssdo.last_report
    result["cycles_mean"] = float(image_pixels("SSDO Combined").reshape(-1, 4)[:, :3].mean())


def eevee_frames_by_apply_on_render(scene):
    """F12 with Apply on Render on the Eevee scene (its world hidden from surfaces, Cycles tracing
    it after the frame). Eevee's own frame, its world light unshadowed, is several times brighter
    (5.7x on 5.3, bench/results/eevee_frames_apply.md): not rendered again here (CI's time)."""
    worlds_before = sorted(w.name for w in bpy.data.worlds)
    scenes_before = sorted(s.name for s in bpy.data.scenes)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = str(WORKDIR / "f12.exr")     # Blender's own file; Apply on Render's goes to output_path
    scene.eevee.taa_render_samples = 4     # the user's F12 at 64 samples: over a minute on software GL here
    before = snapshot(scene)
    images_before = sorted(image.name for image in bpy.data.images)
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "eevee_auto") + "/"
    rendered = []
    count = lambda rendered_scene, *_: rendered.append(rendered_scene.name)
    bpy.app.handlers.render_init.append(count)
    bpy.ops.render.render(write_still=True)
    bpy.app.handlers.render_init.remove(count)
    result["apply_rendered"] = rendered
    # one frame's images, as Render SSDO left them; none for the scene that traced the world
    result["apply_new_images"] = sorted(set(image.name for image in bpy.data.images) - set(images_before))
    scene.ssdo.apply_on_render = False
    frame = read_layers(WORKDIR / "eevee_auto" / "ssdo_0001.exr", names=("SSDO Combined",))["SSDO Combined"]
    result["apply_mean"] = float(frame[..., :3].mean())
    result["apply_context"] = exr_attribute(WORKDIR / "eevee_auto" / "ssdo_0001.exr", "ssdoContextView")
    result["apply_blender_5"] = bpy.app.version >= (5, 0, 0)
    result["apply_pngs"] = sorted(p.name for p in (WORKDIR / "eevee_auto").iterdir())
    result["apply_restored"] = (snapshot(scene) == before and sorted(w.name for w in bpy.data.worlds) == worlds_before
                                and sorted(s.name for s in bpy.data.scenes) == scenes_before)


def read_layers(path, names=("SSDO Lit", "SSDO Direct", "SSDO Indirect", "SSDO AO", "Diffuse Direct",
                              "Diffuse Color")):
    """{pass name: (H, W, C) array} of an EXR this add-on wrote."""
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(path)
    try:
        layer = next(n for n in exr.channels if ".SSDO " in n).split(".SSDO ")[0]
        out = {}
        for name in names:
            channels = sorted((n for n in exr.channels if n.startswith(f"{layer}.{name}.")),
                              key=lambda n: "RGBAXYZ".find(n[-1]))
            if channels:
                out[name] = exr_io.read_pass(exr, channels)
        return out
    finally:
        exr.close()


def exr_attribute(path, name):
    """One header attribute of an EXR (None when it has none)."""
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(path)
    try:
        return exr.attributes.get(name)
    finally:
        exr.close()


def relative_rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2) / max(np.mean(b ** 2), 1e-20)))


def set_world_strength(scene, strength):
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = strength


def match_pass_render(scene):
    """The user's own render set up as the add-on's pass render is, so both give the same passes."""
    cycles = scene.cycles
    cycles.samples = scene.ssdo.pass_samples
    cycles.max_bounces = 0
    cycles.filter_width = 0.01
    cycles.use_denoising = False
    cycles.use_adaptive_sampling = False


def scenario_black_world():
    """The pass render's black world is black on every Blender line: with the world swapped out,
    Diffuse Direct equals a render whose own world gives no light (the lamps alone)."""
    addon = install()
    pass_render = addon.pipeline.pass_render
    from ssdo_addon.files.passes import load_passes
    scene = open_sample("object_on_ground", 48, 36)
    layer = scene.view_layers[0]
    swapped, kept, lamps_only = (str(WORKDIR / f"{n}.exr") for n in ("swapped", "kept", "lamps_only"))
    pass_render.render_passes(scene, layer, "CYCLES", 4, swapped, keep_world=False, denoise=False)
    pass_render.render_passes(scene, layer, "CYCLES", 4, kept, keep_world=True, denoise=False)
    set_world_strength(scene, 0.0)
    pass_render.render_passes(scene, layer, "CYCLES", 4, lamps_only, keep_world=True, denoise=False)
    direct = {name: load_passes(path).diffuse_direct for name, path in
              (("swapped", swapped), ("kept", kept), ("lamps_only", lamps_only))}
    result["swapped_vs_lamps_only"] = float(np.abs(direct["swapped"] - direct["lamps_only"]).max())
    result["world_share"] = float(direct["kept"].mean() / direct["lamps_only"].mean() - 1.0)
    # The pass light denoised (OpenImageDenoise in the pass render's compositor) is closer to a
    # converged pass than the raw one at the same samples. A File Output node of the user's own
    # must write nothing meanwhile.
    set_world_strength(scene, 1.0)
    tree, user_file = None, WORKDIR / "user_output"
    from bl_ext.user_default.ssdo import compat
    tree = compat.compositor_tree(scene)
    user_node = tree.nodes.new("CompositorNodeOutputFile")
    if hasattr(user_node, "base_path"):
        user_node.base_path = str(user_file) + "/"
    else:
        user_node.directory = str(user_file) + "/"
    nodes_before = sorted(n.name for n in tree.nodes)
    denoised, _, _ = pass_render.render_passes(scene, layer, "CYCLES", 4, str(WORKDIR / "denoised.exr"))
    converged, _, _ = pass_render.render_passes(scene, layer, "CYCLES", 512, str(WORKDIR / "converged.exr"),
                                                denoise=False)
    raw = load_passes(kept)
    light = lambda passes: passes.diffuse_direct[raw.mask]
    result["error_raw"] = relative_rmse(light(raw), light(converged))
    result["error_denoised"] = relative_rmse(light(denoised), light(converged))
    result["user_output_written"] = user_file.exists()
    result["nodes_restored"] = sorted(n.name for n in tree.nodes) == nodes_before
    result["left_in_folder"] = sorted(p.name for p in WORKDIR.iterdir() if p.name.startswith("ssdo_denoised"))


def scenario_apply_on_render():
    """Apply on Render over a 3-frame animation with a moving object: each frame's files hold that
    frame's lighting (as a one-shot Render SSDO of it), the world's light enters once, and the
    composite is the render as it is."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.ssdo.denoise_passes = False        # Apply on Render lights the render's passes as rendered
    scene.ssdo.shot_window = 0               # each frame alone, as a one-shot (the shot: scenario_animation_shot)
    match_pass_render(scene)
    monkey = next(o for o in scene.objects if o.type == "MESH" and o.name.startswith("Suzanne"))
    for frame, x in ((1, -0.6), (3, 0.6)):
        monkey.location.x = x
        monkey.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.filepath = str(WORKDIR / "render_")
    scene.render.image_settings.file_format = "PNG"
    run_operator("render")                                   # puts the SSDO group in the compositor
    result["group_before"] = compositor(scene)
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "auto") + "/"
    bpy.ops.render.render(animation=True)
    result["group_after"] = compositor(scene)
    scene.ssdo.apply_on_render = False
    scene.ssdo.output_exr = True
    errors, lagged = [], []
    auto = [read_layers(WORKDIR / "auto" / f"ssdo_{f:04d}.exr") for f in (1, 2, 3)]
    # Auto Context decided on each frame as Render SSDO decides (the ground runs past the border)
    result["context_attributes"] = [exr_attribute(WORKDIR / "auto" / f"ssdo_{f:04d}.exr", "ssdoContextView")
                                    for f in (1, 2, 3)]
    result["blender_5"] = bpy.app.version >= (5, 0, 0)
    scene.ssdo.auto_context = result["context_attributes"][0] is not None     # the one-shot decides alike
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        scene.ssdo.output_path = str(WORKDIR / "oneshot") + "/"
        run_operator("render")
        oneshot = read_layers(WORKDIR / "oneshot" / f"ssdo_{frame:04d}.exr")
        errors.append(relative_rmse(auto[frame - 1]["SSDO Lit"], oneshot["SSDO Lit"]))
        if frame > 1:
            lagged.append(relative_rmse(auto[frame - 2]["SSDO Lit"], oneshot["SSDO Lit"]))
    result["errors"], result["lagged"] = errors, lagged
    result["pngs"] = sorted(p.name for p in (WORKDIR / "auto").iterdir() if p.suffix == ".png")
    # The world once: what the world adds to SSDO Lit is what it adds to the render's direct
    # light (x albedo), plus its small bounce; counted twice it would be about double.
    scene.frame_set(1)
    scene.ssdo.apply_on_render = True
    scene.frame_start = scene.frame_end = 1
    lit = {}
    for strength in (0.0, 1.0):
        set_world_strength(scene, strength)
        scene.ssdo.output_path = str(WORKDIR / f"world_{strength:g}") + "/"
        bpy.ops.render.render(animation=True)
        lit[strength] = read_layers(WORKDIR / f"world_{strength:g}" / "ssdo_0001.exr")
    added = lit[1.0]["SSDO Lit"] - lit[0.0]["SSDO Lit"]
    traced = (lit[1.0]["Diffuse Direct"] - lit[0.0]["Diffuse Direct"]) * lit[1.0]["Diffuse Color"]
    result["world_ratio"] = float(added.mean() / traced.mean())


def scenario_lighting_statement():
    """`passes` on the add-on's traced (world kept) and black-world pass EXRs gives the same lit
    image when told which it got, and the layers of Render SSDO's own EXR come back bit for bit."""
    install()
    from ssdo_addon.commands.cli import main
    scene = open_sample("object_on_ground", 48, 36)
    scene.ssdo.pass_samples = 64
    scene.ssdo.output_exr = True
    lit = {}
    for choice in ("TRACED", "SCREEN"):
        scene.ssdo.world_light = choice
        scene.ssdo.output_path = str(WORKDIR / f"{choice}.exr")
        run_operator("render")
        written = read_layers(WORKDIR / f"{choice}.exr")
        relit = WORKDIR / f"{choice}_relit.exr"
        background = scene.world.node_tree.nodes["Background"].inputs
        world = [c * background["Strength"].default_value for c in background["Color"].default_value[:3]]
        extra = ["--world-color", ",".join(repr(c) for c in world)] if choice == "SCREEN" else []
        code = main(["passes", str(WORKDIR / f"{choice}.exr"), "-o", str(relit), "-q", "--ao-layer", "--samples",
                     str(scene.ssdo.samples)] + extra)
        again = read_layers(relit)
        result[f"{choice}_code"] = code
        result[f"{choice}_bit_identical"] = all(np.array_equal(written[n], again[n]) for n in
                                                ("SSDO Lit", "SSDO Direct", "SSDO Indirect", "SSDO AO"))
        combined = read_layers(WORKDIR / f"{choice}.exr", names=("SSDO Combined",))["SSDO Combined"]
        result[f"{choice}_combined_max_difference"] = float(np.abs(
            read_layers(relit, names=("SSDO Combined",))["SSDO Combined"] - combined).max())
        lit[choice] = written["SSDO Lit"]
    result["traced_vs_screen"] = relative_rmse(lit["SCREEN"], lit["TRACED"])
    wrong = WORKDIR / "wrong.exr"
    main(["passes", str(WORKDIR / "TRACED.exr"), "-o", str(wrong), "-q", "--direct-without-world",
          "--world-color", "1,1,1", "--samples", str(scene.ssdo.samples)])
    result["told_wrong_vs_traced"] = relative_rmse(read_layers(wrong)["SSDO Lit"], lit["TRACED"])


def render_image(scene, path, compositing=True):
    """The scene's own F12 as linear RGBA (a float EXR of the composite, or of the render)."""
    render = scene.render
    render.use_compositing = compositing
    render.image_settings.file_format = "OPEN_EXR"
    render.image_settings.color_depth = "32"
    render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    import OpenImageIO as oiio
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT), np.float32)


def scenario_compositor_replaces():
    """F12 after Render SSDO: the group swaps the render's own diffuse bounce for SSDO's. On a
    4-bounce room the composite is about as bright as the render (not 1.18x), SSDO's bounce is in
    it, and it is nearer the render than the 0-bounce render is; with 0 bounces SSDO's is added."""
    install()
    scene = open_sample("cornell_box", 64, 48)
    scene.cycles.samples = 64
    scene.cycles.diffuse_bounces = scene.cycles.max_bounces = 4
    result["run"] = run_operator("render")
    result["report"] = scene.ssdo.last_report
    rendered = render_image(scene, WORKDIR / "render.exr", compositing=False)
    composite = render_image(scene, WORKDIR / "composite.exr")
    scene.cycles.diffuse_bounces = 0
    no_bounce = render_image(scene, WORKDIR / "no_bounce.exr", compositing=False)
    no_bounce_composite = render_image(scene, WORKDIR / "no_bounce_composite.exr")
    rgb = lambda image: image[..., :3]
    result["brightness"] = float(rgb(composite).mean() / rgb(rendered).mean())
    result["changed"] = float(np.abs(rgb(composite) - rgb(rendered)).mean())
    result["error_composite"] = relative_rmse(rgb(composite), rgb(rendered))
    result["error_no_bounce"] = relative_rmse(rgb(no_bounce), rgb(rendered))
    indirect = image_pixels("SSDO Indirect").reshape(48, 64, 4)[::-1, :, :3]
    albedo = image_pixels("SSDO Diffuse Color").reshape(48, 64, 4)[::-1, :, :3]
    added = rgb(no_bounce_composite) - rgb(no_bounce)
    result["added_vs_bounce"] = relative_rmse(added, indirect * albedo)
    result["added_mean"] = float(added.mean())


def scenario_frame_png():
    """The finished frame's PNG is Blender's own PNG of it under the scene's view transform, from
    the add-on (Image.save_render) and from the command line (OpenColorIO with Blender's config)."""
    install()
    import OpenImageIO as oiio

    from ssdo_addon.commands.cli import main
    scene = open_sample("outdoor_sky", 64, 48)
    scene.ssdo.output_exr = True
    cases = {"agx": ("AgX", "None", 0.0, 1.0), "standard_look": ("Standard", "Medium High Contrast", 0.7, 1.0)}
    for name, (view, look, exposure, gamma) in cases.items():
        scene.view_settings.view_transform = view
        scene.view_settings.look = look
        scene.view_settings.exposure, scene.view_settings.gamma = exposure, gamma
        scene.ssdo.output_path = str(WORKDIR / f"{name}.exr")
        entry = {"run": run_operator("render"), "report": scene.ssdo.last_report}
        layers = read_layers(WORKDIR / f"{name}.exr", names=("SSDO Combined",))
        # Blender's own PNG of the EXR's finished frame: an image of those pixels, saved as a render
        combined = layers["SSDO Combined"]
        image = bpy.data.images.new(f"check {name}", 64, 48, alpha=True, float_buffer=True)
        image.pixels.foreach_set(np.ascontiguousarray(combined[::-1]).ravel())
        scene.render.image_settings.file_format = "PNG"
        scene.render.image_settings.color_mode = "RGBA"
        image.save_render(str(WORKDIR / f"{name}_blender.png"), scene=scene)
        read = lambda path: np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT), np.float32)[..., :3] * 255
        blender_png = read(WORKDIR / f"{name}_blender.png")
        entry["addon_vs_blender"] = float(np.abs(read(WORKDIR / f"{name}.png") - blender_png).mean())
        entry["cli_code"] = main(["passes", str(WORKDIR / f"{name}.exr"), "-o", str(WORKDIR / f"{name}_cli.exr"),
                                  "-q", "--preview", str(WORKDIR / f"{name}_cli.png")])
        entry["cli_vs_blender"] = float(np.abs(read(WORKDIR / f"{name}_cli.png") - blender_png).mean())
        plain = np.clip(combined[..., :3], 0, 1)
        plain = np.where(plain <= 0.0031308, 12.92 * plain, 1.055 * plain ** (1 / 2.4) - 0.055) * 255
        entry["plain_srgb_vs_blender"] = float(np.abs(plain - blender_png).mean())
        result[name] = entry
    # a film-transparent frame: light premultiplied by a coverage from 0 to 1 across the frame,
    # saved by Blender as a render (premultiplied) and by the command line's writer; each file's
    # codes as it holds them (straight colour)
    from ssdo_addon.files.preview import write_preview
    scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
    coverage = np.linspace(0, 1, 64, dtype=np.float32)[None, :]
    combined = layers["SSDO Combined"].copy()
    combined[..., 3] = coverage
    combined[..., :3] *= coverage[..., None]
    image = bpy.data.images.new("check transparent", 64, 48, alpha=True, float_buffer=True)
    image.alpha_mode = "PREMUL"
    image.pixels.foreach_set(np.ascontiguousarray(combined[::-1]).ravel())
    image.save_render(str(WORKDIR / "transparent_blender.png"), scene=scene)
    write_preview(WORKDIR / "transparent_cli.png", combined)
    stored = oiio.ImageSpec()
    stored.attribute("oiio:UnassociatedAlpha", 1)

    def codes(path):
        file = oiio.ImageInput.open(str(path), stored)
        pixels = file.read_image(0, 0, 0, 4, "uint8").astype(int)
        file.close()
        return pixels
    difference = np.abs(codes(WORKDIR / "transparent_cli.png") - codes(WORKDIR / "transparent_blender.png"))
    result["transparent"] = {"largest_code_difference": int(difference.max()),
                             "partial_pixels": int(((coverage > 0) & (coverage < 1)).sum() * 48)}
    # through AgX too (OpenColorIO's view transform mixes the channels: divided by alpha first)
    from ssdo_addon.files.display import ViewSettings
    scene.view_settings.view_transform = "AgX"
    image.save_render(str(WORKDIR / "transparent_agx_blender.png"), scene=scene)
    write_preview(WORKDIR / "transparent_agx_cli.png", combined, ViewSettings(view_transform="AgX"))
    difference = np.abs(codes(WORKDIR / "transparent_agx_cli.png") - codes(WORKDIR / "transparent_agx_blender.png"))
    result["transparent"]["agx_mean_code_difference"] = float(difference[..., :3].mean())


def scenario_frame_background():
    """The finished frame keeps the render's background (the sky) in both world modes, and its
    silhouettes are as smooth as the render's: scored on the silhouette band against a converged
    render, next to Cycles' own 16-sample frame."""
    install()
    scene = open_sample("object_on_ground", 64, 48)
    scene.cycles.samples = 512
    scene.cycles.diffuse_bounces = scene.cycles.max_bounces = 4
    reference = render_image(scene, WORKDIR / "reference.exr", compositing=False)
    scene.cycles.samples = 16
    own = render_image(scene, WORKDIR / "own.exr", compositing=False)
    scene.ssdo.output_compositor = False
    for choice in ("TRACED", "SCREEN"):
        scene.ssdo.world_light = choice
        entry = {"run": run_operator("render")}
        entry["note"] = scene.ssdo.last_report
        np.save(WORKDIR / f"combined_{choice}.npy", image_pixels("SSDO Combined").reshape(48, 64, 4)[::-1])
        result[choice] = entry
    # geometry from the pass render: the albedo image is zero on the sky
    albedo = image_pixels("SSDO Diffuse Color").reshape(48, 64, 4)[::-1, :, :3]
    geometry = albedo.max(axis=-1) > 0
    grown = geometry.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            grown |= np.roll(np.roll(geometry, dy, 0), dx, 1)
    shrunk = geometry.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shrunk &= np.roll(np.roll(geometry, dy, 0), dx, 1)
    band = grown & ~shrunk
    band[[0, -1], :] = band[:, [0, -1]] = False
    far_sky = ~grown
    rgb = lambda image: image[..., :3]
    for choice in ("TRACED", "SCREEN"):
        combined = np.load(WORKDIR / f"combined_{choice}.npy")
        result[choice]["background"] = float(np.abs(rgb(combined)[far_sky] - rgb(own)[far_sky]).max())
        result[choice]["band"] = relative_rmse(rgb(combined)[band], rgb(reference)[band])
        result[choice]["interior"] = relative_rmse(rgb(combined)[shrunk], rgb(reference)[shrunk])
    result["own_band"] = relative_rmse(rgb(own)[band], rgb(reference)[band])
    result["band_pixels"] = int(band.sum())
    # the same frame from the pass render alone (no filtered frame render): aliased edges
    scene.ssdo.world_light = "TRACED"
    scene.ssdo.filtered_frame = False
    run_operator("render")
    aliased = image_pixels("SSDO Combined").reshape(48, 64, 4)[::-1]
    result["aliased_band"] = relative_rmse(rgb(aliased)[band], rgb(reference)[band])


def scenario_apply_on_render_frames():
    """Apply on Render over 3 frames with an output path without '#': three numbered finished
    frames (EXR and PNG), each holding SSDO, and the group wired back after the job."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.filepath = str(WORKDIR / "render_")
    scene.render.image_settings.file_format = "PNG"
    run_operator("render")                                   # the SSDO group in the compositor
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "shot.exr")
    bpy.ops.render.render(animation=True)
    result["files"] = sorted(p.name for p in WORKDIR.iterdir() if p.name.startswith("shot"))
    result["report"] = scene.ssdo.last_report
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(WORKDIR / "shot0002.exr")
    result["has_combined"] = "ViewLayer.SSDO Combined.A" in exr.channels or any("SSDO Combined" in n for n in exr.channels)
    exr.close()
    layers = read_layers(WORKDIR / "shot0002.exr", names=("SSDO Combined", "SSDO Indirect"))
    result["indirect_max"] = float(layers["SSDO Indirect"].max())
    result["group"] = compositor(scene)
    # what the UI's timer runs when the job ends (bpy.app.timers run only in the UI): it tags the
    # compositor tree on this Blender's API, leaves the group's mute as it was, and runs once
    from bl_ext.user_default.ssdo.handlers import apply_on_render as handlers
    group = compositor_tree_of(scene).nodes["SSDO Group"]
    muted = group.mute
    result["recomposite_returns"] = handlers._recomposite(scene.name_full)
    result["recomposite_kept_mute"] = group.mute == muted
    result["recomposite_missing_scene"] = handlers._recomposite("no such scene")
    # the composite after the job (what the UI shows once the compositor runs again on the last
    # frame): the group and the images hold that frame's finished frame
    finished = read_layers(WORKDIR / "shot0003.exr", names=("SSDO Combined",))["SSDO Combined"][..., :3]
    scene.ssdo.apply_on_render = False
    scene.frame_set(3)
    composite = render_image(scene, WORKDIR / "after_job.exr")[..., :3]
    rendered = render_image(scene, WORKDIR / "after_job_render.exr", compositing=False)[..., :3]
    result["composite_vs_finished"] = relative_rmse(composite, finished)
    result["render_vs_finished"] = relative_rmse(rendered, finished)


def scenario_apply_on_render_border():
    """Apply on Render with a render border, cropped and not: each frame's finished frame is the
    size Blender renders (the border alone when cropped), holds SSDO, and the cropped one is the
    uncropped one's border region."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    render = scene.render
    render.use_border = True
    render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y = 0.25, 0.8, 0.2, 0.7
    scene.frame_start = scene.frame_end = 1
    render.filepath = str(WORKDIR / "render_")
    render.image_settings.file_format = "PNG"
    scene.ssdo.apply_on_render = True
    frames = {}
    for crop in (False, True):
        render.use_crop_to_border = crop
        scene.ssdo.output_path = str(WORKDIR / f"border_{'crop' if crop else 'full'}_")
        bpy.ops.render.render(animation=True)
        files = sorted(p.name for p in WORKDIR.iterdir() if p.name.startswith(f"border_{'crop' if crop else 'full'}_"))
        result[f"files_{crop}"] = files
        exr = next((WORKDIR / f for f in files if f.endswith(".exr")), None)
        if exr is not None:
            layers = read_layers(exr, names=("SSDO Combined", "SSDO Indirect"))
            frames[crop] = layers
            result[f"shape_{crop}"] = list(layers["SSDO Combined"].shape)
            result[f"indirect_max_{crop}"] = float(layers["SSDO Indirect"].max())
            result[f"finite_{crop}"] = bool(np.isfinite(layers["SSDO Combined"]).all())
            result[f"projection_error_{crop}"] = projection_error(exr)
    result["last_report"] = scene.ssdo.last_report
    if len(frames) == 2:
        left, top, width, height = 12, 11, 26, 18        # the border above: Blender's truncated edges
        for name in ("SSDO Combined", "SSDO Indirect"):
            window = frames[False][name][top:top + height, left:left + width]
            result[f"crop_vs_window_{name}"] = relative_rmse(frames[True][name], window)


def projection_error(exr, camera_exr=None, percentile=100):
    """How far, in pixels, the camera an EXR was lit with (or `camera_exr`'s) puts the position
    of each geometry pixel from that pixel's centre (the given percentile of the pixels; the
    largest by default): 0 for the camera that rendered it, but where a pixel filter blends the
    positions of two surfaces at an edge."""
    from ssdo_addon.files.passes import load_passes
    lit = load_passes(exr)
    camera = load_passes(camera_exr).camera if camera_exr is not None else lit.camera
    rows, _ = camera.relative_transforms()
    q = np.einsum("ij,hwj->hwi", rows[:, :3], lit.position.astype(np.float64) - camera.origin_world) + rows[:, 3]
    cols, lines = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    miss = np.maximum(np.abs(q[..., 0] / q[..., 2] - cols), np.abs(q[..., 1] / q[..., 2] - lines))
    return float(np.percentile(miss[lit.mask], percentile))


def finished_frame_check(exr):
    """An Apply on Render frame: finite, SSDO's bounce in it, how far from the render's own image
    (Combined) and how well its camera fits its positions."""
    layers = read_layers(exr, names=("SSDO Combined", "SSDO Indirect", "Combined", "Diffuse Color"))
    finished, rendered = layers["SSDO Combined"][..., :3], layers["Combined"][..., :3]
    return {"finite": bool(np.isfinite(finished).all()), "indirect_max": float(layers["SSDO Indirect"].max()),
            "vs_render": relative_rmse(finished, rendered),
            "projection_error": projection_error(exr, percentile=90),     # the 1.5 px filter blends edges
            "albedo_mean": layers["Diffuse Color"][..., :3].reshape(-1, 3).mean(axis=0).tolist()}


def scenario_apply_on_render_stereo():
    """Apply on Render under Stereo 3D, an F12 and a 2-frame animation: each eye's frame is lit
    with that eye's camera (off-axis about the centre, then toe-in about the left eye) and
    written with the eye's suffix after the frame number, as Blender names its own files."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    scene.render.use_multiview = True                       # Stereo 3D: the views left and right
    stereo = scene.camera.data.stereo
    stereo.interocular_distance = 0.3                       # eyes well apart: each needs its own camera
    scene.render.filepath = str(WORKDIR / "render_")
    scene.render.image_settings.file_format = "PNG"
    scene.ssdo.apply_on_render = True
    scene.frame_start, scene.frame_end = 1, 2
    for job, mode, pivot in (("still", "OFFAXIS", "CENTER"), ("animation", "TOE", "LEFT")):
        stereo.convergence_mode, stereo.pivot = mode, pivot
        folder = WORKDIR / job
        scene.ssdo.output_path = str(folder) + "/"
        before = snapshot(scene)
        bpy.ops.render.render(**({"write_still": True} if job == "still" else {"animation": True}))
        entry = {"restored": snapshot(scene) == before,
                 "files": sorted(p.name for p in folder.iterdir()) if folder.exists() else []}
        for exr in sorted(folder.glob("*.exr")):
            entry[exr.stem] = finished_frame_check(exr)
        left, right = folder / "ssdo_0001_L.exr", folder / "ssdo_0001_R.exr"
        if left.exists() and right.exists():
            # the check tells the eyes apart: the left eye's positions miss their pixels by the right camera
            entry["left_by_right_camera"] = projection_error(left, camera_exr=right, percentile=90)
            finished = lambda path: read_layers(path, names=("SSDO Combined",))["SSDO Combined"]
            entry["left_vs_right"] = relative_rmse(finished(left), finished(right))
        result[job] = entry
    result["report"] = scene.ssdo.last_report


def scenario_stereo_exr_by_view():
    """Blender's Stereo 3D render saved as one multi-view multilayer EXR (`Position.left.X`), lit
    by the command line a view at a time, each with its eye's camera from `camera --view`."""
    install()
    from bl_ext.user_default.ssdo.commands import camera_export

    from ssdo_addon.commands.cli import main
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    scene.render.use_multiview = True                       # Stereo 3D: the views left and right
    scene.camera.data.stereo.interocular_distance = 0.3
    layer = bpy.context.view_layer
    layer.use_pass_position = layer.use_pass_normal = True
    layer.use_pass_diffuse_color = layer.use_pass_diffuse_direct = True
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):                     # 5.x: a multilayer EXR is a media type
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format, settings.color_depth = "OPEN_EXR_MULTILAYER", "32"
    settings.views_format = "MULTIVIEW"
    scene.render.use_compositing = False
    scene.render.filepath = str(WORKDIR / "stereo")
    bpy.ops.wm.save_as_mainfile(filepath=str(WORKDIR / "stereo.blend"), copy=True)
    bpy.ops.render.render(write_still=True)
    source = WORKDIR / "stereo.exr"
    cameras = {}
    for view in ("left", "right"):
        cameras[view] = WORKDIR / f"{view}.json"
        data = camera_export.camera_data(str(WORKDIR / "stereo.blend"), view=view)
        cameras[view].write_text(json.dumps(data))
    try:
        camera_export.camera_data(str(WORKDIR / "stereo.blend"), view="middle")
    except Exception as error:
        result["unknown_view_error"] = str(error)
    lit = lambda view, camera: main(["passes", str(source), "-o", str(WORKDIR / f"{view}_by_{camera}.exr"), "-q",
                                     "--exr-passes", "--view", view, "--camera", str(cameras[camera])])
    result["no_view_code"] = main(["passes", str(source), "-o", str(WORKDIR / "none.exr"), "-q",
                                   "--camera", str(cameras["left"])])
    for view, camera in (("left", "left"), ("right", "right"), ("left", "right")):
        result[f"{view}_by_{camera}_code"] = lit(view, camera)
        result[f"{view}_by_{camera}_error"] = projection_error(WORKDIR / f"{view}_by_{camera}.exr", percentile=90)
    finished = lambda name: read_layers(WORKDIR / f"{name}.exr", names=("SSDO Combined",))["SSDO Combined"]
    result["left_vs_right"] = relative_rmse(finished("left_by_left"), finished("right_by_right"))


def scenario_pass_algebra_at_edges():
    """The finished frame swaps `Diffuse Indirect x Diffuse Color` out of the image, edges
    included. That needs Cycles' light passes to be light per covered area (divided by the colour
    pass), not scaled by coverage as Diffuse Color is: on a transparent film, an edge pixel's
    Color x (Direct + Indirect) is as much of its image as a covered pixel's is."""
    install()
    scene = open_sample("street_canyon", 64, 48)
    scene.render.film_transparent = True
    scene.cycles.samples = 64
    scene.cycles.diffuse_bounces = scene.cycles.max_bounces = 4
    layer = bpy.context.view_layer
    for flag in ("use_pass_diffuse_color", "use_pass_diffuse_direct", "use_pass_diffuse_indirect"):
        setattr(layer, flag, True)
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format, settings.color_depth = "OPEN_EXR_MULTILAYER", "32"
    scene.render.use_compositing = False
    scene.render.filepath = str(WORKDIR / "edges")
    bpy.ops.render.render(write_still=True)
    from ssdo_addon.files import exr_io  # any part layout, 4.x or 5.x names
    exr = exr_io.open_exr(WORKDIR / "edges.exr")
    try:
        kinds = ("combined", "diffuse_color", "diffuse_direct", "diffuse_indirect")
        passes = exr_io.read_passes(exr, {kind: exr_io.find_pass(exr, "ViewLayer", kind) for kind in kinds})
    finally:
        exr.close()
    alpha = passes["combined"][..., 3]
    diffuse = passes["diffuse_color"] * (passes["diffuse_direct"] + passes["diffuse_indirect"])
    share = lambda where: float(diffuse[where].sum() / passes["combined"][..., :3][where].sum())
    edge = (alpha > 0.05) & (alpha < 0.95)
    result["edge_pixels"] = int(edge.sum())
    result["edge_share"] = share(edge)
    result["covered_share"] = share(alpha >= 0.999)
    result["edge_alpha"] = float(alpha[edge].mean())


def scenario_apply_on_render_view_layers():
    """Apply on Render over 2 frames of a scene with two view layers rendered, the second with a
    red material override: each layer gets its own finished frames, named with its name, lit
    from its own passes; the compositor group reads the first layer after the job."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    red = bpy.data.materials.new("Red Override")
    red.use_nodes = True
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.8, 0.05, 0.05, 1.0)
    second = scene.view_layers.new("Second Layer")
    second.material_override = red
    scene.render.filepath = str(WORKDIR / "render_")
    scene.render.image_settings.file_format = "PNG"
    scene.frame_start, scene.frame_end = 1, 2
    run_operator("render")                                  # the SSDO group in the compositor
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "frames") + "/"
    before = snapshot(scene)
    bpy.ops.render.render(animation=True)
    result["restored"] = snapshot(scene) == before
    result["files"] = sorted(p.name for p in (WORKDIR / "frames").iterdir())
    for exr in sorted((WORKDIR / "frames").glob("*.exr")):
        result[exr.stem] = finished_frame_check(exr)
    finished = lambda name: read_layers(WORKDIR / "frames" / f"ssdo_0001_{name}.exr",
                                        names=("SSDO Combined",))["SSDO Combined"]
    if (WORKDIR / "frames" / "ssdo_0001_Second_Layer.exr").exists():
        result["layer_vs_layer"] = relative_rmse(finished("Second_Layer"), finished("ViewLayer"))
    result["group_layers"] = sorted({l for source in group_sources(scene).values() for l in source["layers"]})
    result["images_albedo"] = image_stats("SSDO Diffuse Color")["mean"]      # the layer the group reads
    result["leftover_capture_nodes"] = [n.name for n in compositor_tree_of(scene).nodes
                                        if n.name.startswith("SSDO Capture")]
    from types import SimpleNamespace

    from bl_ext.user_default.ssdo.handlers import apply_on_render as handlers
    result["clash"] = handlers._clashing_layer_names([SimpleNamespace(name="Second Layer"),
                                                      SimpleNamespace(name="Second.Layer")])


def scenario_render_border():
    """Render SSDO with a render border cropped to itself: SSDO's images are the border's window
    of the whole frame's layers, and the F12 composite of the cropped render adds SSDO's bounce
    where that render's own pixels are."""
    install()
    scene = open_sample("object_on_ground", 48, 36)
    scene.cycles.samples = 4
    result["whole"] = run_operator("render")
    whole = image_pixels("SSDO Indirect").reshape(36, 48, 4)[::-1, :, :3]
    render = scene.render
    render.use_border, render.use_crop_to_border = True, True
    render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y = 0.25, 0.8, 0.2, 0.7
    scene.ssdo.output_exr, scene.ssdo.output_path = True, str(WORKDIR / "window.exr")
    result["cropped"] = run_operator("render")
    result["report"] = scene.ssdo.last_report
    # its EXR re-lights on the command line (the window's camera in its header)
    from ssdo_addon.commands.cli import main
    written = sorted(p for p in WORKDIR.iterdir() if p.name.startswith("window") and p.suffix == ".exr")
    result["relit"] = main(["passes", str(written[0]), "-o", str(WORKDIR / "relit.exr"), "-q"]) if written else None
    if written:
        result["relit_size"] = list(read_layers(WORKDIR / "relit.exr", names=("SSDO Indirect",))["SSDO Indirect"].shape)
    result["sizes"] = {name: image_stats(name)["size"] for name in ("SSDO Indirect", "SSDO Combined")}
    left, top, width, height = 12, 11, 26, 18
    indirect = image_pixels("SSDO Indirect").reshape(height, width, 4)[::-1, :, :3]
    result["window_vs_whole"] = float(np.abs(indirect - whole[top:top + height, left:left + width]).max())
    rgb = lambda image: image[..., :3]
    composite = render_image(scene, WORKDIR / "cropped_composite.exr")
    rendered = render_image(scene, WORKDIR / "cropped_render.exr", compositing=False)
    result["composite_shape"] = list(composite.shape)
    albedo = image_pixels("SSDO Diffuse Color").reshape(height, width, 4)[::-1, :, :3]
    result["changed"] = relative_rmse(rgb(composite), rgb(rendered))
    result["brightness"] = float(rgb(composite).mean() / max(rgb(rendered).mean(), 1e-9))
    # where SSDO's light lands in the composite: with the layers misplaced (the whole frame's
    # images in a cropped render) it would follow the wrong pixels
    swapped = rgb(composite) - rgb(rendered)
    result["swap_vs_bounce_correlation"] = float(np.corrcoef(swapped.ravel(), (indirect * albedo).ravel())[0, 1])


def scenario_apply_on_render_unwritable():
    """Apply on Render to a folder it cannot write: the job stops before its first frame, with
    exit code 2 and one line, and writes nothing."""
    install()
    scene = open_sample("object_on_ground", 32, 24)
    blocker = WORKDIR / "a_file"
    blocker.write_text("")
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(blocker / "frames") + "/"
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.filepath = str(WORKDIR / "render_")
    print("RESULT " + json.dumps(result), flush=True)      # what follows ends the process
    bpy.ops.render.render(animation=True)
    print("RENDERED ANYWAY", flush=True)


def scenario_two_files():
    """Another file whose scene has the same name, camera and world, with one object hidden: its
    Render SSDO renders its own passes (the cache is keyed by the file and cleared on open)."""
    addon = install()
    pipeline = addon.pipeline.run
    open_sample("cornell_box")
    bpy.data.objects["Tall Block"].hide_render = True
    bpy.ops.wm.save_as_mainfile(filepath=str(WORKDIR / "copy.blend"), copy=True)
    bpy.data.objects["Tall Block"].hide_render = False
    result["first"] = run_operator("render")
    ao_first = image_pixels("SSDO AO")
    renders = pipeline.STATE.renders
    bpy.ops.wm.open_mainfile(filepath=str(WORKDIR / "copy.blend"))
    result["cache_after_open"] = len(pipeline.STATE.cache)
    result["second"] = run_operator("render")
    result["report"] = bpy.context.scene.ssdo.last_report
    result["renders"] = pipeline.STATE.renders - renders
    result["ao_changed"] = float(np.abs(image_pixels("SSDO AO") - ao_first).max())
    result["rerun_without_cache"] = None
    pipeline.clear_cache()
    result["rerun_without_cache"] = run_operator("update")


def scenario_clean_exit():
    """Render SSDO with Denoise Pass Light, Apply on Render and Calibrate, then a normal exit:
    Blender's leak check must find nothing (4.5 leaked a File Output slot the add-on removed)."""
    install()
    scene = open_sample("cornell_box", 32, 24)
    scene.ssdo.denoise_passes = True
    result["render"] = run_operator("render")
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "frames") + "/"
    scene.frame_start = scene.frame_end = 1
    scene.render.filepath = str(WORKDIR / "render_")
    bpy.ops.render.render(animation=True)
    scene.ssdo.apply_on_render = False
    result["calibrate"] = run_operator("calibrate")


def scenario_compiled_march():
    """The extension built with numba's wheels (packaging --with-numba): Blender installs them, and
    Render SSDO, which sets numba up beside its pass render, lights the march compiled; the layers
    are those of the NumPy steps (compared to the bit against a second run with them). A fresh
    install compiles the march (about 8 s), which so small a frame does not wait for: its first
    render takes the NumPy steps, the next one after the set-up the compiled ones."""
    addon = install()
    compiled_steps = importlib.import_module("ssdo_addon.estimators.compiled_steps")
    scene = open_sample("cornell_box", 48, 36)
    result["render"] = run_operator("render")
    # the extension is installed afresh, so numba's cache (in its __pycache__) is empty: the set-up
    # compiles for seconds, far longer than this 48x36 pass render
    result["first_compiled"] = "march compiled (numba)" in scene.ssdo.last_report
    compiled_steps.active().early_load.join()
    result["set_up"] = compiled_steps.active().set_up_done
    import numba
    result["numba"] = numba.__file__
    importlib.import_module("ssdo_addon.lighting.compute").forget_previous_frame()
    result["compiled_update"] = run_operator("update")
    result["compiled_report"] = "march compiled (numba)" in scene.ssdo.last_report
    compiled = {name: np.array(bpy.data.images[name].pixels[:]) for name in ("SSDO Indirect", "SSDO Direct")}
    os.environ[compiled_steps.COMPILED_SWITCH] = "0"
    importlib.import_module("ssdo_addon.lighting.compute").forget_previous_frame()      # traced again (not the still's layers back)
    result["update"] = run_operator("update")         # the kernel again, on the cached passes
    result["reused"] = "reused" in scene.ssdo.last_report
    result["same_bits"] = all(np.array_equal(compiled[name], np.array(bpy.data.images[name].pixels[:]))
                              for name in compiled)


def scenario_declared_properties():
    """scene.ssdo is made from the declarations: each panel setting's property, label and default."""
    install()
    from ssdo_addon.options import OPTIONS
    scene = bpy.context.scene
    rna = scene.ssdo.bl_rna.properties
    result["properties"] = {o.name: {"label": rna[o.name].name, "default": getattr(scene.ssdo, o.name)}
                            for o in OPTIONS if "panel" in o.surfaces and o.name in rna}
    result["declared"] = {o.name: {"label": o.label, "default": o.default.upper() if o.kind == "enum" else o.default}
                          for o in OPTIONS if "panel" in o.surfaces}
    whole = []
    scene.ssdo.radius = 0.0
    scene.ssdo.whole_frame = False
    whole.append(scene.ssdo.radius)             # none kept: the default reach
    scene.ssdo.radius = 2.5
    whole.append(scene.ssdo.whole_frame)
    scene.ssdo.whole_frame = True
    whole.append(scene.ssdo.radius)
    scene.ssdo.whole_frame = False
    whole.append(scene.ssdo.radius)             # the reach it had, back
    result["whole_frame"] = whole
    beyond, settings = [], scene.ssdo
    state = lambda: (settings.beyond_frame, settings.guard_band, settings.context_view, settings.auto_context)
    for choice, share in (("OFF", None), ("CONTEXT", None), ("CONTEXT", 40.0), ("GUARD", None), ("CONTEXT", None),
                          ("AUTO", None)):
        settings.beyond_frame = choice
        if share is not None:
            settings.beyond_share = share
        beyond.append(state())
    result["beyond_frame"] = beyond
    result["threads_preference"] = "threads" in bpy.context.preferences.addons["bl_ext.user_default.ssdo"].preferences.bl_rna.properties
    panels = [name for name in dir(bpy.types) if name.startswith("SSDO_PT_")]
    result["panels"] = sorted(panels)
    # by default the AO layer is not asked for: not computed, not made, and the report says so
    bpy.ops.wm.open_mainfile(filepath=str(SAMPLES / "cornell_box.blend"))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    for image in [i for i in bpy.data.images if i.name == "SSDO AO"]:
        bpy.data.images.remove(image)
    result["default_run"] = run_operator("render")
    result["default_report"] = scene.ssdo.last_report
    result["default_summary"] = scene.ssdo.last_summary.splitlines()
    result["default_ao_image"] = "SSDO AO" in bpy.data.images
    # the shipped presets, through Blender's preset system
    preset = next(p for folder in bpy.utils.preset_paths("ssdo") for p in Path(folder).glob("Preview.py"))
    bpy.ops.script.execute_preset(filepath=str(preset), menu_idname="SSDO_MT_presets")
    result["preview_preset"] = {"samples": scene.ssdo.samples, "resolution": scene.ssdo.resolution,
                                "filtered_frame": scene.ssdo.filtered_frame}


def scenario_context_view():
    """Context View renders a coarse, wider view around the frame from the same camera (shifted,
    at full and half trace resolution, with blocks cut by the frame's edge), lined up with the
    traced grid to the pixel (the kernel refuses one that is not), kept while only kernel settings
    change, and lighting the street with the facades the frame does not show. Auto Context renders
    one of its own for this street (the facades run out of the frame)."""
    addon = install()
    pipeline = addon.pipeline.run
    scene = open_sample("street_canyon", 65, 49)
    scene.camera.data.shift_x, scene.camera.data.shift_y = 0.05, -0.03
    before = snapshot(scene)
    result["auto"] = run_operator("render")
    result["auto_report"] = scene.ssdo.last_report
    scene.ssdo.auto_context = False
    result["plain"] = run_operator("render")
    result["plain_indirect"] = image_stats("SSDO Indirect")["mean"]
    renders = pipeline.STATE.renders
    scene.ssdo.context_view = 50.0
    scene.ssdo.output_exr, scene.ssdo.output_path = True, str(WORKDIR / "context.exr")
    result["context"] = run_operator("render")
    from ssdo_addon.files import exr_io
    exr = exr_io.open_exr(WORKDIR / "context.exr")
    result["context_attribute"] = exr.attributes.get("ssdoContextView")
    exr.close()
    # `passes` of that EXR (EXR Passes on: it holds the context view too) lights it to the same bits
    from ssdo_addon.commands.cli import main
    result["relit"] = main(["passes", str(WORKDIR / "context.exr"), "-o", str(WORKDIR / "again.exr"), "-q"])
    first, again = (read_layers(WORKDIR / name, names=("SSDO Indirect", "SSDO Combined"))
                    for name in ("context.exr", "again.exr"))
    result["relit_identical"] = {name: bool(np.array_equal(first[name], again[name])) for name in first}
    result["restored"] = snapshot(scene) == before
    result["context_indirect"] = image_stats("SSDO Indirect")["mean"]
    result["context_report"] = scene.ssdo.last_report
    result["pass_renders_for_the_context"] = pipeline.STATE.renders - renders
    scene.ssdo.seed = 3                             # a kernel setting: the context view is kept
    result["update"] = run_operator("update")
    result["update_report"] = scene.ssdo.last_report
    scene.ssdo.resolution = "HALF"                  # another traced grid: a new context view
    result["half"] = run_operator("render")
    result["half_report"] = scene.ssdo.last_report
    result["half_indirect"] = image_stats("SSDO Indirect")


def scenario_denoised_indirect():
    """Apply on Render on a denoised 4-bounce Cycles render: the finished frame subtracts the
    render's Diffuse Indirect denoised as its image was, so the frame is about as smooth as the
    image; subtracting the raw pass (the capture without its Denoise node) left its noise in."""
    addon = install()
    capture = addon.handlers.frame_capture
    rough = {}
    for label in ("raw", "denoised"):
        scene = open_sample("cornell_box", 96, 72)
        scene.cycles.samples = 8
        scene.cycles.use_denoising = True
        scene.ssdo.apply_on_render = True
        scene.ssdo.output_path = str(WORKDIR / f"{label}.exr")
        kept = capture._denoised_indirect
        if label == "raw":
            capture._denoised_indirect = lambda *args: None
        try:
            bpy.ops.render.render()
        finally:
            capture._denoised_indirect = kept
        layers = read_layers(WORKDIR / f"{label}0001.exr", names=("SSDO Combined", "Combined"))
        for name, image in layers.items():
            lum = image[..., :3].mean(axis=-1)[18:54, 30:66]          # the back wall and the blocks
            lap = np.abs(4 * lum[1:-1, 1:-1] - lum[:-2, 1:-1] - lum[2:, 1:-1] - lum[1:-1, :-2] - lum[1:-1, 2:])
            rough[f"{label} {name}"] = float(lap.mean() / max(lum.mean(), 1e-6))
    result["roughness"] = rough


def scenario_eevee_composite():
    """The SSDO group is muted for an Eevee render (its frame passes through as rendered) and swaps
    the bounce again for a Cycles one: set when the group is wired and at every render's start."""
    addon = install()
    scene = open_sample("cornell_box", 32, 24)
    run_operator("render")
    node = compat_group(scene)
    result["cycles_muted"] = node.mute
    scene.render.engine = addon.compat.engine_id("EEVEE")
    addon.handlers.apply_on_render.on_render_init(scene)
    result["eevee_muted"] = node.mute
    run_operator("render")                              # wired again for an Eevee scene: still muted
    result["eevee_muted_after_render_ssdo"] = compat_group(scene).mute
    scene.render.engine = "CYCLES"
    addon.handlers.apply_on_render.on_render_init(scene)
    result["cycles_again_muted"] = node.mute
    node.mute = True                                    # the user's own mute (an A/B comparison) stays
    addon.handlers.apply_on_render.on_render_init(scene)
    result["users_mute_kept"] = node.mute


def compat_group(scene):
    return compositor_tree_of(scene).nodes["SSDO Group"]


def layers_feeding(socket):
    """The view layers of every Render Layers node upstream of an input socket (through any nodes)."""
    found, todo = set(), [link.from_node for link in socket.links]
    while todo:
        node = todo.pop()
        if node.bl_idname == "CompositorNodeRLayers":
            found.add(node.layer)
        todo.extend(link.from_node for s in node.inputs for link in s.links)
    return sorted(found)


def group_sources(scene):
    """Each SSDO group input: the view layers it is fed from, and the node right before it."""
    group = compat_group(scene)
    return {s.name: {"layers": layers_feeding(s), "from": s.links[0].from_node.name if s.is_linked else None}
            for s in group.inputs if s.name}


def scenario_compositor_view_layers():
    """Render SSDO from a second view layer, then from the first again: every input of the group
    comes from the Render Layers node of the view layer lit last, and no node is duplicated."""
    install()
    scene = open_sample("cornell_box", 32, 24)
    second = scene.view_layers.new("Second")
    first = scene.view_layers[0]
    result["first"] = run_operator("render")
    result["sources_first"] = group_sources(scene)
    nodes_first = len(compositor_tree_of(scene).nodes)
    with bpy.context.temp_override(view_layer=second):
        result["second"] = run_operator("render")
    result["sources_second"] = group_sources(scene)
    with bpy.context.temp_override(view_layer=first):
        result["again"] = run_operator("render")
    result["sources_again"] = group_sources(scene)
    result["nodes_added"] = len(compositor_tree_of(scene).nodes) - nodes_first
    result["wired"] = compositor(scene)["wired"]


def output_socket(scene):
    tree = compositor_tree_of(scene)
    if hasattr(scene, "compositing_node_group"):
        return next(s for s in next(n for n in tree.nodes if n.bl_idname == "NodeGroupOutput").inputs
                    if s.type == "RGBA")
    return next(n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite").inputs["Image"]


def chain_to_output(scene):
    """The node names from the output back to the first node without a linked image input."""
    socket, names = output_socket(scene), []
    while socket is not None and socket.is_linked:
        node = socket.links[0].from_node
        names.append(node.name)
        socket = next((s for s in node.inputs if s.name in ("Image", "Color") and s.is_linked), None)
    return names


def scenario_compositor_user_nodes():
    """The user grades the render (Render Layers -> Invert -> output) after Render SSDO, and also
    in the old layout (Invert before the group): Render SSDO again puts the group between the
    render and the Invert, which keeps working: the composite is 1 - the plain composite."""
    install()
    scene = open_sample("cornell_box", 32, 24)
    scene.cycles.samples = 4
    result["first"] = run_operator("render")
    tree = compositor_tree_of(scene)
    render_layers = compat_group(scene).inputs["Image"].links[0].from_node
    invert = tree.nodes.new("CompositorNodeInvert")
    invert.name = "User Invert"
    tree.links.new(render_layers.outputs["Image"], invert.inputs["Color"])
    tree.links.new(invert.outputs["Color"], output_socket(scene))
    result["second"] = run_operator("render")
    result["chain_after_user_invert"] = chain_to_output(scene)
    links = len(tree.links)
    result["third"] = run_operator("render")
    result["links_added_by_rerun"] = len(tree.links) - links
    # the layout an earlier version left: the user's nodes before the group, the group last
    tree.links.new(render_layers.outputs["Image"], invert.inputs["Color"])
    tree.links.new(invert.outputs["Color"], compat_group(scene).inputs["Image"])
    tree.links.new(compat_group(scene).outputs["Image"], output_socket(scene))
    result["old_layout"] = run_operator("render")
    result["chain_after_old_layout"] = chain_to_output(scene)
    inverted = render_image(scene, WORKDIR / "inverted.exr")[..., :3]
    invert.mute = True
    plain = render_image(scene, WORKDIR / "plain.exr")[..., :3]
    rendered = render_image(scene, WORKDIR / "rendered.exr", compositing=False)[..., :3]
    result["plain_mean"] = float(plain.mean())
    result["ssdo_in_plain"] = float(np.abs(plain - rendered).mean())     # the group is in the composite
    result["inverted_vs_one_minus_plain"] = float(np.abs(inverted - (1.0 - plain)).max())


def graded_tree(scene, folder):
    """The user's compositor: Render Layers -> Invert -> output, and a File Output of the image."""
    if hasattr(scene, "compositing_node_group"):
        tree = bpy.data.node_groups.new("User Compositor", "CompositorNodeTree")
        scene.compositing_node_group = tree
        tree.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
        tree.nodes.new("CompositorNodeRLayers")
        tree.nodes.new("NodeGroupOutput")
    else:
        scene.use_nodes = True
        tree = scene.node_tree
    render_layers = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers")
    invert = tree.nodes.new("CompositorNodeInvert")
    tree.links.new(render_layers.outputs["Image"], invert.inputs["Color"])
    tree.links.new(invert.outputs["Color"], output_socket(scene))
    files = tree.nodes.new("CompositorNodeOutputFile")
    if hasattr(files, "base_path"):
        files.base_path = str(folder) + "/user_"
    else:
        files.directory, files.file_name = str(folder) + "/", "user_####"
        files.file_output_items.clear()
        files.file_output_items.new("RGBA", "Image")
    tree.links.new(render_layers.outputs["Image"], files.inputs[0])
    return tree


def scenario_apply_compositing_off():
    """Apply on Render where the user switched compositing off (render.use_compositing, or 4.x's
    scene.use_nodes) over a graded compositor with a File Output node: Blender's frame is the
    one it writes without Apply on Render, the user's File Output writes nothing, SSDO's frame is
    written, and every node's mute and the settings come back."""
    install()
    scene = open_sample("object_on_ground", 32, 24)
    scene.ssdo.denoise_passes = False
    scene.cycles.samples = 2
    scene.frame_start = scene.frame_end = 1
    scene.render.image_settings.file_format = "PNG"
    import OpenImageIO as oiio
    switches = ["use_compositing"] + ([] if hasattr(scene, "compositing_node_group") else ["use_nodes"])
    for switch in switches:
        tree = graded_tree(scene, WORKDIR / f"user_{switch}")
        scene.render.use_compositing = switch != "use_compositing"
        if switch == "use_nodes":
            scene.use_nodes = False
        frames = {}
        for apply in (False, True):
            scene.ssdo.apply_on_render = apply
            scene.ssdo.output_path = str(WORKDIR / f"ssdo_{switch}") + "/"
            scene.render.filepath = str(WORKDIR / f"render_{switch}_{apply}_")
            before, mutes = snapshot(scene), {n.name: n.mute for n in tree.nodes}
            bpy.ops.render.render(animation=True)
            frames[apply] = np.asarray(oiio.ImageBuf(str(WORKDIR / f"render_{switch}_{apply}_0001.png"))
                                       .get_pixels(oiio.FLOAT))
            restored = snapshot(scene) == before and {n.name: n.mute for n in tree.nodes if n.name in mutes} == mutes
            result[f"{switch} restored {apply}"] = restored
        user_files = WORKDIR / f"user_{switch}"
        result[f"{switch} user_files"] = sorted(p.name for p in user_files.rglob("*")) if user_files.exists() else []
        result[f"{switch} ssdo_files"] = sorted(p.name for p in (WORKDIR / f"ssdo_{switch}").iterdir())
        result[f"{switch} frame_difference"] = float(np.abs(frames[True] - frames[False]).max())
        result[f"{switch} frame_mean"] = float(frames[False][..., :3].mean())
        result[f"{switch} use_nodes_back"] = getattr(scene, "use_nodes", False) == (switch != "use_nodes")
        scene.use_nodes, scene.render.use_compositing = True, True
    result["switches"] = switches


def scenario_two_scenes():
    """Two scenes of one file, Render SSDO in each: scene A's F12 composite is what it was before B
    ran (they shared the SSDO images, so B's run changed it by 0.26), B's images carry its name.
    On 5.x the copied scene composites with A's node group: B's run wires SSDO into a copy of its own."""
    install()
    a = open_sample("cornell_box", 48, 36)
    a.cycles.samples = 4
    result["a_run"] = run_operator("render")
    first = render_image(a, WORKDIR / "a_first.exr")
    b = a.copy()
    b.name = "B"
    # 5.x: a copied scene shares the node group
    shared = a.compositing_node_group if getattr(b, "compositing_node_group", None) == getattr(
        a, "compositing_node_group", False) else None
    for obj in list(b.collection.objects):             # B: its own objects, the blocks hidden
        b.collection.objects.unlink(obj)
    for obj in a.collection.objects:
        copy = obj.copy()
        b.collection.objects.link(copy)
        copy.hide_render = obj.name.startswith(("Tall Block", "Short Block"))
        if obj == a.camera:
            b.camera = copy
    with bpy.context.temp_override(scene=b, view_layer=b.view_layers[0]):
        bpy.context.view_layer.update()
        result["b_run"] = run_operator("render")
    if shared is not None:
        result["a_tree_kept"] = a.compositing_node_group == shared and b.compositing_node_group != shared
        result["b_tree"] = b.compositing_node_group.name
        result["b_note"] = "this scene's own copy of" in b.ssdo.last_report
    result["a_after_b"] = float(np.abs(render_image(a, WORKDIR / "a_after_b.exr") - first).max())
    result["a_again"] = run_operator("render")
    result["a_images"] = sorted(image.name for image in bpy.data.images if image.get("ssdo_scene") == a.name)
    result["b_images"] = sorted(image.name for image in bpy.data.images if image.get("ssdo_scene") == "B")
    reads = lambda scene: compositor_tree_of(scene).nodes["SSDO SSDO Indirect"].image.name
    result["reads"] = [reads(a), reads(b)]
    result["b_bounce_differs"] = float(np.abs(image_pixels("SSDO Bounce") - image_pixels("SSDO Bounce (B)")).max())
    b.name = "A scene whose name is longer than the room an image name leaves, on 4.x"
    counts = []
    for _ in range(2):
        with bpy.context.temp_override(scene=b, view_layer=b.view_layers[0]):
            result["long_run"] = run_operator("render")
        counts.append(len(bpy.data.images))
    result["images_after_long_runs"] = counts


def scenario_eevee_animation():
    """Two frames of the window-lit room rendered by Eevee with Apply on Render, as `blender -b -a`
    renders them (tiny: software GL): the world traced apart and the context view each frame."""
    addon = install()
    scene = open_sample("window_interior", 32, 24)
    scene.render.engine = addon.compat.eevee_engine_id()
    scene.eevee.taa_render_samples = 2
    scene.frame_start, scene.frame_end = 1, 2
    scene.ssdo.apply_on_render = True
    scene.ssdo.output_path = str(WORKDIR / "frames") + "/"
    scene.render.filepath = str(WORKDIR / "own_")
    scene.render.image_settings.file_format = "PNG"
    bpy.ops.render.render(animation=True)
    result["files"] = sorted(p.name for p in (WORKDIR / "frames").iterdir())
    result["context_attributes"] = [exr_attribute(WORKDIR / "frames" / f"ssdo_{f:04d}.exr", "ssdoContextView")
                                    for f in (1, 2) if (WORKDIR / "frames" / f"ssdo_{f:04d}.exr").exists()]
    result["blender_5"] = bpy.app.version >= (5, 0, 0)


def scenario_main_thread_queue():
    """The interface's hand-over of render handlers' steps (handlers/main_thread.py), driven as its
    timer drives it: steps run in order, one per tick; one that fails is printed and the next
    still runs; the timer stops once the queue is empty. (In background mode `call` runs a step
    at once, so the timer's path is driven here directly.)"""
    install()
    main_thread = importlib.import_module("bl_ext.user_default.ssdo.handlers.main_thread")
    ran = []

    def failing():
        ran.append("failing")
        raise RuntimeError("a step that fails")

    for step, after_render in ((lambda: ran.append("first"), False), (failing, False),
                               (lambda: ran.append("renders"), True), (lambda: ran.append("last"), False)):
        main_thread._queue.append((step, after_render))
    ticks = []
    while True:
        wait = main_thread._drain()
        ticks.append(wait)
        if wait is None or len(ticks) > 10:
            break
    result["ran"], result["ticks"], result["pending"] = ran, ticks, main_thread.pending()


globals()[f"scenario_{SCENARIO}"]()
print("RESULT " + json.dumps(result), flush=True)
sys.stderr.flush()
if SCENARIO != "clean_exit":       # that one exits as a user's script does, leak check and all
    import shutil  # noqa: E402
    shutil.rmtree(bpy.app.tempdir, ignore_errors=True)   # Blender's session folder: its exit handlers are skipped
    os._exit(0)  # bpy's own exit handlers can hang (a delayed-close thread); all is written by now
