"""Where a frame's surfaces land in another frame of the shot, and whether that frame sees them.

For static geometry and lights the diffuse light at a world point does not depend on the camera,
so two frames that both see a point should give it the same light. A pixel of frame A is looked
up in frame B at the pixel its surface point projects to (frame B's camera), and counts as seen
there when frame B's surface at that pixel is the same one: within SAME_SURFACE_FOOTPRINTS pixel
footprints of it and facing the same way (SAME_NORMAL_DEGREES). A surface hidden in frame B
(disocclusion), one that moved (its point is elsewhere in frame B) or one seen edge-on fails the
test and keeps frame A's own light. So does a pixel whose diffuse colour differs there by more than
SAME_COLOUR (a textured object that slid along its own face, another surface that happens to be
at the same place).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..base.parallel import over_row_bands

SAME_SURFACE_FOOTPRINTS = 2.0
SAME_NORMAL_DEGREES = 18.0
SAME_COLOUR = 0.1       # of the larger colour, per channel


@dataclass(frozen=True)
class SurfaceView:
    """What the shot reads of one lit frame: its camera, its surfaces (world-space position and
    unit normal, (H, W, 3) float32, `mask` where geometry is), SSDO's light before albedo (direct,
    indirect) and the engine's own light on each pixel (`engine_light`, (H, W) float32: what the
    render put there itself, so a lamp that moved or changed is seen), and `lights_key`, a digest
    of the world light SSDO was given."""

    camera: object
    position: np.ndarray
    normal: np.ndarray
    mask: np.ndarray
    direct: np.ndarray
    indirect: np.ndarray
    engine_light: np.ndarray
    lights_key: str
    colour: np.ndarray | None = None     # the diffuse colour, (H, W, 3), where the passes have it
    moving: np.ndarray | None = None     # (H, W) bool: what moves on its own there (motion.py)

    @classmethod
    def of(cls, lit, environment=None, moving=None, lights_key=None) -> "SurfaceView":
        """The view of a frame_path.LitFrame lit with `environment` (None: the world in its passes),
        `moving` where it shows something that moves on its own (motion.moving_mask); lights_key
        what the world is as its caller states it (the add-on: the world's settings, the same on
        every machine), else a digest of the environment's data."""
        passes = lit.passes
        engine = passes.radiance if passes.radiance is not None else passes.diffuse_direct
        engine_light = (np.zeros(passes.mask.shape, np.float32) if engine is None
                        else np.asarray(engine, np.float32).mean(axis=-1))
        return cls(camera=lit.camera, position=passes.position, normal=passes.normal, mask=passes.mask,
                   direct=lit.lighting.direct, indirect=lit.lighting.indirect, engine_light=engine_light,
                   lights_key=world_digest(environment) if lights_key is None else lights_key,
                   colour=passes.diffuse_color, moving=moving)


def world_digest(environment) -> str:
    """A digest of the world light's data (its colour or its map), "" for none."""
    if environment is None:
        return ""
    data = getattr(environment, "image", None)
    if data is None:
        data = getattr(environment, "color", None)
    return hashlib.sha1(np.ascontiguousarray(data, np.float32).tobytes()).hexdigest() if data is not None else ""


@dataclass(frozen=True)
class Landing:
    """Where frame A's pixels land in frame B: (H, W) row and column indices into frame B and
    `seen`, where frame B sees the same surface there."""

    rows: np.ndarray
    cols: np.ndarray
    seen: np.ndarray


def _projection(camera):
    """(pixel rows, origin, pixels across per unit at w = 1): a camera's projection for
    camera-relative points. Along the camera's own x axis w does not change (perspective or
    orthographic), so a scene unit across the view spans |pixel row 0 . axis| / w pixels."""
    pixel_rows, _ = camera.relative_transforms()
    axis = np.asarray(camera.world_to_camera, np.float64)[0, :3]
    axis = axis / max(float(np.linalg.norm(axis)), 1e-300)
    return pixel_rows, camera.origin_world, abs(float(pixel_rows[0, :3] @ axis))


def landing(view_a: SurfaceView, view_b: SurfaceView) -> Landing:
    """Where frame A's surfaces land in frame B, and where B sees the same surface there; in blocks
    of rows on threads, so no frame-sized float64 temporaries are made."""
    height, width = view_a.mask.shape
    rows_out = np.zeros((height, width), np.int32)
    cols_out = np.zeros((height, width), np.int32)
    seen_out = np.zeros((height, width), bool)
    camera = view_b.camera
    rows_b, origin_b, across_b = _projection(camera)
    rows_a, origin_a, across_a = _projection(view_a.camera)
    cos_same = np.float32(math.cos(math.radians(SAME_NORMAL_DEGREES)))

    def land(band):
        mask = view_a.mask[band]
        if not mask.any():
            return
        position = view_a.position[band][mask].astype(np.float64)
        q = (position - origin_b) @ rows_b[:, :3].T + rows_b[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            col, row = q[:, 0] / q[:, 2], q[:, 1] / q[:, 2]
        inside = (q[:, 2] > 0) & (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
        col = np.where(inside, col, 0).astype(np.int32)
        row = np.where(inside, row, 0).astype(np.int32)
        seen = inside & view_b.mask[row, col]
        if view_a.moving is not None:
            seen &= ~view_a.moving[band][mask]
        if view_b.moving is not None:
            seen &= ~view_b.moving[row, col]
        # the same surface: within SAME_SURFACE_FOOTPRINTS of the coarser of the two frames' pixels
        w_a = (position - origin_a) @ rows_a[2, :3] + rows_a[2, 3]
        footprint = np.maximum(np.abs(w_a) / max(across_a, 1e-300), np.abs(q[:, 2]) / max(across_b, 1e-300))
        gap = np.linalg.norm(view_b.position[row, col].astype(np.float64) - position, axis=-1)
        seen &= gap <= SAME_SURFACE_FOOTPRINTS * footprint
        # facing the same way
        mine, theirs = view_a.normal[band][mask], view_b.normal[row, col]
        dot = np.einsum("nc,nc->n", mine, theirs)
        lengths = np.sqrt(np.einsum("nc,nc->n", mine, mine) * np.einsum("nc,nc->n", theirs, theirs))
        seen &= dot >= cos_same * lengths
        if view_a.colour is not None and view_b.colour is not None:
            mine, theirs = view_a.colour[band][mask], view_b.colour[row, col]
            seen &= (np.abs(theirs - mine) <= SAME_COLOUR * np.maximum(np.maximum(theirs, mine), 1e-6)).all(axis=-1)
        rows_out[band][mask], cols_out[band][mask], seen_out[band][mask] = row, col, seen

    over_row_bands(height, land)
    return Landing(rows=rows_out, cols=cols_out, seen=seen_out)
