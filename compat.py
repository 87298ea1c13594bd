"""Every difference between Blender 4.2-4.5 and 5.x that the add-on meets, detected by feature.

- Compositor: 4.x `scene.node_tree` (with `scene.use_nodes`) and a Composite node; 5.x
  `scene.compositing_node_group`, a node group whose Group Output is the result.
- Mix nodes: 4.x `CompositorNodeMixRGB`; 5.x `ShaderNodeMix` (RGBA), whose sockets repeat names.
- Multilayer EXR output: 5.x needs `media_type = 'MULTI_LAYER_IMAGE'` before the format.
- Eevee's engine id: `BLENDER_EEVEE_NEXT` in 4.2-4.5, `BLENDER_EEVEE` in 5.x.
- New worlds: 4.x has no node tree and uses `world.color`; 5.x makes a 0.05-grey Background
  node tree and ignores `use_nodes = False`.
- Render Layers sockets: 5.x names passes in full (`Diffuse Color`), 4.x short (`DiffCol`).
- File Output nodes: 4.x `base_path` and `layer_slots` (removing a slot leaks in 4.5), 5.x
  `directory`, `file_name` and `file_output_items`.
"""

import os

import bpy

LINEAR_COLORSPACE = "Linear Rec.709"
DATA_COLORSPACE = "Non-Color"
# Render Layers output sockets of the passes the add-on reads: 5.x names first, then 4.x.
PASS_SOCKETS = {"image": ("Image",), "position": ("Position",), "normal": ("Normal",),
                "diffuse_color": ("Diffuse Color", "DiffCol"), "diffuse_direct": ("Diffuse Direct", "DiffDir"),
                "diffuse_indirect": ("Diffuse Indirect", "DiffInd"), "emission": ("Emission", "Emit"),
                "glossy_color": ("Glossy Color", "GlossCol"),
                "vector": ("Vector",)}


def pass_socket(render_layers, kind: str, enabled_only: bool = False):
    """The Render Layers node's output socket for a pass kind (PASS_SOCKETS), or None."""
    return next((render_layers.outputs[name] for name in PASS_SOCKETS[kind] if name in render_layers.outputs
                 and (render_layers.outputs[name].enabled or not enabled_only)), None)


def has_node_group_compositor(scene) -> bool:
    return hasattr(scene, "compositing_node_group")


def eevee_engine_id() -> str:
    engines = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"


def engine_id(choice: str) -> str:
    return "CYCLES" if choice == "CYCLES" else eevee_engine_id()


def _set_image_format(guard, image_settings, values: dict) -> None:
    """Set image-format settings in the order given (media type, format, then what the format
    offers), undone by `guard` as one unit in that same order: a PNG's depth 8 cannot be set
    while the format is still EXR, so restoring attribute by attribute in reverse would fail."""
    names = [name for name in values if hasattr(image_settings, name)]
    old = {name: getattr(image_settings, name) for name in names}

    def undo():
        for name in names:
            try:
                setattr(image_settings, name, old[name])
            except (TypeError, ValueError):  # e.g. a codec the restored format does not offer
                pass

    guard.on_restore(undo)
    for name in names:
        setattr(image_settings, name, values[name])


def set_multilayer_exr(guard, image_settings, codec: str = "ZIP") -> None:
    """Float multilayer EXR (ZIP-compressed unless told otherwise), undone by `guard`."""
    _set_image_format(guard, image_settings, {"media_type": "MULTI_LAYER_IMAGE", "file_format": "OPEN_EXR_MULTILAYER",
                                              "color_depth": "32", "exr_codec": codec})


def set_png(guard, image_settings) -> None:
    """8-bit RGBA PNG, undone by `guard`."""
    _set_image_format(guard, image_settings, {"media_type": "IMAGE", "file_format": "PNG", "color_mode": "RGBA",
                                              "color_depth": "8"})


def compositing_enabled(scene) -> bool:
    """Whether a render runs the scene's compositor: 4.x also asks for `scene.use_nodes`."""
    return scene.render.use_compositing and (has_node_group_compositor(scene) or scene.use_nodes)


def compositor_tree_or_none(scene):
    """The scene's compositor node tree, or None (nothing made)."""
    return scene.compositing_node_group if has_node_group_compositor(scene) else scene.node_tree


def compositor_tree(scene):
    """The scene's compositor node tree, created if the scene has none."""
    if has_node_group_compositor(scene):
        tree = scene.compositing_node_group
        if tree is None:
            tree = bpy.data.node_groups.new(f"{scene.name} Compositor", "CompositorNodeTree")
            scene.compositing_node_group = tree
        return tree
    if not scene.use_nodes:
        scene.use_nodes = True
    return scene.node_tree


def own_compositor_tree(scene):
    """(the scene's compositor node tree to wire SSDO into, created if the scene has none; the
    name of the group it was copied from, or None). On 5.x a scene's compositor is a node group
    that other scenes may composite with too (Python's scene.copy() shares it) or that is linked
    from a library: such a group is first copied for this scene alone, so that SSDO wired into it
    (this scene's images, its view layer) never changes another scene's composite or the
    library's data. A group used inside another node tree is not looked for. 4.x trees are the
    scene's own."""
    tree = compositor_tree(scene)
    if not has_node_group_compositor(scene):
        return tree, None
    shared = any(other != scene and other.compositing_node_group == tree for other in bpy.data.scenes)
    if not shared and tree.library is None:
        return tree, None
    copy = tree.copy()
    copy.name = f"{tree.name} ({scene.name})"
    scene.compositing_node_group = copy
    return copy, tree.name


def _interface_socket(tree, name, in_out, socket_type="NodeSocketColor"):
    for item in tree.interface.items_tree:
        if getattr(item, "item_type", "SOCKET") == "SOCKET" and item.in_out == in_out and item.name == name:
            return item
    return tree.interface.new_socket(name, in_out=in_out, socket_type=socket_type)


def ensure_group_sockets(tree, inputs, outputs) -> None:
    for name in inputs:
        _interface_socket(tree, name, "INPUT")
    for name in outputs:
        _interface_socket(tree, name, "OUTPUT")


def existing_output_socket(scene, tree):
    """The socket whose input is the compositor's result, or None when the tree has no output."""
    if has_node_group_compositor(scene):
        output = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        return next((s for s in output.inputs if s.type == "RGBA"), None) if output is not None else None
    composite = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    return composite.inputs["Image"] if composite is not None else None


def output_input_socket(scene, tree):
    """The socket whose input is the compositor's result (created if missing)."""
    if has_node_group_compositor(scene):
        output = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        if output is None:
            output = tree.nodes.new("NodeGroupOutput")
            output.location = (600, 0)
        _interface_socket(tree, "Image", "OUTPUT")
        return next(s for s in output.inputs if s.type == "RGBA")
    composite = next((n for n in tree.nodes if n.bl_idname == "CompositorNodeComposite"), None)
    if composite is None:
        composite = tree.nodes.new("CompositorNodeComposite")
        composite.location = (600, 0)
    return composite.inputs["Image"]


def new_mix(tree, blend_type: str):
    """A colour mix node: returns (node, input A, input B, output)."""
    if hasattr(bpy.types, "CompositorNodeMixRGB"):
        node = tree.nodes.new("CompositorNodeMixRGB")
        node.blend_type = blend_type
        node.inputs[0].default_value = 1.0
        return node, node.inputs[1], node.inputs[2], node.outputs[0]
    node = tree.nodes.new("ShaderNodeMix")
    node.data_type = "RGBA"
    node.blend_type = blend_type
    node.inputs[0].default_value = 1.0
    return node, node.inputs[6], node.inputs[7], node.outputs[2]


def new_black_world(name: str):
    """A world that gives no light on every line (see the module docstring for 5.x's grey one)."""
    world = bpy.data.worlds.new(name)
    world.color = (0.0, 0.0, 0.0)
    if world.node_tree is None:
        world.use_nodes = False
        return world
    for node in world.node_tree.nodes:
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
            node.inputs["Strength"].default_value = 0.0
    return world


def set_denoise_options(node, prefilter: str, quality: str) -> None:
    """The Denoise node's prefilter and quality: node properties in 4.x ('NONE', 'BALANCED'),
    menu input sockets in 5.x ('None', 'Balanced')."""
    if hasattr(node, "prefilter"):
        node.prefilter, node.quality = prefilter, quality
        return
    node.inputs["Prefilter"].default_value = prefilter.title()
    node.inputs["Quality"].default_value = quality.title()


def set_panorama_equirect(camera_data) -> None:
    camera_data.type = "PANO"
    if hasattr(camera_data, "panorama_type"):
        camera_data.panorama_type = "EQUIRECTANGULAR"
    else:  # older Cycles kept it on the Cycles camera settings
        camera_data.cycles.panorama_type = "EQUIRECTANGULAR"


def set_colorspace(image, name: str) -> None:
    try:
        image.colorspace_settings.name = name
    except TypeError:  # a colour configuration without that space: keep Blender's default
        pass


_FREE_SLOT = "ssdo_free_first_slot"   # custom property: the 4.x node's own first slot is not used yet


def file_output_to(node, folder: str, prefix: str) -> None:
    """A File Output node writing `<folder>/<prefix><frame>.<ext>`, with no slots of its own in use."""
    if hasattr(node, "base_path"):
        node.base_path = os.path.join(folder, prefix)
        # 4.5 leaks a removed input slot (one block, "Not freed memory blocks: 1" at exit, also
        # in plain bpy with no add-on): the node's own first slot is kept for the first pass
        node[_FREE_SLOT] = 1
    else:
        node.directory = folder + os.sep
        # 5.x numbers a still render's file only where the name says so (4.x always appends it)
        node.file_name = prefix + "####"
        node.file_output_items.clear()


def add_file_slot(node, socket, name=None):
    """A multilayer file slot for `socket` (named `name`, default the socket's); returns the node's
    new input, already linked."""
    name = name or socket.name
    if hasattr(node, "layer_slots") and node.get(_FREE_SLOT):   # 4.x: the node's own first slot
        del node[_FREE_SLOT]
        node.layer_slots[0].name = name
        target = node.inputs[0]
    elif hasattr(node, "layer_slots"):           # 4.x
        node.layer_slots.new(name)
        target = node.inputs[-1]
    else:
        kind = {"VECTOR": "VECTOR", "VALUE": "FLOAT"}.get(socket.type, "RGBA")
        node.file_output_items.new(kind, name)   # 5.x
        target = node.inputs[name]
    node.id_data.links.new(socket, target)
    return target
