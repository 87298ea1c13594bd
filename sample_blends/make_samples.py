"""Build the sample scenes (and the small pass EXR the README's first command lights).

Run with any Blender 4.2+ Python (PyPI bpy or `blender -b --python`):

    python sample_blends/make_samples.py            # writes the .blend files and cornell_passes.exr

Scenes are built from primitives so they rebuild identically on every Blender version:
- cornell_box.blend: the classic box, red left wall, green right wall, area light under the ceiling.
- outdoor_sky.blend: columns and an arch on a ground plane, lit only by a blue-white sky.
- object_on_ground.blend: a subdivided Suzanne and a torus on a ground plane, sun and sky.
- street_canyon.blend: a street between rows of tall buildings with balconies, lit only by a
  bright sky; the buildings' upper floors are out of frame, so most of what shadows the street
  from the sky is off screen (the case screen-space world light cannot see).
- street_eye_level.blend: a street between two rows of buildings under sun and sky, seen at eye
  height: the sunlit facades that light the street run behind the camera and above the frame.
- window_interior.blend: a room lit by the sun through a window onto its floor and by the sky; the
  rest of the room is lit by that patch's bounce (the camera sees part of the patch).
- room_pan.blend, street_dolly.blend, moving_crate.blend: shots of 8 frames (bench/shot.py):
  a camera that pans and dollies in a closed room lit by an area lamp until its red wall leaves
  the frame; a dolly down a sunlit street at eye height; a crate that slides past a green wall
  while the camera turns slowly.
- city_block.blend: the benchmark's heavy scene (bench/pipeline.py): 2,300 textured buildings
  (instances of one mesh) around a plaza with a statue of about a million triangles (a Suzanne
  subdivided five times, kept as a modifier so the file stays small), sun and sky, 1920x1080.

    python sample_blends/make_samples.py street_canyon   # rebuild only the scenes named
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

PASS_RESOLUTION = (160, 120)


def reset_scene(name: str):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = name
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    scene.render.resolution_percentage = 100
    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    scene.world = world
    return scene


def set_world_color(scene, color, strength=1.0):
    background = scene.world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = (*color, 1.0)
    background.inputs["Strength"].default_value = strength


def material(name, color, emission=None):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    return mat


def add_box(name, location, scale, mat, rotation=(0.0, 0.0, 0.0)):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=location, rotation=rotation)
    obj = bpy.context.active_object
    obj.name = name
    obj.scale = scale
    obj.data.materials.append(mat)
    return obj


def add_camera(scene, location, target, lens=35.0):
    data = bpy.data.cameras.new("Camera")
    data.lens = lens
    camera = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(camera)
    camera.location = location
    direction = [t - l for t, l in zip(target, location)]
    from mathutils import Vector  # bpy-side script: mathutils is fine here
    camera.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = camera
    return camera


def build_cornell_box():
    scene = reset_scene("Cornell Box")
    white, red, green = (material("White", (0.73, 0.73, 0.73)), material("Red", (0.65, 0.05, 0.05)),
                         material("Green", (0.12, 0.45, 0.15)))
    add_box("Floor", (0, 0, -0.05), (2.1, 2.1, 0.1), white)
    add_box("Ceiling", (0, 0, 2.05), (2.1, 2.1, 0.1), white)
    add_box("Back", (0, 1.05, 1), (2.1, 0.1, 2.1), white)
    add_box("Left", (-1.05, 0, 1), (0.1, 2.1, 2.1), red)
    add_box("Right", (1.05, 0, 1), (0.1, 2.1, 2.1), green)
    add_box("Tall Block", (-0.35, 0.3, 0.6), (0.6, 0.6, 1.2), white, rotation=(0, 0, math.radians(17)))
    add_box("Short Block", (0.35, -0.35, 0.3), (0.6, 0.6, 0.6), white, rotation=(0, 0, math.radians(-17)))
    light_data = bpy.data.lights.new("Area Light", "AREA")
    light_data.size = 0.5
    light_data.energy = 40.0
    light = bpy.data.objects.new("Area Light", light_data)
    light.location = (0, 0, 1.98)
    scene.collection.objects.link(light)
    set_world_color(scene, (0.0, 0.0, 0.0))
    add_camera(scene, (0, -3.9, 1.0), (0, 0, 1.0), lens=35.0)
    return scene


def build_outdoor_sky():
    scene = reset_scene("Outdoor Sky")
    stone = material("Stone", (0.6, 0.55, 0.5))
    add_box("Ground", (0, 0, -0.05), (40, 40, 0.1), stone)
    for i in range(5):
        add_box(f"Column {i}", (-3 + 1.5 * i, 1.0, 1.25), (0.4, 0.4, 2.5), stone)
    add_box("Lintel", (0, 1.0, 2.65), (6.8, 0.6, 0.3), stone)
    add_box("Bench", (0.5, -1.2, 0.25), (2.0, 0.5, 0.5), stone)
    set_world_color(scene, (0.55, 0.7, 1.0), strength=1.0)
    add_camera(scene, (4.5, -7.0, 2.2), (0, 0.5, 1.0), lens=30.0)
    return scene


def build_object_on_ground():
    scene = reset_scene("Object on Ground")
    clay, floor = material("Clay", (0.8, 0.45, 0.3)), material("Floor", (0.7, 0.7, 0.7))
    add_box("Ground", (0, 0, -0.05), (20, 20, 0.1), floor)
    bpy.ops.mesh.primitive_monkey_add(size=1.4, location=(0, 0, 0.75), rotation=(math.radians(-20), 0, 0))
    monkey = bpy.context.active_object
    monkey.modifiers.new("Subdivision", "SUBSURF").levels = 2
    bpy.ops.object.shade_smooth()
    monkey.data.materials.append(clay)
    bpy.ops.mesh.primitive_torus_add(location=(1.4, 0.4, 0.25), major_radius=0.5, minor_radius=0.22)
    bpy.context.active_object.data.materials.append(clay)
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 3.0
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (math.radians(40), math.radians(10), math.radians(30))
    scene.collection.objects.link(sun)
    set_world_color(scene, (0.4, 0.5, 0.7), strength=0.8)
    add_camera(scene, (2.8, -4.2, 2.2), (0.3, 0, 0.6), lens=40.0)
    return scene


def build_street_canyon():
    scene = reset_scene("Street Canyon")
    asphalt, plaster, brick = (material("Asphalt", (0.25, 0.25, 0.27)), material("Plaster", (0.75, 0.7, 0.62)),
                               material("Brick", (0.55, 0.3, 0.22)))
    add_box("Street", (0, 10, -0.05), (60, 60, 0.1), asphalt)
    for side, mat in ((-1, plaster), (1, brick)):
        for i in range(6):
            height = 9.0 + 3.0 * ((i * 7 + (side > 0) * 3) % 4)
            add_box(f"Building {side:+d} {i}", (side * 5.5, -4 + 6.5 * i, height / 2), (5.0, 6.0, height), mat)
            for floor in range(1, int(height // 3)):
                add_box(f"Balcony {side:+d} {i} {floor}", (side * 2.6, -4 + 6.5 * i, floor * 3.0),
                        (0.8, 3.0, 0.15), mat)
    set_world_color(scene, (0.6, 0.75, 1.0), strength=1.5)
    add_camera(scene, (0.8, -9.0, 1.7), (0, 12, 3.0), lens=28.0)
    return scene


def add_sun(scene, energy, rotation_deg, angle_deg=1.0):
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = energy
    sun_data.angle = math.radians(angle_deg)
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = tuple(math.radians(a) for a in rotation_deg)
    scene.collection.objects.link(sun)
    return sun


def build_street_eye_level():
    scene = reset_scene("Street Eye Level")
    asphalt = material("Asphalt", (0.28, 0.28, 0.3))
    facades = (material("Sandstone", (0.72, 0.62, 0.48)), material("Render", (0.78, 0.76, 0.72)),
               material("Brick", (0.55, 0.3, 0.22)))
    add_box("Ground", (0, 20, -0.05), (200, 200, 0.1), asphalt)
    for side in (-1, 1):
        for i in range(12):
            height = 10.0 + 4.0 * ((i * 5 + (side > 0) * 2) % 4)
            width = 8.0
            y = -50.0 + 9.0 * i
            add_box(f"Building {side:+d} {i}", (side * (7.0 + width / 2), y, height / 2), (width, 8.6, height),
                    facades[(i + (side > 0)) % len(facades)])
    # the sun from the right, low: the left row's facades are sunlit, the right row's in shade
    add_sun(scene, 4.0, (58, 0, 70))
    set_world_color(scene, (0.5, 0.65, 0.95), strength=0.8)
    add_camera(scene, (2.0, -12.0, 1.6), (-1.5, 20.0, 4.0), lens=30.0)
    return scene


def build_window_interior():
    scene = reset_scene("Window Interior")
    wall, wood = material("Wall", (0.75, 0.74, 0.7)), material("Wood", (0.5, 0.34, 0.2))
    outside = material("Lawn", (0.25, 0.35, 0.15))
    add_box("Lawn", (0, 0, -0.06), (60, 60, 0.1), outside)
    add_box("Floor", (0, 0, -0.05), (6.2, 5.2, 0.1), wood)
    add_box("Ceiling", (0, 0, 3.05), (6.2, 5.2, 0.1), wall)
    add_box("Wall West", (-3.05, 0, 1.5), (0.1, 5.2, 3.0), wall)
    add_box("Wall North", (0, 2.55, 1.5), (6.2, 0.1, 3.0), wall)
    add_box("Wall South", (0, -2.55, 1.5), (6.2, 0.1, 3.0), wall)
    # the east wall round a window 2 m wide, from 0.8 m to 2.2 m
    add_box("Wall East Below", (3.05, 0, 0.4), (0.1, 5.2, 0.8), wall)
    add_box("Wall East Above", (3.05, 0, 2.6), (0.1, 5.2, 0.8), wall)
    add_box("Wall East Left", (3.05, -1.8, 1.5), (0.1, 1.6, 1.4), wall)
    add_box("Wall East Right", (3.05, 1.8, 1.5), (0.1, 1.6, 1.4), wall)
    add_box("Table", (-0.8, 0.6, 0.4), (1.4, 0.8, 0.8), wood)
    # the sun through the window onto the floor: the room is lit by that patch's bounce
    add_sun(scene, 5.0, (50, 0, 95))
    set_world_color(scene, (0.5, 0.65, 0.95), strength=0.6)
    add_camera(scene, (-2.6, -2.1, 1.4), (1.0, 0.6, 0.7), lens=22.0)
    return scene


SHOT_FRAMES = 8
SHOT_RESOLUTION = (320, 180)


def animate(obj, frames_and_values, path="location"):
    """Keyframes of `obj`'s `path`, linear between them (a camera move at an even speed)."""
    for frame, value in frames_and_values:
        setattr(obj, path, value)
        obj.keyframe_insert(path, frame=frame)
    action = obj.animation_data.action
    curves = action.fcurves if hasattr(action, "fcurves") else [c for layer in action.layers for s in layer.strips
                                                                 for bag in s.channelbags for c in bag.fcurves]
    for curve in curves:
        for key in curve.keyframe_points:
            key.interpolation = "LINEAR"


def shot_scene(name: str):
    scene = reset_scene(name)
    scene.frame_start, scene.frame_end = 1, SHOT_FRAMES
    scene.render.resolution_x, scene.render.resolution_y = SHOT_RESOLUTION
    return scene


def build_room_pan():
    scene = shot_scene("Room Pan")
    white, red = material("White", (0.75, 0.75, 0.75)), material("Red", (0.7, 0.06, 0.05))
    add_box("Floor", (0, 0, -0.05), (6.2, 5.2, 0.1), white)
    add_box("Ceiling", (0, 0, 2.85), (6.2, 5.2, 0.1), white)
    add_box("Back", (0, 2.55, 1.4), (6.2, 0.1, 2.8), white)
    add_box("Front", (0, -2.55, 1.4), (6.2, 0.1, 2.8), white)
    add_box("Red Wall", (-3.05, 0, 1.4), (0.1, 5.2, 2.8), red)
    add_box("East", (3.05, 0, 1.4), (0.1, 5.2, 2.8), white)
    add_box("Plinth", (0.4, 0.8, 0.45), (0.9, 0.9, 0.9), white, rotation=(0, 0, math.radians(20)))
    light_data = bpy.data.lights.new("Area Light", "AREA")
    light_data.size, light_data.energy = 1.0, 250.0
    light = bpy.data.objects.new("Area Light", light_data)
    light.location = (0, 0, 2.78)
    scene.collection.objects.link(light)
    set_world_color(scene, (0.0, 0.0, 0.0))
    camera = add_camera(scene, (-1.6, -2.2, 1.5), (-1.6, 1.0, 1.0), lens=24.0)
    animate(camera, [(1, (-1.6, -2.2, 1.5)), (SHOT_FRAMES, (1.4, -1.5, 1.5))])
    # the pan: it turns a little right as it moves right, so the red wall leaves the frame
    start = tuple(camera.rotation_euler)
    animate(camera, [(1, start), (SHOT_FRAMES, (start[0], start[1], start[2] + math.radians(-10)))],
            "rotation_euler")
    return scene


def build_street_dolly():
    scene = build_street_eye_level()
    scene.name = "Street Dolly"
    scene.frame_start, scene.frame_end = 1, SHOT_FRAMES
    scene.render.resolution_x, scene.render.resolution_y = SHOT_RESOLUTION
    animate(scene.camera, [(1, (2.0, -12.0, 1.6)), (SHOT_FRAMES, (1.0, -4.0, 1.6))])
    return scene


def build_moving_crate():
    scene = shot_scene("Moving Crate")
    white, green = material("White", (0.75, 0.75, 0.75)), material("Green", (0.1, 0.55, 0.12))
    crate = material("Crate", (0.8, 0.8, 0.78))
    add_box("Floor", (0, 0, -0.05), (8, 8, 0.1), white)
    add_box("Back", (0, 2.05, 1.5), (8, 0.1, 3.0), white)
    add_box("Green Wall", (-2.05, 0, 1.5), (0.1, 8, 3.0), green)
    box = add_box("Crate", (-1.4, 0.6, 0.4), (0.8, 0.8, 0.8), crate)
    animate(box, [(1, (-1.4, 0.6, 0.4)), (SHOT_FRAMES, (0.8, -0.2, 0.4))])
    add_sun(scene, 3.0, (40, 0, 30))
    set_world_color(scene, (0.5, 0.6, 0.8), strength=0.5)
    camera = add_camera(scene, (1.5, -4.5, 1.6), (-0.6, 0.8, 0.6), lens=28.0)
    animate(camera, [(1, tuple(camera.rotation_euler)),
                     (SHOT_FRAMES, tuple(a + b for a, b in zip(camera.rotation_euler, (0, 0, math.radians(-6)))))],
            "rotation_euler")
    return scene


def textured_material(name, color_a, color_b, scale):
    """A diffuse material whose colour is a procedural noise between two colours (the texture
    reaches Diffuse Color like an image texture would, with no file beside the .blend)."""
    mat = material(name, color_a)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = scale
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (*color_a, 1.0)
    ramp.color_ramp.elements[1].color = (*color_b, 1.0)
    links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    return mat


def build_city_block():
    import random

    scene = reset_scene("City Block")
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    rng = random.Random(7)
    ground = textured_material("Paving", (0.35, 0.34, 0.32), (0.55, 0.53, 0.5), 40.0)
    facades = [textured_material(f"Facade {i}", a, b, 6.0) for i, (a, b) in enumerate((
        ((0.7, 0.62, 0.5), (0.8, 0.74, 0.62)), ((0.5, 0.28, 0.2), (0.62, 0.36, 0.26)),
        ((0.6, 0.6, 0.62), (0.75, 0.75, 0.78)), ((0.45, 0.5, 0.42), (0.58, 0.62, 0.52))))]
    add_box("Ground", (0, 0, -0.05), (640, 640, 0.1), ground)     # under every building (grid +-288 m)
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    block = bpy.context.active_object
    meshes = []
    for mat in facades:   # one mesh per material, shared by every building that wears it
        mesh = block.data.copy()
        mesh.materials.append(mat)
        meshes.append(mesh)
    bpy.data.objects.remove(block)
    grid, pitch = 48, 12.0
    for i in range(grid):
        for j in range(grid):
            x, y = (i - grid / 2 + 0.5) * pitch, (j - grid / 2 + 0.5) * pitch
            if abs(x) < 20 and abs(y) < 20:
                continue                                   # the plaza
            width, depth, height = rng.uniform(6, 9), rng.uniform(6, 9), rng.uniform(6, 30)
            building = bpy.data.objects.new(f"Building {i} {j}", meshes[rng.randrange(len(meshes))])
            building.location = (x, y, height / 2)
            building.scale = (width, depth, height)
            scene.collection.objects.link(building)
    bpy.ops.mesh.primitive_monkey_add(size=6.0, location=(0, 0, 4.5), rotation=(math.radians(-10), 0, math.radians(200)))
    statue = bpy.context.active_object
    statue.name = "Statue"
    statue.modifiers.new("Subdivision", "SUBSURF").levels = 5
    statue.modifiers["Subdivision"].render_levels = 5
    bpy.ops.object.shade_smooth()
    statue.data.materials.append(material("Bronze", (0.55, 0.4, 0.25)))
    add_box("Plinth", (0, 0, 0.75), (5, 5, 1.5), facades[2])
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 3.5
    sun_data.angle = math.radians(2)
    sun = bpy.data.objects.new("Sun", sun_data)
    sun.rotation_euler = (math.radians(50), math.radians(15), math.radians(40))
    scene.collection.objects.link(sun)
    set_world_color(scene, (0.5, 0.65, 0.95), strength=0.9)
    add_camera(scene, (0.0, -44.0, 3.0), (0.0, 0.0, 5.0), lens=20.0)   # down a street to the plaza
    return scene


def render_pass_exr(scene, path: Path):
    """A small multilayer EXR with the passes the engine reads, and the camera in its header."""
    from ssdo_addon import Camera
    from ssdo_addon.files import exr_io

    scene.render.resolution_x, scene.render.resolution_y = PASS_RESOLUTION
    scene.cycles.samples = 32
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01  # no anti-aliasing: Position and Normal stay consistent
    layer = scene.view_layers[0]
    layer.use_pass_position = True
    layer.use_pass_normal = True
    layer.use_pass_diffuse_color = True
    layer.use_pass_diffuse_direct = True
    layer.use_pass_emit = True
    layer.use_pass_z = True
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):
        settings.media_type = "MULTI_LAYER_IMAGE"
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"
    scene.render.filepath = str(path)
    scene.render.use_stamp_filename = False   # no path of the machine that made it in the header
    bpy.ops.render.render(write_still=True)

    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene.camera.evaluated_get(depsgraph)
    width, height = PASS_RESOLUTION
    world_to_camera = camera.matrix_world.inverted()
    world_to_ndc = camera.calc_matrix_camera(depsgraph, x=width, y=height, scale_x=scene.render.pixel_aspect_x,
                                             scale_y=scene.render.pixel_aspect_y) @ world_to_camera
    # A normal render: its Diffuse Direct holds the world's light (black here), as the header says.
    exr_io.add_camera_attributes(path, Camera(width, height, [list(r) for r in world_to_camera],
                                              [list(r) for r in world_to_ndc]), direct_has_world=True)


def main():
    builders = {"cornell_box": build_cornell_box, "outdoor_sky": build_outdoor_sky,
                "object_on_ground": build_object_on_ground, "street_canyon": build_street_canyon,
                "city_block": build_city_block, "street_eye_level": build_street_eye_level,
                "window_interior": build_window_interior, "room_pan": build_room_pan,
                "street_dolly": build_street_dolly, "moving_crate": build_moving_crate}
    wanted = [name for name in sys.argv[1:] if name in builders] or list(builders)
    for name, build in ((n, builders[n]) for n in wanted):
        scene = build()
        bpy.ops.wm.save_as_mainfile(filepath=str(HERE / f"{name}.blend"), compress=True, copy=True)
        if name == "cornell_box":
            render_pass_exr(scene, HERE / "cornell_passes.exr")
        print(f"wrote {name}.blend")


if __name__ == "__main__":
    main()
