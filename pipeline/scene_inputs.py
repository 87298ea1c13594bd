"""What the engine needs from the scene besides the passes: the camera and the world light."""

from __future__ import annotations

import os
import tempfile

import bpy
import numpy as np

from ssdo_addon import Camera, SSDOInputError, UniformEnvironment
from ssdo_addon.files import exr_io
from ssdo_addon.scene import stereo
from ssdo_addon.scene.camera import border_window
from ssdo_addon.scene.environment import EquirectEnvironment
from ssdo_addon.scene.stereo import StereoRig

from .. import compat
from .scene_state import plain_copy
from .world_fingerprint import world_key

WORLD_BAKE_SIZE = (128, 64)
WORLD_BAKE_SAMPLES = 16
_world_cache: dict = {}


def render_size(scene) -> tuple[int, int]:
    scale = scene.render.resolution_percentage / 100.0
    return max(1, int(scene.render.resolution_x * scale)), max(1, int(scene.render.resolution_y * scale))


def cropped_window(scene) -> tuple[int, int, int, int] | None:
    """(left, top, width, height) of the image a render cropped to its border holds (camera.
    border_window), or None when the render is the whole frame."""
    render = scene.render
    if not (render.use_border and render.use_crop_to_border):
        return None
    return border_window((render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y),
                         *render_size(scene))


def check_camera(scene):
    camera = scene.camera
    if camera is None:
        raise SSDOInputError(f"scene '{scene.name}' has no active camera; add one or pick it in Scene Properties")
    if camera.type != "CAMERA":
        raise SSDOInputError(f"the active object '{camera.name}' of scene '{scene.name}' is not a camera")
    if camera.data.type == "PANO":
        raise SSDOInputError(f"camera '{camera.name}' is panoramic; SSDO needs a perspective or orthographic camera")
    return camera


def camera_from_scene(scene, depsgraph, view: str = "") -> Camera:
    """The render camera as the engine's Camera (matrices of the evaluated camera), at the
    precision the EXRs store it, so `passes` re-lighting a written EXR can get the same bits.
    view: the name of one view of a Stereo 3D or multi-view render, whose camera renders it
    (render_views); "" the camera's own."""
    views = [name for name, _ in render_views(scene) if name]
    if view and view not in views:           # a stereo eye it does not render would be taken for the right
        raise SSDOInputError(f"scene '{scene.name}' renders no view {view!r} "
                             f"({'its views: ' + ', '.join(views) if views else 'Stereo 3D and Multi-View are off'})")
    seen_by = view_camera_object(scene, check_camera(scene), view)
    if seen_by.data.type == "PANO":          # a Multi-View view's own camera, checked as the scene's is
        raise SSDOInputError(f"camera '{seen_by.name}' of view {view!r} is panoramic; SSDO needs a perspective "
                             "or orthographic camera")
    camera = seen_by.evaluated_get(depsgraph)
    width, height = render_size(scene)
    render = scene.render
    projection = camera.calc_matrix_camera(depsgraph, x=width, y=height,
                                           scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    world_to_camera = camera.matrix_world.inverted()
    if _is_stereo_eye(scene, view):
        model, projection = _stereo_eye(scene, camera, view, np.array(camera.matrix_world), np.array(projection))
        world_to_camera = np.linalg.inv(model)
    return Camera(width, height, [list(row) for row in world_to_camera],
                  [list(row) for row in projection @ world_to_camera]).as_stored()


def render_views(scene) -> list[tuple[str, str]]:
    """(name, file suffix) of each view the render makes: with Stereo 3D its left and right,
    with Multi-View every view switched on, else one view with no name."""
    render = scene.render
    if not render.use_multiview:
        return [("", "")]
    views = [(v.name, v.file_suffix) for v in render.views
             if v.use and (render.views_format == "MULTIVIEW" or v.name in STEREO_VIEWS)]
    return views or [("", "")]


STEREO_VIEWS = ("left", "right")


def view_camera_object(scene, camera, view: str):
    """The object that renders `view`: in Multi-View, the camera whose name has the view's camera
    suffix in place of another view's (Camera_L -> Camera_R), as Blender picks it, else `camera`."""
    render = scene.render
    if not view or not render.use_multiview or render.views_format != "MULTIVIEW":
        return camera
    suffix = render.views[view].camera_suffix
    matches = [v.camera_suffix for v in render.views if camera.name.endswith(v.camera_suffix)]
    if not matches:
        return camera
    base = camera.name[:len(camera.name) - len(max(matches, key=len))]
    found = scene.objects.get(base + suffix)
    return found if found is not None and found.type == "CAMERA" else camera


def _is_stereo_eye(scene, view: str) -> bool:
    render = scene.render
    return bool(view) and render.use_multiview and render.views_format == "STEREO_3D"


def _stereo_eye(scene, camera, view: str, model, projection):
    """The camera-to-world and projection matrices (numpy) of the Stereo 3D eye `view`, from the
    camera's own (stereo.py)."""
    render = scene.render
    data = camera.data
    rig = StereoRig(data.stereo.interocular_distance, data.stereo.convergence_distance,
                    data.stereo.convergence_mode, data.stereo.pivot)
    left = view == "left"
    shift = stereo.eye_shift_x(rig, data.shift_x, data.lens, data.sensor_width, left)
    per_shift = stereo.ndc_per_shift(data.sensor_fit, *render_size(scene), render.pixel_aspect_x,
                                     render.pixel_aspect_y)
    return (stereo.eye_model_matrix(rig, model, left),
            stereo.shifted_projection(projection, shift - data.shift_x, per_shift))


def rendered_camera(scene, depsgraph, view: str = "") -> Camera:
    """The camera of the image the scene's own render makes of `view`: camera_from_scene, or its
    window when the render is cropped to its border (what Apply on Render lights)."""
    camera = camera_from_scene(scene, depsgraph, view)
    window = cropped_window(scene)
    return camera if window is None else camera.window(*window).as_stored()


# -- world light --------------------------------------------------------------------------------

def uniform_world_color(world):
    """The world's radiance if it is the same in every direction, else None (needs a bake)."""
    if world is None:
        return (0.0, 0.0, 0.0)
    if not world.use_nodes or world.node_tree is None:
        return tuple(world.color)
    output = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"
                   and n.is_active_output), None)
    if output is None or not output.inputs["Surface"].is_linked:
        return (0.0, 0.0, 0.0)
    source = output.inputs["Surface"].links[0].from_node
    if source.bl_idname != "ShaderNodeBackground":
        return None
    color, strength = source.inputs["Color"], source.inputs["Strength"]
    if color.is_linked or strength.is_linked:
        return None
    r, g, b, _ = plain_copy(color.default_value)
    return (r * strength.default_value, g * strength.default_value, b * strength.default_value)


def world_light(scene, report=print):
    """UniformEnvironment for a uniform world (no bake), else a baked, cached equirect map."""
    color = uniform_world_color(scene.world)
    if color is not None:
        return UniformEnvironment(color), "uniform"
    key = world_key(scene.world)
    if key in _world_cache:
        return _world_cache[key], "cached map"
    report(f"SSDO: baking the world '{scene.world.name}' to a {WORLD_BAKE_SIZE[0]}x{WORLD_BAKE_SIZE[1]} map")
    environment = EquirectEnvironment(bake_world(scene.world))
    _world_cache.clear()  # one world per session is the common case; keep memory small
    _world_cache[key] = environment
    return environment, "baked map"


def bake_world(world):
    """Render the world alone with a panoramic Cycles camera, in a scene of its own."""
    scene = bpy.data.scenes.new("SSDO World Bake")
    camera_data = bpy.data.cameras.new("SSDO World Bake")
    camera = bpy.data.objects.new("SSDO World Bake", camera_data)
    folder = tempfile.mkdtemp(prefix="ssdo_world_")
    path = os.path.join(folder, "world.exr")
    try:
        scene.world = world
        scene.collection.objects.link(camera)
        scene.camera = camera
        compat.set_panorama_equirect(camera_data)
        # Camera looking down -Z with +Y up maps Cycles' equirect exactly onto Blender's world
        # orientation (+X at the centre, zenith at the top), checked by the tests.
        camera.rotation_euler = (1.5707963267948966, 0.0, -1.5707963267948966)
        render = scene.render
        render.engine = "CYCLES"
        render.resolution_x, render.resolution_y = WORLD_BAKE_SIZE
        render.resolution_percentage = 100
        render.use_compositing = False
        render.use_sequencer = False
        scene.cycles.samples = WORLD_BAKE_SAMPLES
        scene.cycles.use_denoising = False
        scene.cycles.device = "CPU"
        render.image_settings.file_format = "OPEN_EXR"
        render.image_settings.color_depth = "32"
        render.filepath = path
        bpy.ops.render.render(write_still=True, scene=scene.name)
        image = exr_io.read_image(path)
        return image[..., :3]
    finally:
        bpy.data.scenes.remove(scene)
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(camera_data)
        for name in os.listdir(folder):
            os.unlink(os.path.join(folder, name))
        os.rmdir(folder)
