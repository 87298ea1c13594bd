"""The world light L_in: a uniform colour, or an equirectangular map in Blender's orientation.

A map is pre-filtered to the solid angle of one sample (2 pi / N) and stored as a small
octahedral map, so that a lookup in the kernel is a few adds and one gather (no trigonometry)
and few samples do not alias a detailed sky.

Blender's world orientation (Cycles `direction_to_equirectangular`): for a unit direction d,
u = 0.5 - atan2(d.y, d.x) / (2 pi) and v = 1 - acos(d.z) / pi, with v = 1 at the zenith. An EXR
stores row 0 at the top, so image row = (1 - v) * height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SSDOInputError

# An equirectangular map spans 360 x 180 degrees: 2:1, give or take a few pixels' rounding.
MIN_EQUIRECT_ASPECT, MAX_EQUIRECT_ASPECT = 1.9, 2.1


class UniformEnvironment:
    """The same radiance from every direction: the kernel never looks anything up."""

    def __init__(self, color):
        color = np.asarray(color, dtype=np.float64).reshape(-1)
        if color.size == 1:
            color = np.repeat(color, 3)
        if color.size != 3 or not np.all(np.isfinite(color)) or np.any(color < 0):
            raise SSDOInputError(f"world colour must be three finite non-negative numbers, got {color.tolist()}")
        self.color = color.astype(np.float32)

    @property
    def is_black(self) -> bool:
        return not np.any(self.color > 0)

    def prepared(self, samples: int) -> "UniformEnvironment":
        return self


class EquirectEnvironment:
    """An equirectangular radiance map (H, W, 3), row 0 at the top, in Blender's orientation."""

    def __init__(self, image):
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] < 3 or image.shape[0] < 1 or image.shape[1] < 1:
            raise SSDOInputError(f"world map must be an (H, W, 3) image, got shape {image.shape}")
        image = np.nan_to_num(image[..., :3].astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        self.image = np.maximum(image, 0.0)
        self.source = None   # (absolute path, sha256) of the file it was read from (from_file)

    @classmethod
    def from_file(cls, path, log=None) -> "EquirectEnvironment":
        """The map in an image file, checked before any work: one RGB image (a plain one, or one
        layer of a multilayer EXR) about twice as wide as tall, every pixel readable. Integer
        images are sRGB-decoded (exr_io.read_world_map). Anything else is an SSDOInputError."""
        from ..files import exr_io

        path = Path(path)
        try:
            exr = exr_io.open_exr(path)
        except SSDOInputError as error:
            if "as an image" not in str(error):
                raise
            raise SSDOInputError(f"world map {path} is not an image OpenImageIO can read; give an "
                                 "equirectangular .exr or .hdr (or an 8-bit .png/.jpg)") from None
        try:
            width, height, channels = exr.width, exr.height, dict(exr.channels)
        finally:
            exr.close()
        stems = {}
        for name in channels:
            stem, _, letter = name.rpartition(".")
            stems.setdefault(stem, set()).add(letter)
        rgb = [stem for stem, letters in stems.items() if {"R", "G", "B"} <= letters]
        if len(rgb) != 1:
            found = ", ".join(sorted(channels)[:8]) + (", ..." if len(channels) > 8 else "")
            raise SSDOInputError(f"world map {path} {'has no R, G, B channels' if not rgb else 'holds several RGB layers'}"
                                 f" (found {found}); a world map is one RGB image")
        names = [f"{rgb[0]}.{c}" if rgb[0] else c for c in "RGB"]
        if {channels[n][0] for n in names} != {0}:
            raise SSDOInputError(f"world map {path}: its RGB layer is not in the file's first part; "
                                 "save the map as a plain RGB image")
        aspect = width / height
        if not MIN_EQUIRECT_ASPECT <= aspect <= MAX_EQUIRECT_ASPECT:
            raise SSDOInputError(f"world map {path} is {width}x{height} pixels; an equirectangular map is "
                                 "twice as wide as it is tall (e.g. 2048x1024)")
        with exr_io.quiet_library():
            try:
                data = exr_io.read_world_map(path, log)
            except SSDOInputError as error:
                if "cannot read" not in str(error):
                    raise
                raise SSDOInputError(f"world map {path} is damaged or truncated: its pixels cannot be "
                                     "read") from None
        environment = cls(data[..., [channels[n][1] for n in names]])
        from ..files.paths import file_digest

        environment.source = (path.resolve(), file_digest(path))
        return environment

    @property
    def is_black(self) -> bool:
        return not np.any(self.image > 0)

    def uniform_color(self):
        """The map's colour if every texel has it (then a map is a uniform world), else None."""
        first = self.image[0, 0]
        return first if np.all(self.image == first) else None

    def prepared(self, samples: int):
        color = self.uniform_color()
        if color is not None:
            return UniformEnvironment(color)
        return OctahedralMap.from_equirect(self.image, samples)


def direction_to_equirect_uv(x, y, z):
    """Blender's mapping from a world direction to (u, v) in [0, 1]^2, v = 1 at the zenith."""
    length = np.sqrt(x * x + y * y + z * z)
    u = 0.5 - np.arctan2(y, x) / (2.0 * np.pi)
    v = 1.0 - np.arccos(np.clip(z / np.maximum(length, 1e-30), -1.0, 1.0)) / np.pi
    return np.mod(u, 1.0), v


def equirect_uv_to_direction(u, v):
    phi = np.pi - 2.0 * np.pi * u
    theta = np.pi - np.pi * v
    return np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)


@dataclass(frozen=True)
class OctahedralMap:
    """A full-sphere octahedral radiance map, (3, R*R) float32 planes, nearest-texel lookup."""

    resolution: int
    planes: np.ndarray

    is_black = False

    @classmethod
    def from_equirect(cls, image: np.ndarray, samples: int) -> "OctahedralMap":
        # One texel per quarter of a sample's solid angle (4 pi / R^2 = (2 pi / N) / 4).
        resolution = int(min(64, max(8, math.ceil(math.sqrt(8.0 * samples)))))
        work = _downsample_equirect(image, 2 * resolution, resolution)
        # Filter: a smooth cone whose solid angle equals one sample's, 2 pi (1 - cos a) = 2 pi / N.
        cos_cone = 1.0 - 1.0 / samples
        wh, ww = work.shape[:2]
        v = 1.0 - (np.arange(wh) + 0.5) / wh
        u = (np.arange(ww) + 0.5) / ww
        sx, sy, sz = equirect_uv_to_direction(u[None, :], v[:, None])
        texel_solid_angle = np.broadcast_to(np.sin(np.pi * (1.0 - v))[:, None], (wh, ww)).ravel()
        source_dirs = np.stack([np.broadcast_to(c, (wh, ww)).ravel() for c in (sx, sy, sz)])
        source = work.reshape(-1, 3).astype(np.float64)
        target_dirs = np.stack(octahedral_texel_directions(resolution))
        cosines = target_dirs.T @ source_dirs                       # (R*R, texels)
        weights = np.maximum(cosines - cos_cone, 0.0) * texel_solid_angle[None, :]
        # The nearest texel always counts, so a very narrow cone still gives a value.
        weights[np.arange(weights.shape[0]), np.argmax(cosines, axis=1)] += 1e-12
        filtered = (weights @ source) / weights.sum(axis=1, keepdims=True)
        return cls(resolution=resolution, planes=np.ascontiguousarray(filtered.T, dtype=np.float32))

    def prepared(self, samples: int) -> "OctahedralMap":
        return self

    def texel_index(self, x, y, z):
        """Nearest texel for world directions (any length > 0); arrays in, int array out."""
        scale = np.abs(x) + np.abs(y) + np.abs(z)
        scale = np.maximum(scale, 1e-30, out=scale)
        px = x / scale
        py = y / scale
        lower = z < 0
        fold_x = (1.0 - np.abs(py)) * np.where(px >= 0, 1.0, -1.0)
        fold_y = (1.0 - np.abs(px)) * np.where(py >= 0, 1.0, -1.0)
        px = np.where(lower, fold_x, px)
        py = np.where(lower, fold_y, py)
        res = self.resolution
        col = np.clip(((px * 0.5 + 0.5) * res).astype(np.intp), 0, res - 1)
        row = np.clip(((py * 0.5 + 0.5) * res).astype(np.intp), 0, res - 1)
        return row * res + col

    def lookup(self, x, y, z) -> np.ndarray:
        """(3, n) radiance for n world directions."""
        return self.planes.take(self.texel_index(x, y, z), axis=1)


def octahedral_texel_directions(resolution: int):
    """Unit directions of the texel centres of an octahedral map."""
    centres = (np.arange(resolution) + 0.5) / resolution * 2.0 - 1.0
    py, px = np.meshgrid(centres, centres, indexing="ij")
    px, py = px.ravel(), py.ravel()
    pz = 1.0 - np.abs(px) - np.abs(py)
    lower = pz < 0
    ux = np.where(lower, (1.0 - np.abs(py)) * np.sign(px), px)
    uy = np.where(lower, (1.0 - np.abs(px)) * np.sign(py), py)
    length = np.sqrt(ux * ux + uy * uy + pz * pz)
    return ux / length, uy / length, pz / length


def _downsample_equirect(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Area-weighted box downsample (rows weighted by sin(theta)); never upsamples."""
    h, w = image.shape[:2]
    width, height = min(width, w), min(height, h)
    row_weight = np.sin(np.pi * (np.arange(h) + 0.5) / h).astype(np.float64)
    weighted = image.astype(np.float64) * row_weight[:, None, None]
    row_starts = (np.arange(height) * h) // height
    col_starts = (np.arange(width) * w) // width
    summed = np.add.reduceat(np.add.reduceat(weighted, row_starts, axis=0), col_starts, axis=1)
    weight = np.add.reduceat(row_weight, row_starts)[:, None] * np.diff(np.append(col_starts, w))[None, :]
    return (summed / np.maximum(weight, 1e-30)[:, :, None]).astype(np.float32)
