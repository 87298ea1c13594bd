"""Turning user passes into the kernel's buffers: validated, camera-relative, padded, planar.

The kernel reads these buffers at projected sample pixels. They are padded by one pixel of
"nothing" (depth +inf) on every side, so a sample that projects outside the image is clamped
onto the border and reads an open sky, with no bounds test per sample. Layout is planar
(3, pixels) so that each gather reads one contiguous plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.parallel import run_threaded
from ..errors import SSDOInputError
from ..scene.camera import Camera

# Positions this far from the camera (scene units) cannot be squared in float32; treat as background.
MAX_CAMERA_DISTANCE = 1e15
PRECISION_MARGIN = 4.0
# Rows converted per block, so a 4K frame never needs a float64 copy of the whole image.
_ROW_BLOCK = 64


@dataclass
class GBuffer:
    width: int
    height: int
    valid: np.ndarray          # (H, W) bool: geometry pixels the kernel lights
    position_pad: np.ndarray   # (3, (H+2)*(W+2)) float32, camera-relative
    normal_pad: np.ndarray     # (3, (H+2)*(W+2)) float32, unit on geometry, exactly 0 elsewhere
                               # (the upsampler's weights rely on it)
    radiance_pad: np.ndarray | None  # (3, (H+2)*(W+2)) float32, or None when there is none
    depth_pad: np.ndarray      # ((H+2)*(W+2),) float32 view depth, +inf off geometry
    position_precision: float = 0.0   # rounding of the input positions, scene units (see input_precision)
    camera_scale: float = 1.0   # camera units per scene unit (Camera.scale): depth_pad is in camera units

    @property
    def plane_floor(self) -> float:
        """The smallest height above a tangent plane that can mean anything for these positions:
        x = s - p and its dot product with n add the rounding of two points, three components each."""
        return PRECISION_MARGIN * self.position_precision

    def unpadded(self, planes: np.ndarray) -> np.ndarray:
        """View of a padded planar buffer as (C, H, W)."""
        return _unpadded(planes, self.height, self.width)

    @property
    def depth(self) -> np.ndarray:
        return self.depth_pad.reshape(self.height + 2, self.width + 2)[1:-1, 1:-1]

    def scene_depth(self) -> np.ndarray:
        """(H, W) view depth in scene units, the length positions are in (a new array unless 1:1)."""
        return self.depth if self.camera_scale == 1.0 else self.depth / np.float32(self.camera_scale)


def _unpadded(planes: np.ndarray, height: int, width: int) -> np.ndarray:
    return planes.reshape(planes.shape[0], height + 2, width + 2)[:, 1:-1, 1:-1]


def _as_image(name: str, array, channels: int | None, shape=None) -> np.ndarray:
    if array is None:
        raise SSDOInputError(f"the {name} pass is missing")
    array = np.asarray(array)
    if array.dtype.kind not in "fiub":
        raise SSDOInputError(f"the {name} pass must hold numbers, got dtype {array.dtype}")
    if channels is not None:
        if array.ndim != 3 or array.shape[2] < channels:
            raise SSDOInputError(
                f"the {name} pass must be shaped (height, width, {channels}), got {array.shape}")
        array = array[..., :channels]
    elif array.ndim != 2:
        raise SSDOInputError(f"the {name} pass must be shaped (height, width), got {array.shape}")
    if array.shape[0] < 1 or array.shape[1] < 1:
        raise SSDOInputError(f"the {name} pass is empty ({array.shape})")
    if shape is not None and array.shape[:2] != shape:
        raise SSDOInputError(
            f"the {name} pass is {array.shape[1]}x{array.shape[0]} but the position pass is "
            f"{shape[1]}x{shape[0]}")
    return array


def check_passes(position, normal, camera: Camera, radiance=None, mask=None):
    """The passes as arrays of the shapes the kernel reads ((H, W, 3) x 3 and (H, W)), checked
    against each other and the camera; SSDOInputError naming the pass otherwise. Copies nothing."""
    position = _as_image("position", position, 3)
    shape = position.shape[:2]
    normal = _as_image("normal", normal, 3, shape)
    if radiance is not None:
        radiance = _as_image("radiance", radiance, 3, shape)
    if mask is not None:
        mask = _as_image("mask", mask, None, shape)
    height, width = shape
    if (camera.width, camera.height) != (width, height):
        raise SSDOInputError(
            f"the camera is for {camera.width}x{camera.height} pixels but the passes are {width}x{height}")
    return position, normal, radiance, mask


def prepare_gbuffer(position, normal, camera: Camera, radiance=None, mask=None,
                    workers: int = 1) -> GBuffer:
    """Validate the passes against each other and the camera and build the kernel's buffers.

    position, normal: (H, W, 3) world space, any float dtype (float16 is fine).
    radiance: (H, W, 3) light leaving each pixel towards others (the sender radiance L_pixel).
    mask: (H, W) true on geometry; pixels with NaN/inf/zero normals or positions are dropped too.
    """
    position, normal, radiance, mask = check_passes(position, normal, camera, radiance, mask)
    height, width = shape = position.shape[:2]

    padded = (height + 2) * (width + 2)
    # plain arrays: the row blocks fill every pixel inside the padding on threads (parallel.run_threaded),
    # so only the padding ring is set here (memory.py: the pages are first written on the threads)
    position_pad = _ringed((3, padded), height, width, 0.0)
    normal_pad = _ringed((3, padded), height, width, 0.0)
    radiance_pad = _ringed((3, padded), height, width, 0.0) if radiance is not None else None
    depth_pad = _ringed((1, padded), height, width, np.inf)[0]
    valid = np.empty(shape, bool)

    origin = camera.origin_world
    _, depth_row = camera.relative_transforms()
    position_img, normal_img = _unpadded(position_pad, height, width), _unpadded(normal_pad, height, width)
    depth_img = _unpadded(depth_pad[None], height, width)[0]
    radiance_img = _unpadded(radiance_pad, height, width) if radiance_pad is not None else None
    depth_xyz, depth_offset = depth_row[:3].astype(np.float32), np.float32(depth_row[3])

    # per row block: the largest |world coordinate| of its geometry pixels (see input_precision)
    block_largest = np.zeros(-(-height // _ROW_BLOCK))

    def convert(top):
        rows = slice(top, min(height, top + _ROW_BLOCK))
        with np.errstate(invalid="ignore", over="ignore"):
            # float64 only for the subtraction that removes the camera's distance from the origin
            # planar (3, rows, W) copies: the tests below then run on contiguous planes, not across
            # the 3 interleaved channels (numpy's slowest reduction)
            p_rel = np.ascontiguousarray(
                np.moveaxis((position[rows].astype(np.float64) - origin).astype(np.float32), -1, 0))
            n = np.ascontiguousarray(np.moveaxis(normal[rows], -1, 0), dtype=np.float32)
            n_len = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            depth = p_rel[0] * depth_xyz[0] + p_rel[1] * depth_xyz[1] + p_rel[2] * depth_xyz[2] + depth_offset
            largest = np.maximum(np.maximum(np.abs(p_rel[0]), np.abs(p_rel[1])), np.abs(p_rel[2]))
            ok = (np.isfinite(p_rel[0]) & np.isfinite(p_rel[1]) & np.isfinite(p_rel[2]) & np.isfinite(n_len)
                  & (n_len > 1e-6) & (largest < MAX_CAMERA_DISTANCE) & (depth > 0))
            if mask is not None:
                ok &= np.asarray(mask[rows], dtype=bool)
            valid[rows] = ok
            if ok.any():
                world = np.moveaxis(position[rows], -1, 0)
                world_largest = np.maximum(np.maximum(np.abs(world[0]), np.abs(world[1])), np.abs(world[2]))
                block_largest[top // _ROW_BLOCK] = float(world_largest[ok].max())
            position_img[:, rows] = np.where(ok, p_rel, 0)
            normal_img[:, rows] = np.where(ok, n / np.where(ok, n_len, 1), 0)
            depth_img[rows] = np.where(ok, depth, np.inf)
            if radiance_img is not None:
                r = np.ascontiguousarray(np.moveaxis(radiance[rows], -1, 0), dtype=np.float32)
                radiance_img[:, rows] = np.where(ok & np.isfinite(r), np.maximum(r, 0), 0)

    run_threaded(range(0, height, _ROW_BLOCK), convert, workers)
    return GBuffer(width=width, height=height, valid=valid, position_pad=position_pad,
                   normal_pad=normal_pad, radiance_pad=radiance_pad, depth_pad=depth_pad,
                   position_precision=_precision(position.dtype, float(block_largest.max())),
                   camera_scale=camera.scale)


def _ringed(shape, height: int, width: int, fill) -> np.ndarray:
    """A padded planar buffer whose padding ring holds `fill`, the pixels inside it not yet set."""
    planes = np.empty(shape, np.float32)
    framed = planes.reshape(shape[0], height + 2, width + 2)
    framed[:, 0] = framed[:, -1] = fill
    framed[:, :, 0] = framed[:, :, -1] = fill
    return planes


def input_precision(position, valid) -> float:
    """Half the spacing of representable positions at the scene's largest world coordinate: how
    far apart two points of one flat surface may be stored from where they are. Float32 positions
    25 km from the origin are stored to about 1 mm, half floats to 1/2048 of the coordinate: no
    geometric test on the passes can be finer. (Known from the array's dtype: a half-float EXR
    read as float32 is not seen as such.)"""
    largest = 0.0
    for top in range(0, position.shape[0], _ROW_BLOCK):
        rows = slice(top, top + _ROW_BLOCK)
        block = np.abs(position[rows][valid[rows]])
        if block.size:
            largest = max(largest, float(block.max()))
    return _precision(position.dtype, largest)


def _precision(dtype, largest: float) -> float:
    """input_precision from the largest |world coordinate| of the geometry pixels."""
    if np.dtype(dtype).kind != "f":
        return 0.5
    return 0.5 * float(np.finfo(dtype).eps) * largest
