"""The user's own Eevee render (Apply on Render) with the world's light traced apart.

With no light probe baked, Eevee's world light reaches every surface unshadowed: a window-lit
room comes out several times the truth, and the render's light cannot be taken apart. So for
the job the world is kept for what the camera sees (the background, through a Light Path node's
Is Camera Ray) and hidden from every surface, and the frame holds Eevee's lamps alone. Cycles
then traces the world's light alone on the same pixels, as it does beside Eevee's passes for
Render SSDO (pass_render.world_light_by_cycles), in a scene of its own that shares every
object: a render handler in background mode may render another scene, never its own. The
finished frame adds that light (FrameSource.world_light), counted once.
"""

from __future__ import annotations

import contextlib
import os

import bpy

from ssdo_addon.lighting.recipe import PassContents

from . import pass_render, scene_inputs

CAMERA_ONLY_WORLD = "SSDO World Seen by the Camera"
WORLD_SCENE = "SSDO World Light"


def reason_not_apart(scene, settings) -> str | None:
    """None when the job's Eevee frames get the world traced apart; else why they keep Eevee's
    own world light (and Eevee's frame as rendered)."""
    if not scene.render.engine.startswith("BLENDER_EEVEE"):
        return "not an Eevee render"
    if not PassContents.for_world_light(settings.world_light.lower(), "EEVEE").direct_has_world:
        return "World Light is Screen Space"
    if scene.world is None:
        return "the scene has no world"
    if scene.render.use_multiview:
        return "the render has several views"
    if scene_inputs.cropped_window(scene) is not None:
        return "the render is cropped to its border"
    return None


def hide_world_from_surfaces(guard, scene) -> None:
    """For the render, a copy of the scene's world that only camera rays see; `guard` puts the
    world back and removes the copy."""
    world = scene.world.copy()
    world.name = CAMERA_ONLY_WORLD
    guard.on_restore(lambda: bpy.data.worlds.remove(world))
    if world.node_tree is None or not world.use_nodes:      # 4.x: a plain colour
        colour = tuple(world.color)
        world.use_nodes = True
        background = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
        background.inputs["Color"].default_value = colour + (1.0,)
        background.inputs["Strength"].default_value = 1.0
    tree = world.node_tree
    output = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld" and n.is_active_output),
                  next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"), None))
    surface = output.inputs["Surface"] if output is not None else None
    if surface is not None and surface.is_linked:
        seen = surface.links[0].from_socket
        path = tree.nodes.new("ShaderNodeLightPath")
        mix = tree.nodes.new("ShaderNodeMixShader")
        tree.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
        tree.links.new(seen, mix.inputs[2])             # input 1, unlinked: no light at all
        tree.links.new(mix.outputs["Shader"], surface)
    guard.set(scene, "world", world)


@contextlib.contextmanager
def scene_apart(scene, world, frame: int, name: str = WORLD_SCENE):
    """A copy of `scene` that shares its objects, at `frame`, with `world` (or the copy's own
    where None) and no compositing of the user's: what a render handler may render in background
    mode, where it can never render its own scene. Removed on leaving."""
    copied = scene.copy()
    copied.name = name
    moved = frame != scene.frame_current
    try:
        if world is not None:
            copied.world = world
        if moved:      # a frame lit once the job has ended: its objects where they were at that frame
            copied.frame_set(frame)
        else:
            copied.frame_current = frame
        if hasattr(copied, "compositing_node_group"):      # 5.x: the tree is shared, not copied
            copied.compositing_node_group = None
        elif copied.node_tree is not None:                 # 4.x: the copy's own; its nodes read the user's scene
            copied.node_tree.nodes.clear()
        yield copied
    finally:
        bpy.data.scenes.remove(copied)
        if moved:      # the objects it shares back where the scene's own frame has them
            scene.frame_set(scene.frame_current)


def traced_world_light(scene, world, view_layer_name: str, frame: int, samples: int, denoise: bool, folder: str):
    """(H, W, 3): `world`'s light on each pixel of `scene`'s frame `frame`, before albedo,
    traced by Cycles alone (no lamp, no bounce) in a scene that shares `scene`'s objects."""
    with scene_apart(scene, world, frame) as traced:
        layer = traced.view_layers[view_layer_name]
        path = os.path.join(folder, f"world_light_{frame:04d}.exr")
        return pass_render.world_light_by_cycles(traced, layer, samples, path, 0.0, denoise)
