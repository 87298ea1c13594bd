"""A fingerprint of everything in a world that can change its light, for the baked world map's cache.

Nodes are read through Blender's RNA rather than a list of attributes: every setting a node adds to
the plain Node (enums, numbers, vectors, a Color Ramp's stops, a curve's points, an image, a node
group's own nodes, recursively) and every socket value counts, so a setting this module never
heard of still re-bakes the map. What only lays the editor out (location, label, size, selection,
colour, frame) is the plain Node's and is left out, so moving a node keeps the bake.
"""

from __future__ import annotations

import hashlib
import os

import bpy

from .scene_state import plain_copy

# Never light: RNA's self-description, UI selection, animation (its values are read as they are now).
_UNLIT = frozenset({"rna_type", "select", "animation_data", "preview"})
# Nodes that only lay the editor out (a frame's own settings are its label's size and shrink).
_LAYOUT_NODES = frozenset({"NodeFrame"})
# Deep enough for node -> mapping -> curves -> points -> location; RNA structs nest no deeper here.
_MAX_DEPTH = 6
_IMAGE_SETTINGS = ("filepath", "source", "alpha_mode", "generated_type", "generated_width", "generated_height",
                   "use_generated_float", "generated_color", "frame_duration", "is_dirty")


def world_key(world) -> str:
    """A digest of the world's own settings, its node tree and what the nodes use (images,
    groups). Equal digests mean equal light."""
    if world is None:
        return "none"
    tree_state = _tree_state(world.node_tree, set()) if world.node_tree is not None else None
    own = _struct_state(world, _id_housekeeping() | {"node_tree"}, set(), 0)
    return hashlib.sha1(repr((world.name_full, own, tree_state)).encode()).hexdigest()


def _id_housekeeping() -> frozenset:
    """Every data-block's bookkeeping (users, library, session id...): no light."""
    return frozenset(p.identifier for p in bpy.types.ID.bl_rna.properties)


def _node_layout() -> frozenset:
    """The plain Node's properties but `mute`: where it sits and how it looks in the editor. Its
    sockets are read separately."""
    return frozenset(p.identifier for p in bpy.types.Node.bl_rna.properties) - {"mute"}


def _tree_state(tree, trees_seen: set):
    """Nodes (by name) with their settings and socket values, and the links between them."""
    if tree.name_full in trees_seen:          # a group used twice, or nested in itself
        return ("tree", tree.name_full)
    trees_seen.add(tree.name_full)
    layout = _node_layout()
    nodes = [(node.bl_idname, node.name, node.mute, _struct_state(node, layout, trees_seen, 0),
              _sockets_state(node.inputs), _sockets_state(node.outputs))
             for node in sorted(tree.nodes, key=lambda n: n.name) if node.bl_idname not in _LAYOUT_NODES]
    links = sorted((link.from_node.name, link.from_socket.identifier, link.to_node.name, link.to_socket.identifier,
                    link.is_muted) for link in tree.links)
    return nodes, links


def _sockets_state(sockets):
    """Each socket's value: an unlinked input's is the node's, an output's is an RGB or Value node's."""
    return [(socket.identifier, plain_copy(socket.default_value)) for socket in sockets
            if hasattr(socket, "default_value")]


def _struct_state(struct, skipped: frozenset, trees_seen: set, depth: int):
    """(identifier, value) of every property of an RNA struct but `skipped` and _UNLIT, nested
    structs and collections (Color Ramp stops, curve points) walked, data-blocks fingerprinted."""
    state = []
    for prop in struct.bl_rna.properties:
        name = prop.identifier
        if name in skipped or name in _UNLIT:
            continue
        value = getattr(struct, name, None)
        if prop.type == "POINTER":
            state.append((name, _pointer_state(value, trees_seen, depth)))
        elif prop.type == "COLLECTION":
            state.append((name, [_pointer_state(item, trees_seen, depth) for item in value]))
        else:
            state.append((name, plain_copy(value)))
    return state


def _pointer_state(value, trees_seen: set, depth: int):
    if value is None:
        return None
    if isinstance(value, bpy.types.NodeTree):
        return _tree_state(value, trees_seen)
    if isinstance(value, bpy.types.Image):
        return _image_state(value)
    if isinstance(value, bpy.types.ID):          # an object, a text...: which one
        return (type(value).__name__, value.name_full)
    if depth >= _MAX_DEPTH:
        return type(value).__name__
    return _struct_state(value, frozenset(), trees_seen, depth + 1)


def _image_state(image):
    """Which image, how it is read, and what it holds: its file's time, its packed data's size,
    or, when edited in memory (dirty), its pixels."""
    state = [image.name_full, tuple(image.size), image.colorspace_settings.name]
    state += [(name, plain_copy(getattr(image, name))) for name in _IMAGE_SETTINGS if hasattr(image, name)]
    if image.packed_file is not None:
        state.append(("packed", image.packed_file.size))
    path = bpy.path.abspath(image.filepath, library=image.library) if image.filepath else ""
    if path and os.path.isfile(path):
        state.append(("mtime", os.path.getmtime(path)))
    if image.is_dirty and image.has_data:
        state.append(("pixels", _pixels_digest(image)))
    return state


def _pixels_digest(image) -> str:
    import numpy as np

    pixels = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(pixels)
    return hashlib.sha1(pixels.tobytes()).hexdigest()

