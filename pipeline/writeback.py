"""Putting the SSDO layers back into Blender: images, a compositor node group, a multilayer EXR."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import bpy
import numpy as np

from ssdo_addon import SSDOInputError
from ssdo_addon.files import exr_io, paths
from ssdo_addon.files.display import ViewSettings
from ssdo_addon.files.frame_exr import write_frame_exr
from ssdo_addon.lighting.finished_frame import bounce_light
from ssdo_addon.options import BY_NAME

from .. import compat
from ..handlers import frame_capture
from ..properties import command_value
from .scene_state import SettingsGuard

IMAGE_NAMES = {"direct": "SSDO Direct", "indirect": "SSDO Indirect", "ao": "SSDO AO", "lit": "SSDO Lit",
               "combined": "SSDO Combined", "diffuse_color": "SSDO Diffuse Color",
               "bounce": "SSDO Bounce"}   # what the compositor's group adds (finished_frame.bounce_light)
GROUP_NAME = "SSDO"
# The group takes the render it composites apart: its Image, Diffuse Color and Diffuse Indirect
# come from that render (its Render Layers node), SSDO Indirect from the last SSDO run.
GROUP_INPUTS = ("Image", "Diffuse Color", "Diffuse Indirect", "SSDO Indirect")
GROUP_VERSION = 2         # 1 added SSDO's light on top of the render's own bounce
NODE_PREFIX = "SSDO "
# The group's inputs that come from the render it composites (compat.PASS_SOCKETS kinds).
RENDER_INPUTS = {"Image": "image", "Diffuse Color": "diffuse_color", "Diffuse Indirect": "diffuse_indirect"}
GROUP_PASS_FLAGS = ("use_pass_diffuse_color", "use_pass_diffuse_indirect", "use_pass_normal")
# The render's Diffuse Indirect reaches the group denoised as the render's image is (Cycles
# denoises Combined alone, so swapping out the raw pass would leave its noise in the composite;
# Apply on Render's frames subtract it denoised the same way: frame_capture._denoised_indirect):
# Diffuse Indirect x Diffuse Color through OpenImageDenoise, then / Diffuse Color. The Denoise
# node is muted (the raw pass passes) for a render that is not denoised (follow_engine).
DENOISE_NODE = NODE_PREFIX + "Indirect Denoise"
INDIRECT_NODES = (DENOISE_NODE + " Diffuse Light", DENOISE_NODE, NODE_PREFIX + "Indirect Denoised")


def set_image(name: str, pixels: np.ndarray, colorspace: str):
    """A float image in bpy.data, created or resized as needed; pixels (H, W, C), row 0 at the top."""
    pixels = np.asarray(pixels, np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    height, width = pixels.shape[:2]
    rgba = np.empty((height, width, 4), np.float32)
    upward = rgba[::-1]                               # Blender's row 0 is the bottom: filled once, in place
    upward[..., :3] = pixels[..., :3] if pixels.shape[2] >= 3 else pixels[..., :1]
    upward[..., 3] = pixels[..., 3] if pixels.shape[2] == 4 else 1.0
    image = bpy.data.images.get(name)
    if image is not None and (not image.is_float or image.source != "GENERATED"):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    elif tuple(image.size) != (width, height):
        # a new generated buffer of that size: image.scale() leaves the pixels at the old size
        # while a render job runs (Apply on Render cropped to a border, after a whole frame)
        image.generated_width, image.generated_height = width, height
    compat.set_colorspace(image, colorspace)
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image


# Whose SSDO image an image is, and which (custom properties of the image): the compositor group
# of one scene reads its images, so another scene's run must never write them. Images are found
# by these, not by name: Blender 4.x cuts a long name (a scene's) at 63 characters.
IMAGE_OWNER, IMAGE_KEY = "ssdo_scene", "ssdo_image"


def _owned(scene, key: str):
    return next((image for image in bpy.data.images
                 if image.get(IMAGE_OWNER) == scene.name_full and image.get(IMAGE_KEY) == key), None)


def scene_images(scene) -> dict:
    """{key: image} of the SSDO images `scene` has now (none before its first run)."""
    return {key: image for key in IMAGE_NAMES if (image := _owned(scene, key)) is not None}


def _new_image_name(scene, key: str) -> str:
    """The plain names (SSDO Combined) are one scene's: the first lit in a file, as nearly every
    file has one scene (its SSDO Lit, which every run writes, says which); any other scene's
    images have its name after them, `SSDO Combined (Shot 2)`."""
    lit = bpy.data.images.get(IMAGE_NAMES["lit"])
    owner = lit.get(IMAGE_OWNER) if lit is not None else None
    plain = owner is None or owner == scene.name_full or owner not in bpy.data.scenes
    return IMAGE_NAMES[key] if plain else f"{IMAGE_NAMES[key]} ({scene.name_full})"


def write_images(scene, result, diffuse_color, geometry=None, world_light=None) -> dict:
    """`scene`'s SSDO images (its own, or new ones: _new_image_name). result: a recipe.Lighting;
    geometry: the pixels it lit, for the group's edge-spread bounce; world_light: the world's light
    traced apart that the render lacks (world_apart.py), which the group's bounce then brings too."""
    bounce = bounce_light(result, geometry, world_light=world_light) if geometry is not None else None
    layers = {"direct": (result.direct, compat.LINEAR_COLORSPACE),
              "indirect": (result.indirect, compat.LINEAR_COLORSPACE),
              "lit": (result.lit, compat.LINEAR_COLORSPACE),
              "ao": (result.ao, compat.DATA_COLORSPACE),
              "combined": (result.combined, compat.LINEAR_COLORSPACE),
              "bounce": (bounce, compat.LINEAR_COLORSPACE),
              "diffuse_color": (diffuse_color, compat.LINEAR_COLORSPACE)}
    images = {}
    for key, (pixels, colorspace) in layers.items():
        if pixels is not None:
            own = _owned(scene, key)
            images[key] = set_image(own.name if own is not None else _new_image_name(scene, key), pixels,
                                    colorspace)
            images[key][IMAGE_OWNER], images[key][IMAGE_KEY] = scene.name_full, key
    return images


def ssdo_group():
    """The SSDO node group, built once: Image + (SSDO Indirect - Diffuse Indirect) x Diffuse Color,
    the render's own diffuse bounce swapped for SSDO's (with none, SSDO's is added). The render's
    world is in its Image, so SSDO Direct never enters here."""
    group = bpy.data.node_groups.get(GROUP_NAME)
    if group is not None and group.bl_idname == "CompositorNodeTree" and group.get("ssdo_version") == GROUP_VERSION:
        return group
    if group is not None:
        group.name = GROUP_NAME + " (old)"   # an earlier version's, which added the bounce on top
    group = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
    group["ssdo_version"] = GROUP_VERSION
    compat.ensure_group_sockets(group, GROUP_INPUTS, ("Image",))
    group_in = group.nodes.new("NodeGroupInput")
    group_in.location = (-600, 0)
    group_out = group.nodes.new("NodeGroupOutput")
    group_out.location = (400, 0)
    swap, swap_a, swap_b, swap_out = compat.new_mix(group, "SUBTRACT")
    swap.location, swap.label = (-300, -100), "SSDO Indirect - Diffuse Indirect"
    mul, mul_a, mul_b, mul_out = compat.new_mix(group, "MULTIPLY")
    mul.location, mul.label = (-100, -100), "x Diffuse Color"
    total, total_a, total_b, total_out = compat.new_mix(group, "ADD")
    total.location, total.label = (150, 0), "+ Render"
    links = group.links
    links.new(group_in.outputs["SSDO Indirect"], swap_a)
    links.new(group_in.outputs["Diffuse Indirect"], swap_b)
    swap_b.default_value = (0.0, 0.0, 0.0, 1.0)        # unlinked (Eevee has no such pass): nothing to swap
    links.new(swap_out, mul_a)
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


def _render_layers(tree, view_layer):
    """The compositor's Render Layers node of `view_layer` (added if it has none)."""
    node = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers" and n.layer == view_layer.name
                 and not n.name.startswith(NODE_PREFIX + "Capture")), None)
    if node is None:
        node = tree.nodes.new("CompositorNodeRLayers")
        node.layer = view_layer.name
        node.location = (-200, 0)
    return node


@dataclass
class Wiring:
    """What wiring the SSDO group changed that the user is told of: the passes it switched on, and
    the name of the node group copied for this scene to wire it into (5.x: one another scene
    shares, or a library's), if any."""
    enabled: list = field(default_factory=list)
    copied_from: str | None = None
    png: str | None = None          # the finished frame's PNG written beside the EXR, if any

    def notes(self, scene) -> list:
        notes = []
        if self.enabled:
            listed = self.enabled[0] if len(self.enabled) == 1 else \
                f"{', '.join(self.enabled[:-1])} and {self.enabled[-1]}"
            notes.append(f"switched on the {listed} passes for the compositor")
        if self.copied_from is not None:
            notes.append(f"SSDO wired into {compat.compositor_tree_or_none(scene).name}, this scene's own copy of "
                         f"{self.copied_from} (shared with another scene or linked), which is left as it was")
        return notes


def setup_compositor(scene, images: dict, view_layer=None, world_apart: bool = False) -> Wiring:
    """Put the SSDO group right after the render's image; idempotent, deletes no user node.

    The group swaps the render's own diffuse bounce for SSDO's, so it is part of the render: the
    Render Layers node of the view layer that was lit feeds every one of its inputs (a run from
    another view layer rewires them all), and the group feeds whatever that render's image fed on
    its way to the compositor's output, so the user's grading nodes work on the finished frame
    (Render Layers -> SSDO -> Invert -> output). With no such chain the group feeds the output.
    Diffuse Color and Diffuse Indirect are switched on for the view layer (and stay on: every
    later render needs them). world_apart: the images are of an Eevee render whose world was
    hidden from its surfaces (world_apart.py): the group brings that light too and stays live.
    Returns what the user is told of (Wiring).
    """
    view_layer = view_layer or scene.view_layers[0]
    enabled = [flag for flag in GROUP_PASS_FLAGS if hasattr(view_layer, flag) and not getattr(view_layer, flag)]
    for flag in enabled:
        setattr(view_layer, flag, True)
    tree, copied_from = compat.own_compositor_tree(scene)
    target = compat.output_input_socket(scene, tree)
    group_node = _node(tree, NODE_PREFIX + "Group", "CompositorNodeGroup", (350, 0))
    if group_node.node_tree is not ssdo_group():
        group_node.node_tree = ssdo_group()
    render_layers = _render_layers(tree, view_layer)
    _out_of_users_chain(tree, group_node)
    _feed_from_render(tree, render_layers, group_node, images)
    if not (target.is_linked and _upstream(group_node, target.links[0].from_node)):
        _after_render_image(tree, target, group_node, compat.pass_socket(render_layers, "image"))
    follow_engine(scene, world_apart)
    return Wiring(_enabled_names(enabled), copied_from)


def _out_of_users_chain(tree, group_node) -> None:
    """A group fed by a node of the user's (wired by an earlier version, right before the output)
    is taken out of that chain: what fed it feeds the group's consumers, and the group goes back
    in after the render's image. A group fed by a Render Layers node keeps its consumers."""
    image = group_node.inputs["Image"]
    source = image.links[0].from_socket if image.is_linked else None
    if source is None or source.node.bl_idname == "CompositorNodeRLayers":
        return
    for link in [link for link in tree.links if link.from_node == group_node]:
        tree.links.new(source, link.to_socket)


def _feed_from_render(tree, render_layers, group_node, images: dict) -> None:
    """Every group input from `render_layers` (the render's Diffuse Indirect denoised, as its image
    is) and SSDO Indirect from its image node; an input the render has no pass for is unlinked."""
    for name in INDIRECT_NODES:          # the add-on's own, rebuilt below: their links go with them
        if name in tree.nodes:
            tree.nodes.remove(tree.nodes[name])
    for socket_name, kind in RENDER_INPUTS.items():
        _link_or_unlink(tree, compat.pass_socket(render_layers, kind), group_node.inputs[socket_name])
    _denoise_swapped_indirect(tree, render_layers, group_node)
    bounce = images.get("bounce", images.get("indirect"))
    if bounce is not None:
        image_node = _node(tree, NODE_PREFIX + "SSDO Indirect", "CompositorNodeImage", (100, -550))
        image_node.image = bounce
        tree.links.new(image_node.outputs["Image"], group_node.inputs["SSDO Indirect"])


def _link_or_unlink(tree, source, target) -> None:
    if source is not None:
        tree.links.new(source, target)
        return
    for link in list(target.links):
        tree.links.remove(link)


def _after_render_image(tree, target, group_node, image) -> None:
    """The group's output in place of the render's `image` wherever that image reaches the
    compositor's output (`target`) through the user's nodes; with no such path, into `target`."""
    readers = [socket for node in _nodes_upstream(target.node) if node != group_node
               for socket in node.inputs if socket.is_linked and socket.links[0].from_socket == image]
    for socket in readers or [target]:
        tree.links.new(group_node.outputs["Image"], socket)


def _denoise_swapped_indirect(tree, render_layers, group_node) -> None:
    """Feed the group's Diffuse Indirect through new INDIRECT_NODES, from the render's Diffuse
    Indirect, Diffuse Color and Normal; without those passes it stays fed from the raw pass."""
    light, albedo, normal = (compat.pass_socket(render_layers, kind)
                             for kind in ("diffuse_indirect", "diffuse_color", "normal"))
    target = group_node.inputs["Diffuse Indirect"]
    if light is None or albedo is None or normal is None:
        return
    location = group_node.location
    new = lambda node, name, at: _named(tree.nodes.new(node) if isinstance(node, str) else node, name, at)
    denoised = frame_capture.denoised_light(tree, new, DENOISE_NODE, (location[0] - 350, location[1] - 250),
                                            light, albedo, normal, prefilter="ACCURATE")
    denoised.node[_VIEW_LAYER] = render_layers.layer
    divide, numerator, denominator, quotient = compat.new_mix(tree, "DIVIDE")
    _named(divide, INDIRECT_NODES[2], (location[0] - 150, location[1] - 250))
    tree.links.new(denoised, numerator)
    tree.links.new(albedo, denominator)
    tree.links.new(quotient, target)


def _named(node, name, location):
    node.name = node.label = name
    node.location = location
    return node


_MUTED_FOR_EEVEE = "ssdo_muted_for_eevee"
_VIEW_LAYER = "ssdo_view_layer"


def follow_engine(scene, world_apart: bool = False) -> None:
    """Mute the SSDO group for an Eevee render, so its frame passes through as rendered: Eevee's
    image already holds its own indirect light and it writes no Diffuse Indirect to swap out
    (bench/eevee_frames.py: Eevee's image + SSDO's bounce 0.118 against Eevee's own 0.070
    outdoors). A Cycles render gets the swap, and so does the Render Result of an Eevee job whose
    world Apply on Render traced apart (`world_apart`): its image lacks the world's light."""
    tree = compat.compositor_tree_or_none(scene)
    node = tree.nodes.get(NODE_PREFIX + "Group") if tree is not None else None
    if node is None:
        return
    denoise = tree.nodes.get(DENOISE_NODE)
    if denoise is not None:
        denoise.mute = not frame_capture.render_denoised(scene, scene.view_layers.get(denoise.get(_VIEW_LAYER, "")))
    eevee = scene.render.engine.startswith("BLENDER_EEVEE") and not world_apart
    if eevee and not node.mute:
        node.mute = True
        node[_MUTED_FOR_EEVEE] = True
    elif not eevee and node.get(_MUTED_FOR_EEVEE):    # only a mute of ours is undone, never the user's
        node.mute = False
        del node[_MUTED_FOR_EEVEE]


def _enabled_names(flags) -> list:
    return [flag[len("use_pass_"):].replace("_", " ") for flag in flags]


def _upstream(node, start) -> bool:
    """Whether `node` feeds `start` through any chain of links (or is it)."""
    return any(found == node for found in _nodes_upstream(start))


def _nodes_upstream(start) -> list:
    """`start` and every node that feeds it through a chain of links, each once."""
    found, todo = {}, [start]
    while todo:
        node = todo.pop()
        if node.name not in found:
            found[node.name] = node
            todo.extend(link.from_node for socket in node.inputs for link in socket.links)
    return list(found.values())


def bypass_group(guard, scene) -> None:
    """While `guard` holds, feed the compositor's output from what feeds the SSDO group, not the group.

    In an animation render the compositor runs for a frame before `render_post`, so the group
    would composite the previous frame's SSDO images; Apply on Render writes each frame's own
    lighting to its files instead, and the composite holds the render as it is."""
    tree = compat.compositor_tree_or_none(scene)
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


def frame_output_path(path: str, frame: int, number_always: bool = False, suffix: str = "") -> str:
    """Blender-style output path: '//' is the .blend folder, an existing folder gets ssdo_####.exr,
    and the file name is numbered as Blender numbers its frames, `suffix` after the number
    (paths.numbered_exr). An empty path is refused, and a '//' one while the .blend is not saved:
    either would write into whatever folder the process was started in."""
    if not path.strip():
        raise SSDOInputError("SSDO's Output path is empty: set the folder (and file name) its EXRs and PNGs go "
                             "to, for example //ssdo_ beside the .blend")
    if path.startswith("//") and not bpy.data.filepath:
        raise SSDOInputError(f"SSDO's Output path {path} is beside the .blend, which is not saved yet: save it, or "
                             "give the Output path a folder of its own")
    path = bpy.path.abspath(path)
    if os.path.isdir(path) and not path.endswith(("/", "\\")):
        path += os.sep
    return paths.numbered_exr(path, frame, number_always, suffix)


def view_settings(scene) -> ViewSettings:
    """The scene's colour management, as the core names it."""
    view = scene.view_settings
    return ViewSettings(display_device=scene.display_settings.display_device, view_transform=view.view_transform,
                        look=view.look, exposure=float(view.exposure), gamma=float(view.gamma))


def save_png(scene, image, path: str) -> None:
    """`image` saved as Blender saves a render: an 8-bit PNG through the scene's view transform,
    look, exposure and gamma (Image.save_render), written atomically; the scene's output format
    is switched for the call and back."""
    temporary = os.path.join(os.path.dirname(path) or ".", f".{os.path.basename(path)}.tmp-{os.getpid()}.png")
    guard = SettingsGuard()
    try:
        compat.set_png(guard, scene.render.image_settings)
        image.save_render(temporary, scene=scene)
        os.replace(temporary, path)
    finally:
        guard.restore()
        if os.path.exists(temporary):
            os.unlink(temporary)


def publish(scene, passes, result, contents, camera, exr_path=None, compositor=True, frame=None,
            view_layer=None, lit_with=None, context=None, bounce_with_world: bool = False) -> Wiring:
    """Everything a run hands to the user: the images, the compositor group (if the scene asks
    for it and `compositor`) and, given a path, the multilayer EXR and the finished frame's PNG
    beside it. Returns what the compositor's wiring changed (Wiring: to tell the user).

    The EXR is written on a second thread while Blender makes the images and the PNG (OpenImageIO
    releases the GIL): at 1080p the three took 1.1 s one after the other. Its arguments are read
    from the scene here, on the calling thread. It is staged beside its path (paths.staged) and
    moved there once the images and the compositor are done, so a run that fails before (or is
    interrupted) leaves no EXR, as when it was written after them; a PNG that fails leaves the
    EXR, as it did."""
    world_light = frame.world_light if bounce_with_world else None
    if not exr_path:
        return _images_and_compositor(scene, passes, result, compositor, view_layer, world_light)[1]
    check_writable(exr_path)
    png_error = None
    with paths.staged(exr_path) as staged, ThreadPoolExecutor(1) as writer:   # left once the EXR is written
        written = writer.submit(write_exr, staged, passes, result, contents, camera, frame=frame,
                                view=view_settings(scene), lit_with=lit_with, with_passes=scene.ssdo.exr_passes,
                                context=context, codec=command_value(scene.ssdo, BY_NAME["exr_codec"]))
        images, wiring = _images_and_compositor(scene, passes, result, compositor, view_layer, world_light)
        try:
            if "combined" in images:
                wiring.png = os.path.splitext(exr_path)[0] + ".png"
                save_png(scene, images["combined"], wiring.png)
        except Exception as error:      # raised once the EXR is in place, as when it was written first
            png_error = error
        written.result()
    if png_error is not None:
        raise png_error
    return wiring


def _images_and_compositor(scene, passes, result, compositor, view_layer, world_light=None):
    images = write_images(scene, result, passes.diffuse_color, passes.mask, world_light)
    wiring = setup_compositor(scene, images, view_layer) if compositor and scene.ssdo.output_compositor else Wiring()
    return images, wiring


def check_writable(path: str) -> None:
    """An SSDOInputError naming the folder when `path` cannot be written (before any work)."""
    exr_io.check_output_folder(path)


def write_exr(path: str, passes, result, contents, camera, frame=None, view=None, lit_with=None,
              with_passes: bool = True, context=None, codec: str = exr_io.DEFAULT_EXR_CODEC) -> None:
    """The frame's EXR as every entry point writes it (frame_exr.write_frame_exr), under the
    passes' view layer: `python -m ssdo_addon passes` then re-runs on it with no options and gets
    the same layers and finished frame (without a guard band, whose border is cropped off)."""
    write_frame_exr(path, passes, result, contents, camera, frame=frame, view=view, lit_with=lit_with,
                    with_passes=with_passes, context=context, codec=codec, layer=passes.layer or "ViewLayer")
