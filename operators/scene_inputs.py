"""What the engine needs from the scene besides the passes: the camera and the world light."""

from __future__ import annotations

import os
import tempfile

import bpy

from ..ssdo_addon import Camera, SSDOInputError, UniformEnvironment
from ..ssdo_addon import exr_io
from ..ssdo_addon.camera import border_window
from ..ssdo_addon.environment import EquirectEnvironment
from . import compat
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


def camera_from_scene(scene, depsgraph) -> Camera:
    """The render camera as the engine's Camera (matrices of the evaluated camera), at the
    precision the EXRs store it, so `passes` re-lighting a written EXR can get the same bits."""
    camera = check_camera(scene).evaluated_get(depsgraph)
    width, height = render_size(scene)
    world_to_camera = camera.matrix_world.inverted()
    projection = camera.calc_matrix_camera(depsgraph, x=width, y=height,
                                           scale_x=scene.render.pixel_aspect_x,
                                           scale_y=scene.render.pixel_aspect_y)
    return Camera(width, height, [list(row) for row in world_to_camera],
                  [list(row) for row in projection @ world_to_camera]).as_stored()


def rendered_camera(scene, depsgraph) -> Camera:
    """The camera of the image the scene's own render makes: camera_from_scene, or its window
    when the render is cropped to its border (what Apply on Render lights)."""
    camera = camera_from_scene(scene, depsgraph)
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
