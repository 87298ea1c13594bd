"""OpenImageDenoise on the pass render's direct light, in the compositor of that same render.

A traced sky's shadows carry the pass render's few-sample noise into every image SSDO makes (the
benchmark's outdoor scene: 0.077 relative RMSE at 16 samples against 0.059 denoised). Cycles
denoises only Combined, so for the pass render the compositor's Denoise node (OpenImageDenoise)
gets the diffuse light Diffuse Direct x Diffuse Color with Diffuse Color as its albedo and the
Normal pass, and a File Output node writes the result beside the passes. The core divides the
albedo back out (ssdo_addon.files.passes.with_denoised_direct).
"""

from __future__ import annotations

import glob
import os

from .. import compat
from ..handlers import frame_capture

PREFIX = "ssdo_denoised_"
SLOT = "Denoised"


def install(guard, scene, view_layer, folder: str) -> None:
    """Add the denoising nodes for this render; `guard` removes them afterwards. The user's own
    compositor nodes are muted meanwhile: this render must neither run their compositing nor
    write a file of theirs."""
    clear(folder)
    tree, new = frame_capture.temporary_nodes(guard, scene)
    frame_capture.mute_users_nodes(guard, tree)
    layers = new("CompositorNodeRLayers", "SSDO Denoise Layers", (-900, 900))
    layers.scene = scene             # a new node reads the context's scene: this render's may be another
    layers.layer = view_layer.name
    socket = {kind: compat.pass_socket(layers, pass_kind) for kind, pass_kind in
              (("direct", "diffuse_direct"), ("color", "diffuse_color"), ("normal", "normal"))}
    # The pass render's albedo and normal are sampled at pixel centres: noise-free, nothing to prefilter.
    denoised = frame_capture.denoised_light(tree, new, "SSDO Denoise", (-600, 900), socket["direct"],
                                            socket["color"], socket["normal"], prefilter="NONE")
    output = frame_capture.exr_file_output(guard, new, "SSDO Denoise Output", folder, PREFIX)
    frame_capture.add_slot(output, denoised, SLOT)


def clear(folder: str) -> None:
    """Remove what an earlier, failed render may have left, so `written` finds this render's file."""
    for path in glob.glob(os.path.join(folder, PREFIX + "*.exr")):
        os.unlink(path)


def written(folder: str) -> str | None:
    """The EXR the File Output node wrote for this render (it appends the frame number)."""
    found = sorted(glob.glob(os.path.join(folder, PREFIX + "*.exr")))
    return found[-1] if found else None
