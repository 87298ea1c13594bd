"""The multilayer EXR of a lit frame, written the one way every entry point writes it: the SSDO
layers and the finished frame, the camera, what Diffuse Direct holds, what the frame was lit
with (provenance.header) and what its finished frame shows, and with the passes the whole input
too, so that `python -m ssdo_addon passes` lights it again to the same layers."""

from __future__ import annotations

from . import exr_io
from .passes import FRAME_BACKGROUND_ATTRIBUTE, FRAME_FILM_ATTRIBUTE, FRAME_WORLD_ATTRIBUTE, context_layers, exr_layers


def frame_header(view=None, lit_with=None, frame=None) -> dict:
    """The header's statements: the view transform (display.ViewSettings), what it was lit with
    (provenance.header(...), a context view's share with it), and what the finished frame's
    source (passes.FrameSource) shows: its world, film and background."""
    attributes = dict(view.attributes()) if view is not None else {}
    attributes.update(lit_with or {})
    if frame is not None:
        attributes[FRAME_WORLD_ATTRIBUTE] = int(frame.world_in_image)
        attributes[FRAME_FILM_ATTRIBUTE] = int(frame.film_transparent)
        attributes[FRAME_BACKGROUND_ATTRIBUTE] = int(frame.shows_world)
    return attributes


def write_frame_exr(path, passes, lighting, contents, camera, *, frame=None, view=None, lit_with=None,
                    with_passes: bool = True, context=None, codec: str = exr_io.DEFAULT_EXR_CODEC,
                    layer=None) -> None:
    """SSDO layers of `lighting` (recipe.Lighting) for `passes` seen by `camera`; with_passes the
    passes too, `frame` (the FrameSource it was finished from) as Combined and Diffuse Indirect,
    and `context` (the context.ContextView it was lit with) as a part of its own. layer: the
    view layer the channels are named under (default the passes'; "" none)."""
    layers, letters = exr_layers(passes, frame) if with_passes else ({}, {})
    layers.update(lighting.layers())
    exr_io.write_layers(path, layers, camera=camera, layer_prefix=passes.layer if layer is None else layer,
                        letters=letters, direct_has_world=contents.direct_has_world,
                        attributes=frame_header(view, lit_with, frame),
                        context=context_layers(context) if with_passes and context is not None else None,
                        codec=codec)
