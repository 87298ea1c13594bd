"""Light from beyond the frame: a context view around it, marched where the frame ends.

The camera's centre lies on every slice plane (the plane holds the receiver and the ray back to
the eye), so in any view from the same centre a slice continues along one line. A context view
is the traced grid's own camera widened: the same centre, orientation and pixel size, with
`border` more cells on every side (`widened_camera`), rendered cheaply (few samples, the traced
grid's coarse pixels). The traced grid is pasted into its middle (`extended_grid`), so each
receiver's half-slices march the frame exactly as without context and then on over the
context's cells (bitmask.py), where the sunlit facade above the frame or the ground round the
corner shadows the sky and bounces its light. Receivers are the frame's cells alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SSDOInputError
from ..estimators.gbuffer import GBuffer
from .camera import Camera

# How far the context's NDC may differ from the widened traced camera's (relative to the
# matrix's largest entry): a render of that camera read back from Blender rounds in float32.
_ALIGN_TOLERANCE = 1e-4


@dataclass(frozen=True, eq=False)
class ContextView:
    """The passes of the context view (as compute_ssdo takes the frame's) and its camera."""

    position: np.ndarray
    normal: np.ndarray
    camera: Camera
    radiance: np.ndarray | None = None
    mask: np.ndarray | None = None
    albedo: np.ndarray | None = None


def widened_camera(camera: Camera, border_cols: int, border_rows: int) -> Camera:
    """`camera` with `border_cols`/`border_rows` more pixels of the same size on each side: column
    c becomes c + border_cols, so NDC x scales by W / (W + 2 border_cols) (y likewise)."""
    width, height = camera.width + 2 * border_cols, camera.height + 2 * border_rows
    ndc = camera.world_to_ndc.copy()
    ndc[0] *= camera.width / width
    ndc[1] *= camera.height / height
    return Camera(width=width, height=height, world_to_camera=camera.world_to_camera, world_to_ndc=ndc)


def border_of(context: Camera, traced: Camera) -> tuple[int, int]:
    """The border (cells per side) that makes `context` the traced grid's camera widened, or an
    SSDOInputError saying how it does not line up."""
    extra_cols, extra_rows = context.width - traced.width, context.height - traced.height
    if extra_cols < 0 or extra_rows < 0 or extra_cols % 2 or extra_rows % 2:
        raise SSDOInputError(
            f"the context view is {context.width}x{context.height}: it must be the traced grid "
            f"({traced.width}x{traced.height}) with the same border on each side")
    border = (extra_cols // 2, extra_rows // 2)
    expected = widened_camera(traced, *border)
    scale = float(np.abs(expected.world_to_ndc).max())

    def normalised(matrix):
        return matrix / np.linalg.norm(matrix[3]) if np.any(matrix[3, :3]) else matrix

    if not (np.allclose(normalised(context.world_to_ndc), normalised(expected.world_to_ndc),
                        atol=_ALIGN_TOLERANCE * scale)
            and np.allclose(context.world_to_camera, traced.world_to_camera, atol=1e-6, rtol=1e-6)):
        raise SSDOInputError("the context view's camera is not the frame's camera widened (the same centre, "
                             "orientation and pixel size as the traced grid, with a border of whole pixels)")
    return border


def extended_grid(traced: GBuffer, context: GBuffer, border: tuple[int, int]) -> GBuffer:
    """The context's G-buffer with the traced grid in its middle (the traced grid's own cells,
    made from the full-resolution passes, replace the context's coarse render there)."""
    bx, by = border
    region = (slice(None), slice(by, by + traced.height), slice(bx, bx + traced.width))
    for name in ("position_pad", "normal_pad", "radiance_pad"):
        if getattr(context, name) is not None and getattr(traced, name) is not None:
            context.unpadded(getattr(context, name))[region] = traced.unpadded(getattr(traced, name))
    context.unpadded(context.depth_pad[None])[region] = traced.unpadded(traced.depth_pad[None])
    context.valid[region[1:]] = traced.valid
    context.position_precision = max(context.position_precision, traced.position_precision)
    return context


def frame_region(border: tuple[int, int], traced: GBuffer, extended: GBuffer) -> np.ndarray:
    """(H', W') bool: the traced grid's cells inside the extended grid."""
    bx, by = border
    inside = np.zeros((extended.height, extended.width), bool)
    inside[by:by + traced.height, bx:bx + traced.width] = True
    return inside
