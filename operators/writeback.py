"""Putting the SSDO layers back into Blender: images, a compositor node group, a multilayer EXR."""

from __future__ import annotations

import os

import bpy
import numpy as np

from ..ssdo_addon import exr_io
from . import compat

IMAGE_NAMES = {"direct": "SSDO Direct", "indirect": "SSDO Indirect", "ao": "SSDO AO", "lit": "SSDO Lit",
               "diffuse_color": "SSDO Diffuse Color"}
GROUP_NAME = "SSDO"
GROUP_INPUTS = ("Image", "Diffuse Color", "SSDO Direct", "SSDO Indirect")
NODE_PREFIX = "SSDO "


def set_image(name: str, pixels: np.ndarray, colorspace: str):
    """A float image in bpy.data, created or resized as needed; pixels (H, W, C), row 0 at the top."""
    pixels = np.asarray(pixels, np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    height, width = pixels.shape[:2]
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., :3] = pixels[..., :3] if pixels.shape[2] >= 3 else pixels[..., :1]
    image = bpy.data.images.get(name)
    if image is not None and (not image.is_float or image.source != "GENERATED"):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    elif tuple(image.size) != (width, height):
        image.scale(width, height)
    compat.set_colorspace(image, colorspace)
    image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())  # Blender's row 0 is the bottom
    image.update()
    return image


def write_images(result, diffuse_color) -> dict:
    """result: a recipe.Lighting."""
    images = {"direct": set_image(IMAGE_NAMES["direct"], result.direct, compat.LINEAR_COLORSPACE),
              "indirect": set_image(IMAGE_NAMES["indirect"], result.indirect, compat.LINEAR_COLORSPACE),
              "ao": set_image(IMAGE_NAMES["ao"], result.ao, compat.DATA_COLORSPACE),
              "lit": set_image(IMAGE_NAMES["lit"], result.lit, compat.LINEAR_COLORSPACE)}
    if diffuse_color is not None:
        images["diffuse_color"] = set_image(IMAGE_NAMES["diffuse_color"], diffuse_color, compat.LINEAR_COLORSPACE)
    return images


def ssdo_group():
    """The SSDO node group: Image + (SSDO Direct + SSDO Indirect) x Diffuse Color, built once."""
    group = bpy.data.node_groups.get(GROUP_NAME)
    if group is not None and group.bl_idname == "CompositorNodeTree":
        return group
    group = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
    compat.ensure_group_sockets(group, GROUP_INPUTS, ("Image",))
    group_in = group.nodes.new("NodeGroupInput")
    group_in.location = (-600, 0)
    group_out = group.nodes.new("NodeGroupOutput")
    group_out.location = (400, 0)
    add, add_a, add_b, add_out = compat.new_mix(group, "ADD")
    add.location, add.label = (-300, -100), "SSDO Direct + Indirect"
    mul, mul_a, mul_b, mul_out = compat.new_mix(group, "MULTIPLY")
    mul.location, mul.label = (-100, -100), "x Diffuse Color"
    total, total_a, total_b, total_out = compat.new_mix(group, "ADD")
    total.location, total.label = (150, 0), "+ Render"
    links = group.links
    links.new(group_in.outputs["SSDO Direct"], add_a)
    links.new(group_in.outputs["SSDO Indirect"], add_b)
    links.new(add_out, mul_a)
    links.new(group_in.outputs["Diffuse Color"], mul_b)
    links.new(group_in.outputs["Image"], total_a)
    links.new(mul_out, total_b)
    links.new(total_out, group_out.inputs["Image"])
    return group


def _node(tree, name, node_type, location):
    node = tree.nodes.get(name)
    if node is None or node.bl_idname != node_type:
        node = tree.nodes.new(node_type)
        node.name = name
        node.location = location
    node.label = name
    return node


def setup_compositor(scene, images: dict):
    """Insert the SSDO group before the compositor's output; idempotent, deletes no user node.

    Whatever fed the output before feeds the group's Image input, so the user's own chain keeps
    working; with no chain, the Render Layers image does.
    """
    tree = compat.compositor_tree(scene)
    target = compat.output_input_socket(scene, tree)
    group_node = _node(tree, NODE_PREFIX + "Group", "CompositorNodeGroup", (350, 0))
    group_node.node_tree = ssdo_group()
    for key, socket_name, y in (("diffuse_color", "Diffuse Color", -250), ("direct", "SSDO Direct", -400),
                                ("indirect", "SSDO Indirect", -550)):
        if key not in images:
            continue
        image_node = _node(tree, NODE_PREFIX + socket_name, "CompositorNodeImage", (100, y))
        image_node.image = images[key]
        if not group_node.inputs[socket_name].is_linked:
            tree.links.new(image_node.outputs["Image"], group_node.inputs[socket_name])

    previous = target.links[0].from_socket if target.is_linked else None
    if previous is None or previous.node != group_node:
        if previous is None:
            render_layers = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers"), None)
            if render_layers is None:
                render_layers = tree.nodes.new("CompositorNodeRLayers")
                render_layers.location = (-200, 0)
            previous = render_layers.outputs["Image"]
        if not group_node.inputs["Image"].is_linked:
            tree.links.new(previous, group_node.inputs["Image"])
        tree.links.new(group_node.outputs["Image"], target)
    return group_node


def bypass_group(guard, scene) -> None:
    """While `guard` holds, feed the compositor's output from what feeds the SSDO group, not the group.

    In an animation render the compositor runs for a frame before `render_post`, so the group
    would composite the previous frame's SSDO images; Apply on Render writes each frame's own
    lighting to its files instead, and the composite holds the render as it is."""
    tree = scene.compositing_node_group if compat.has_node_group_compositor(scene) else scene.node_tree
    group_node = tree.nodes.get(NODE_PREFIX + "Group") if tree is not None else None
    if group_node is None or not group_node.inputs["Image"].is_linked:
        return
    source = group_node.inputs["Image"].links[0].from_socket
    targets = [link.to_socket for link in tree.links if link.from_node == group_node]
    for target in targets:
        tree.links.new(source, target)

    def relink():
        for target in targets:
            tree.links.new(group_node.outputs["Image"], target)

    guard.on_restore(relink)


def frame_output_path(path: str, frame: int) -> str:
    """Blender-style output path: '//' is the .blend folder, '#'s become the frame number,
    a folder gets ssdo_####.exr."""
    path = bpy.path.abspath(path)
    if path.endswith(("/", "\\")) or os.path.isdir(path):
        path = os.path.join(path, "ssdo_####.exr")
    if "#" in path:
        start = path.rindex("#")
        while start > 0 and path[start - 1] == "#":
            start -= 1
        width = len(path[start:]) - len(path[start:].lstrip("#"))
        path = path[:start] + str(frame).zfill(width) + path[start + width:]
    if not path.lower().endswith(".exr"):
        path += ".exr"
    return path


def publish(scene, passes, result, contents, camera, exr_path=None, compositor=True) -> None:
    """Everything a run hands to the user: the images, the compositor group (if the scene asks
    for it and `compositor`) and, given a path, the multilayer EXR."""
    images = write_images(result, passes.diffuse_color)
    if compositor and scene.ssdo.output_compositor:
        setup_compositor(scene, images)
    if exr_path:
        write_exr(exr_path, passes, result, contents, camera)


def write_exr(path: str, passes, result, contents, camera) -> None:
    """Passes + SSDO layers + camera + what Diffuse Direct holds: `python -m ssdo_addon passes`
    re-runs on it and gets the same layers (without a guard band, whose border is cropped off, and
    given the world's colour for a screen-space world light, which the file does not hold)."""
    layers = {"Position": passes.position, "Normal": passes.normal}
    letters = {"Position": "XYZ", "Normal": "XYZ"}
    if passes.diffuse_color is not None:
        layers["Diffuse Color"] = passes.diffuse_color
    if passes.diffuse_direct is not None:
        layers["Diffuse Direct"] = passes.diffuse_direct
    if passes.emission is not None:
        layers["Emission"] = passes.emission
    if passes.depth is not None:
        layers["Depth"] = passes.depth[..., None]
        letters["Depth"] = "Z"
    layers.update(result.layers())
    exr_io.write_layers(path, layers, camera=camera, layer_prefix=passes.layer or "ViewLayer", letters=letters,
                        direct_has_world=contents.direct_has_world)
