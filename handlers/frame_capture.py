"""Capturing the passes of the user's own F12 or animation render, frame by frame.

`Render Result` has no pixels in background renders and render handlers cannot save it, so for
the automatic mode a File Output node is added to the compositor for the duration of the render:
it writes the passes SSDO reads as a multilayer EXR per frame into a temporary folder, before
`render_post` fires. The node, its Render Layers source and any compositor tree made for them are
removed again when the render ends.
"""

import os

import bpy

from .. import compat

CAPTURE_NODE = "SSDO Capture"
CAPTURE_LAYERS_NODE = "SSDO Capture Layers"
FILE_PREFIX = "ssdo_capture_"
# The passes captured (compat.PASS_SOCKETS kinds), and the render's whole frame for the finished
# frame: its Image socket, written as Combined.
CAPTURED = ("position", "normal", "diffuse_color", "diffuse_direct", "emission", "diffuse_indirect", "vector",
            "glossy_color")
FRAME_SLOT = "Combined"
# The render's Diffuse Indirect x Diffuse Color, denoised, when the render is (see _denoised_indirect).
DENOISED_INDIRECT_SLOT = "Denoised Indirect Light"


def temporary_nodes(guard, scene):
    """The scene's compositor tree with compositing on, and `new(node type or node, name)` adding
    (or adopting) nodes that `guard` removes again (with any tree made for them)."""
    created_tree = compat.has_node_group_compositor(scene) and scene.compositing_node_group is None
    before = set()
    if not compat.has_node_group_compositor(scene):
        before = {n.name for n in scene.node_tree.nodes} if scene.node_tree is not None else set()
        guard.set(scene, "use_nodes", True)
    guard.set(scene.render, "use_compositing", True)
    tree = compat.compositor_tree(scene)
    # 4.x fills the tree it makes when use_nodes is first switched on (Render Layers, Composite):
    # those nodes are removed afterwards too
    names = [] if compat.has_node_group_compositor(scene) else [n.name for n in tree.nodes if n.name not in before]

    def new(node_type, name: str, location=(-600, 600)):
        node = tree.nodes.new(node_type) if isinstance(node_type, str) else node_type
        node.name = name
        node.location = location
        names.append(node.name)
        return node

    def remove():
        for name in names:
            node = tree.nodes.get(name)
            if node is not None:
                tree.nodes.remove(node)
        if created_tree and scene.compositing_node_group == tree and not tree.nodes:
            scene.compositing_node_group = None
            bpy.data.node_groups.remove(tree)

    guard.on_restore(remove)
    return tree, new


def mute_users_nodes(guard, tree, keep=None) -> None:
    """Mute every node now in `tree` but `keep` (the output) until `guard` restores: a render of
    the add-on's must neither run the user's compositing nor write a file of theirs."""
    for node in tree.nodes:
        if node != keep and not node.mute:
            guard.set(node, "mute", True)


def exr_file_output(guard, new, name: str, folder: str, prefix: str):
    """A File Output node writing a multilayer float EXR `<folder>/<prefix><frame>.exr`, no slots yet."""
    output = new("CompositorNodeOutputFile", name, (-300, 600))
    # written once and read once, straight away, on this machine: compressing it only costs time
    compat.set_multilayer_exr(guard, output.format, codec="NONE")
    compat.file_output_to(output, folder, prefix)
    return output


add_slot = compat.add_file_slot


def install(guard, scene, view_layers, folder: str) -> None:
    """Add the capture nodes of each of `view_layers` to the compositor (a Render Layers node and
    a File Output node each, files named by the layer's place in the list: captured_file);
    `guard` removes them afterwards. Where the user switched compositing off, the capture turns
    it on: their nodes are muted meanwhile, so that none runs or writes a file, and the first
    layer's image feeds the output as it would uncomposited."""
    compositing = compat.compositing_enabled(scene)
    tree, new = temporary_nodes(guard, scene)
    if not compositing:
        result_socket = compat.existing_output_socket(scene, tree)
        mute_users_nodes(guard, tree, keep=result_socket.node if result_socket is not None else None)
    for index, view_layer in enumerate(view_layers):
        layers = _capture_layer(guard, scene, tree, new, view_layer, folder, index)
        if not compositing and index == 0:
            _plain_output(guard, scene, tree, layers)


def _capture_layer(guard, scene, tree, new, view_layer, folder: str, index: int):
    """The capture nodes of one view layer; returns its Render Layers node."""
    tag = "" if index == 0 else f" {index + 1}"
    layers = new("CompositorNodeRLayers", CAPTURE_LAYERS_NODE + tag, (-600, 600 - 700 * index))
    layers.layer = view_layer.name
    output = exr_file_output(guard, new, CAPTURE_NODE + tag, folder, _file_prefix(index))
    for kind in CAPTURED:
        socket = compat.pass_socket(layers, kind, enabled_only=True)
        if socket is not None:
            add_slot(output, socket)
    add_slot(output, compat.pass_socket(layers, "image"), FRAME_SLOT)
    if render_denoised(scene, view_layer):
        _denoised_indirect(tree, new, layers, output, tag)
    return layers


def render_denoised(scene, view_layer) -> bool:
    """Whether Cycles denoises the render's image of `view_layer` (None: the scene's setting alone)."""
    layer_denoised = getattr(getattr(view_layer, "cycles", None), "use_denoising", True)
    return scene.render.engine == "CYCLES" and scene.cycles.use_denoising and layer_denoised


def _denoised_indirect(tree, new, layers, output, tag: str = "") -> None:
    """The render's own bounce, denoised as its image was: the finished frame subtracts it from
    the denoised image, and Cycles denoises Combined alone, so the raw Diffuse Indirect's noise
    would stay in the frame. Diffuse Indirect x Diffuse Color through OpenImageDenoise with the
    render's albedo and normal (prefiltered: they carry the render's own pixel filter and samples);
    the core divides the albedo back out (passes.with_denoised_indirect)."""
    socket = {kind: compat.pass_socket(layers, kind, enabled_only=True)
              for kind in ("diffuse_indirect", "diffuse_color", "normal")}
    if any(value is None for value in socket.values()):
        return
    denoised = denoised_light(tree, new, "SSDO Capture Denoise" + tag, (-600, 300), socket["diffuse_indirect"],
                              socket["diffuse_color"], socket["normal"], prefilter="ACCURATE")
    add_slot(output, denoised, DENOISED_INDIRECT_SLOT)


def denoised_light(tree, new, name: str, location, light, albedo, normal, prefilter: str):
    """The output socket of OpenImageDenoise on light x albedo (a diffuse pass times its Diffuse
    Color), with that albedo and `normal` as its guides; nodes added through `new` (removed with
    the render's guard). The caller divides the albedo back out."""
    multiply, a, b, product = compat.new_mix(tree, "MULTIPLY")
    new(multiply, f"{name} Diffuse Light", (location[0] - 150, location[1]))
    tree.links.new(light, a)
    tree.links.new(albedo, b)
    denoise = new("CompositorNodeDenoise", name, location)
    compat.set_denoise_options(denoise, prefilter, "BALANCED")
    tree.links.new(product, denoise.inputs["Image"])
    tree.links.new(albedo, denoise.inputs["Albedo"])
    tree.links.new(normal, denoise.inputs["Normal"])
    return denoise.outputs["Image"]


def _plain_output(guard, scene, tree, layers) -> None:
    """Compositing was off: for the job the output is fed straight from the render's image."""
    target = compat.existing_output_socket(scene, tree)
    if target is None:
        return
    previous = target.links[0].from_socket if target.is_linked else None
    tree.links.new(compat.pass_socket(layers, "image"), target)

    def relink():
        if previous is not None:
            tree.links.new(previous, target)
        else:
            for link in list(target.links):
                tree.links.remove(link)

    guard.on_restore(relink)


def _file_prefix(index: int) -> str:
    return FILE_PREFIX if index == 0 else f"{FILE_PREFIX}{index}_"


def captured_file(folder: str, frame: int, index: int = 0, view_suffix: str = "") -> str:
    """The capture of the `index`-th view layer installed, of the view with `view_suffix`: a
    multi-view render's File Output writes a file per view, the suffix after the frame number
    (Blender's own per-view naming); a render with a single view left has none."""
    plain = os.path.join(folder, f"{_file_prefix(index)}{frame:04d}.exr")
    viewed = f"{os.path.splitext(plain)[0]}{view_suffix}.exr"
    return viewed if os.path.exists(viewed) or not os.path.exists(plain) else plain
