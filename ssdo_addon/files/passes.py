"""What the kernel needs, read from a Blender multilayer EXR."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.parallel import over_row_bands
from ..errors import SSDOInputError
from ..scene.camera import Camera
from . import exr_io


@dataclass
class FrameSource:
    """One render's whole frame and the passes that take its diffuse bounce apart.

    image: (H, W, 4) Combined, linear RGBA; diffuse_color: (H, W, 3) of the same render;
    diffuse_indirect: (H, W, 3), or None for a render without a diffuse bounce (or an engine
    without the pass); world_in_image: whether the world's light on diffuse surfaces is in the
    image (False: SSDO Direct brings it); background_in_image: whether the world itself is seen in
    it, as background and in glossy and transmission (Cycles can hide the world from diffuse rays
    alone; a black-world render shows neither, and `background` puts its radiance back per pixel).
    """

    image: np.ndarray
    diffuse_color: np.ndarray
    diffuse_indirect: np.ndarray | None = None
    world_in_image: bool = True
    film_transparent: bool = False
    background_in_image: bool | None = None      # None: as world_in_image
    # The engine's own indirect light is in the image and cannot be taken out (Eevee: no Diffuse
    # Indirect pass, its world probe's light unshadowed in Diffuse Light): the frame is kept as is.
    own_light_inseparable: bool = False
    # The world's light on diffuse surfaces (before albedo), traced apart, that `image` lacks:
    # Eevee renders the lamps, Cycles the world (pipeline/pass_render.py); the finished frame adds it
    world_light: np.ndarray | None = None

    @property
    def shows_world(self) -> bool:
        return self.world_in_image if self.background_in_image is None else self.background_in_image


@dataclass
class RenderPasses:
    """Passes of one view layer, (H, W, C) float32, row 0 at the top."""

    layer: str
    position: np.ndarray
    normal: np.ndarray
    mask: np.ndarray
    diffuse_color: np.ndarray | None
    radiance: np.ndarray | None
    camera: Camera | None
    notes: list
    diffuse_direct: np.ndarray | None = None
    emission: np.ndarray | None = None
    depth: np.ndarray | None = None
    direct_has_world: bool | None = None   # as the file states it (recipe.CONTENTS_ATTRIBUTE), else None
    combined: np.ndarray | None = None     # (H, W, 4) the render's whole frame, when the file has it
    diffuse_indirect: np.ndarray | None = None   # the render's own diffuse bounce, when it has one
    attributes: dict | None = None          # the header's ssdo* statements (exr_io.open_exr)

    frame_diffuse_color: np.ndarray | None = None   # FRAME_ALBEDO, when the file has it
    # Blender's Vector pass, (H, W, 4 or 3): each pixel's motion in pixels (y up) towards the previous
    # frame (XY) and, negated, towards the next (ZW); a shot's pass render has it (shot/motion.py)
    vector: np.ndarray | None = None
    # the world's share of diffuse_direct where it was traced apart (Cycles' world beside Eevee's lamps)
    world_direct: np.ndarray | None = None
    # Glossy Color, when the render has it: what the senders' glossy side reflects (`reflectance`)
    glossy_color: np.ndarray | None = None

    @property
    def reflectance(self) -> np.ndarray | None:
        """What each sender passes on of the light that reaches it: Diffuse Color, plus Glossy
        Color where the render has it. A sender's glossy lobe reflects onto its neighbours too, in
        Cycles' Diffuse Indirect of theirs; sent as if diffuse (its share: the albedo of that lobe
        seen from the camera, Glossy Color), which is right on average over a rough lobe's
        directions, and never a highlight, since no glossy light pass is read."""
        if self.diffuse_color is None or self.glossy_color is None:
            return self.diffuse_color
        return (np.asarray(self.diffuse_color, np.float32) + np.asarray(self.glossy_color, np.float32)[..., :3])

    @property
    def sent(self) -> np.ndarray | None:
        """What each sender sends: `radiance` (its diffuse light and emission), plus its glossy
        lobe's share, Diffuse Direct x Glossy Color (`reflectance`). The lit image keeps `radiance`:
        a receiver's own glossy light is the render's."""
        if self.radiance is None or self.glossy_color is None or self.diffuse_direct is None:
            return self.radiance
        return sender_radiance(self.diffuse_direct, self.reflectance, self.emission)

    def frame_source(self, world_in_image: bool):
        """The render these passes came from as a FrameSource, or None without Combined.
        What the file states about its frame (FRAME_*_ATTRIBUTE) overrides `world_in_image`."""
        albedo = self.frame_diffuse_color if self.frame_diffuse_color is not None else self.diffuse_color
        if self.combined is None or albedo is None:
            return None
        stated = self.attributes or {}
        if self.world_direct is not None:       # the render's image has the lamps alone: the world apart
            return FrameSource(image=self.combined, diffuse_color=albedo, diffuse_indirect=self.diffuse_indirect,
                               world_in_image=False, film_transparent=bool(stated.get(FRAME_FILM_ATTRIBUTE, False)),
                               background_in_image=bool(stated.get(FRAME_BACKGROUND_ATTRIBUTE, False)),
                               world_light=self.world_direct)
        return FrameSource(image=self.combined, diffuse_color=albedo, diffuse_indirect=self.diffuse_indirect,
                           world_in_image=bool(stated.get(FRAME_WORLD_ATTRIBUTE, world_in_image)),
                           film_transparent=bool(stated.get(FRAME_FILM_ATTRIBUTE, False)),
                           background_in_image=(bool(stated[FRAME_BACKGROUND_ATTRIBUTE])
                                                if FRAME_BACKGROUND_ATTRIBUTE in stated else None))


def sender_radiance(diffuse_direct, diffuse_color, emission=None):
    """L_pixel, the light a pixel sends on: Diffuse Direct x Diffuse Color (+ Emission)."""
    direct, colour = np.asarray(diffuse_direct, np.float32), np.asarray(diffuse_color, np.float32)
    radiance = np.empty(direct.shape, np.float32)

    def send(rows):                  # in blocks of rows on threads: no full-frame temporaries
        np.multiply(direct[rows], colour[rows], out=radiance[rows])
        if emission is not None:
            radiance[rows] += np.asarray(emission[rows], np.float32)
    over_row_bands(radiance.shape[0], send)
    return radiance


def geometry_mask(normal, depth=None):
    """Geometry pixels: Blender writes zero normals on background (both engines), and Cycles
    a depth of 1e10 there."""
    normal = np.asarray(normal)
    mask = np.empty(normal.shape[:2], bool)

    def find(rows):                  # per channel, in blocks of rows: any() across 3 interleaved
        band = normal[rows]          # channels is numpy's slowest reduction (25 ms at 1080p)
        found = band[..., 0] != 0
        for channel in range(1, band.shape[-1]):
            found |= band[..., channel] != 0
        if depth is not None:
            found &= np.asarray(depth[rows]) < exr_io.BACKGROUND_DEPTH
        mask[rows] = found
    over_row_bands(mask.shape[0], find)
    return mask


FRAME_KINDS = ("combined", "diffuse_indirect")
# In EXRs this add-on writes: the finished frame's own albedo when it came from a filtered frame
# render (not the passes' Diffuse Color), and what that frame's image held.
FRAME_ALBEDO = "Frame Diffuse Color"
# The world's light on diffuse surfaces (before albedo) that the frame's image lacks, traced apart
# (Cycles beside Eevee's lamps): FrameSource.world_light, so that a re-light adds it again.
FRAME_WORLD_LIGHT = "Frame World Light"
FRAME_WORLD_ATTRIBUTE = "ssdoFrameHasWorld"
FRAME_FILM_ATTRIBUTE = "ssdoFrameFilmTransparent"
FRAME_BACKGROUND_ATTRIBUTE = "ssdoFrameShowsWorld"


def load_passes(path, view_layer: str | None = None, overrides: dict | None = None,
                frame: bool = True, view: str | None = None) -> RenderPasses:
    """Read Position, Normal, Diffuse Color/Direct, Emission and Depth of one view layer.

    overrides: {kind: pass name} for files whose passes are named differently, kinds as in
    exr_io.PASS_ALIASES ('position', 'normal', 'diffuse_color', 'diffuse_direct', 'emission').
    frame: also read Combined and Diffuse Indirect, the render's whole frame and its own bounce
    (False for a pass render whose frame is not the one kept).
    view: the view of a multi-view (stereo) EXR to read; each view has its own camera, so one
    must be named (an SSDOInputError lists them), and none for a file of one view.
    """
    overrides = overrides or {}
    exr = exr_io.open_exr(path, view)
    try:
        if exr.views and view is None:
            raise SSDOInputError(
                f"{path} is a multi-view EXR (views {', '.join(exr.views)}), each seen by its own camera: "
                f"light one view at a time with --view {exr.views[0]} (and that view's camera: "
                f"python -m ssdo_blender camera SCENE.blend --view {exr.views[0]} -o camera.json)")
        layers = exr_io.view_layers(exr)
        if view_layer is None:
            layer = layers[0] if layers else ""
        elif view_layer in layers:
            layer = view_layer
        else:
            raise SSDOInputError(f"{path}: no view layer {view_layer!r} with a Position pass "
                                 f"(found: {', '.join(layers) or 'none'})")
        kinds = ("position", "normal", "depth", "diffuse_color", "diffuse_direct", "emission", "vector",
                 "glossy_color") + \
            (FRAME_KINDS if frame else ())
        found = {kind: exr_io.find_pass(exr, layer, kind, overrides.get(kind)) for kind in kinds}
        if found["position"] is None and found["normal"] is None and \
                any(".SSDO " in name or name.startswith("SSDO ") for name in exr.channels):
            raise SSDOInputError(
                f"{path} holds SSDO's layers but not the passes they were lit from; write it with its "
                f"passes (EXR Passes in the panel, --exr-passes) to light it again")
        for kind in ("position", "normal"):
            if found[kind] is None:
                where = f"view layer {layer}" if layer else "any view layer"
                raise SSDOInputError(
                    f"{path}: no {kind.title()} pass in {where}; enable the {kind.title()} pass in View "
                    f"Layer Properties > Passes > Data, or name it with --{kind}-pass")
        own = {"frame_albedo": _own_layer(exr, layer, FRAME_ALBEDO) if frame else None,
               "world_direct": _own_layer(exr, layer, FRAME_WORLD_LIGHT) if frame else None}
        read = dict.fromkeys(found) | exr_io.read_passes(
            exr, {kind: names for kind, names in {**found, **own}.items() if names})
        frame_albedo, world_direct = read.pop("frame_albedo", None), read.pop("world_direct", None)
        camera = exr_io.camera_from_attributes(exr)
        stated = exr.attributes.get(exr_io.CONTENTS_ATTRIBUTE)
        attributes = dict(exr.attributes)
    finally:
        exr.close()

    notes = [f"{path} is a multi-view EXR: its view {view!r} lit"] if view is not None else []
    depth = read["depth"][..., 0] if read["depth"] is not None else None
    radiance = None
    if read["diffuse_direct"] is not None and read["diffuse_color"] is not None:
        radiance = sender_radiance(read["diffuse_direct"], read["diffuse_color"], read["emission"])
    else:
        notes.append("no Diffuse Direct and Diffuse Color passes: the indirect bounce is off")
    return RenderPasses(layer=layer, position=read["position"], normal=read["normal"],
                        mask=geometry_mask(read["normal"], depth), diffuse_color=read["diffuse_color"],
                        radiance=radiance, camera=camera, notes=notes, diffuse_direct=read["diffuse_direct"],
                        emission=read["emission"], depth=depth,
                        direct_has_world=None if stated is None else bool(stated),
                        combined=as_rgba(read.get("combined")), diffuse_indirect=read.get("diffuse_indirect"),
                        attributes=attributes, frame_diffuse_color=frame_albedo, vector=read["vector"],
                        world_direct=world_direct, glossy_color=read["glossy_color"])


def _own_layer(exr, layer: str, name: str):
    """The RGB channels of a layer this add-on writes into its EXRs (FRAME_ALBEDO, FRAME_WORLD_LIGHT), or None."""
    names = [f"{layer}.{name}.{c}" if layer else f"{name}.{c}" for c in "RGB"]
    return names if all(n in exr.channels for n in names) else None


def as_rgba(image):
    """(H, W, 3) with an opaque alpha added; RGBA and None as they are."""
    if image is None or image.shape[2] == 4:
        return image
    return np.concatenate([image, np.ones(image.shape[:2] + (1,), np.float32)], axis=-1)


# Below this albedo the diffuse light cannot be divided back out of a denoised radiance.
MIN_DENOISE_ALBEDO = 1e-3


# The context view's layers in an EXR (exr_io.CONTEXT_LAYER part): what compute_ssdo takes, as is.
CONTEXT_LETTERS = {"Position": "XYZ", "Normal": "XYZ", "Albedo": "RGB", "Radiance": "RGB", "Mask": "X"}


def context_layers(context) -> tuple:
    """(layers, camera, letters) of a context.ContextView, for exr_io.write_layers(context=...)."""
    height, width = np.shape(context.position)[:2]
    layers = {"Position": context.position, "Normal": context.normal,
              "Albedo": context.albedo if context.albedo is not None else np.zeros((height, width, 3), np.float32),
              "Radiance": context.radiance if context.radiance is not None else np.zeros((height, width, 3), np.float32),
              "Mask": (np.asarray(context.mask, np.float32) if context.mask is not None
                       else np.ones((height, width), np.float32))}
    return layers, context.camera, CONTEXT_LETTERS


def load_context(path):
    """The context view an EXR written by this add-on holds (context_layers), or None."""
    from ..scene.context import ContextView

    exr = exr_io.open_exr(path)
    try:
        camera = exr_io.context_camera(exr)
        if camera is None:
            return None
        read = {}
        for layer, letters in CONTEXT_LETTERS.items():
            where = [exr.channels.get(f"{exr_io.CONTEXT_LAYER}.{layer}.{c}") for c in letters]
            if any(w is None for w in where):
                return None
            subimage, first = where[0]
            data = exr._input.read_image(subimage, 0, first, first + len(letters), "float")
            if data is None:
                raise SSDOInputError(f"{path} is damaged or truncated: cannot read its context view")
            read[layer] = np.asarray(data, np.float32).reshape(camera.height, camera.width, len(letters))
    finally:
        exr.close()
    return ContextView(position=read["Position"], normal=read["Normal"], camera=camera, albedo=read["Albedo"],
                       radiance=read["Radiance"], mask=read["Mask"][..., 0] > 0.5)


def with_denoised_indirect(passes: RenderPasses, denoised_light) -> RenderPasses:
    """The passes with the render's own Diffuse Indirect replaced by a denoised Diffuse Indirect x
    Diffuse Color (`denoised_light`) divided by the albedo (the raw pass where it is too dark)."""
    if passes.diffuse_indirect is None or passes.diffuse_color is None:
        return passes
    light = np.asarray(denoised_light, np.float32)[..., :3]
    albedo = passes.diffuse_color
    usable = albedo > MIN_DENOISE_ALBEDO
    raw = np.asarray(passes.diffuse_indirect, np.float32)[..., :3]
    indirect = np.where(usable, np.maximum(light, 0) / np.where(usable, albedo, 1), raw).astype(np.float32)
    from dataclasses import replace

    return replace(passes, diffuse_indirect=indirect)


def with_world_direct(passes: RenderPasses, world) -> RenderPasses:
    """The passes with the world's light on each pixel (before albedo, (H, W, 3+), traced by
    another render) added to their lamps-only Diffuse Direct, the senders' light with it."""
    from dataclasses import replace

    world = np.asarray(world, np.float32)[..., :3]
    world = np.where(passes.mask[..., None] & np.isfinite(world), np.maximum(world, 0), 0)
    direct = (passes.diffuse_direct if passes.diffuse_direct is not None else 0) + world
    return replace(passes, diffuse_direct=direct.astype(np.float32), world_direct=world.astype(np.float32),
                   radiance=sender_radiance(direct, passes.diffuse_color, passes.emission)
                   if passes.diffuse_color is not None else passes.radiance)


def with_denoised_direct(passes: RenderPasses, denoised_light) -> RenderPasses:
    """The passes with Diffuse Direct replaced by a denoised Diffuse Direct x Diffuse Color
    (`denoised_light`, (H, W, 3+)) divided by the albedo; where the albedo is too dark to divide by,
    the raw pass stays (its light reaches no image there anyway)."""
    if passes.diffuse_direct is None or passes.diffuse_color is None:
        return passes
    light = np.asarray(denoised_light, np.float32)[..., :3]
    albedo = passes.diffuse_color
    usable = albedo > MIN_DENOISE_ALBEDO
    direct = np.where(usable, np.maximum(light, 0) / np.where(usable, albedo, 1), passes.diffuse_direct)
    direct = np.where(passes.mask[..., None], direct, 0).astype(np.float32)
    from dataclasses import replace

    return replace(passes, diffuse_direct=direct,
                   radiance=sender_radiance(direct, passes.diffuse_color, passes.emission))


def exr_layers(passes: RenderPasses, frame=None) -> tuple[dict, dict]:
    """The passes as an EXR carries them for a re-light ({layer: array}, {layer: channel letters}):
    what load_passes reads back, and `frame` (a FrameSource) as Combined, Diffuse Indirect and,
    when its albedo is not the passes', FRAME_ALBEDO."""
    layers = {"Position": passes.position, "Normal": passes.normal}
    letters = {"Position": "XYZ", "Normal": "XYZ"}
    for name, data in (("Diffuse Color", passes.diffuse_color), ("Diffuse Direct", passes.diffuse_direct),
                       ("Emission", passes.emission), ("Glossy Color", passes.glossy_color)):
        if data is not None:
            layers[name] = data
    if passes.depth is not None:
        layers["Depth"] = passes.depth[..., None]
        letters["Depth"] = "Z"
    if frame is not None:
        layers["Combined"] = frame.image
        if frame.diffuse_color is not passes.diffuse_color:
            layers[FRAME_ALBEDO] = frame.diffuse_color
        if frame.diffuse_indirect is not None:
            layers["Diffuse Indirect"] = frame.diffuse_indirect
        if frame.world_light is not None:
            layers[FRAME_WORLD_LIGHT] = frame.world_light
    return layers, letters
