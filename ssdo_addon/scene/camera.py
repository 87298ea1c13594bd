"""The render camera: how world points land on pixels, in camera-relative coordinates.

Matrices are column-vector 4x4 (p_clip = M @ [x, y, z, 1]), as Blender's mathutils uses.
`world_to_ndc` is Blender's `camera.calc_matrix_camera(...) @ camera.matrix_world.inverted()`:
after the divide by w, x and y run over [-1, 1] across the image with y up. OpenEXR's
`worldToCamera`/`worldToNDC` header attributes hold the same matrices as Imath row-vector
matrices, i.e. transposed.

The kernel never works in world space: a scene 25 km from the origin loses all precision in
float32. Positions are made relative to the camera origin (in float64, once) and the projection
is re-expressed for those relative positions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SSDOInputError

# A w row whose xyz part is this small (relative to the matrix) means an orthographic camera.
_ORTHO_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Camera:
    width: int
    height: int
    world_to_camera: np.ndarray
    world_to_ndc: np.ndarray

    def __post_init__(self):
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise SSDOInputError(f"camera {name} must be a positive integer, got {value!r}")
        for name in ("world_to_camera", "world_to_ndc"):
            matrix = np.asarray(getattr(self, name), dtype=np.float64)
            if matrix.shape != (4, 4):
                raise SSDOInputError(f"camera {name} must be a 4x4 matrix, got shape {matrix.shape}")
            if not np.all(np.isfinite(matrix)):
                raise SSDOInputError(f"camera {name} has NaN or infinite entries")
            object.__setattr__(self, name, matrix)
        if abs(np.linalg.det(self.world_to_camera)) < 1e-300:
            raise SSDOInputError("camera world_to_camera is not invertible")
        if not np.any(self.world_to_ndc[:2, :3]) or not np.any(self.world_to_ndc[3]):
            raise SSDOInputError("camera world_to_ndc is degenerate (it maps everything to one point)")

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: dict, source: str = "camera") -> "Camera":
        """Build from `{"width", "height", "world_to_camera", "world_to_ndc"}` (column-vector)."""
        if not isinstance(data, dict):
            raise SSDOInputError(f"{source}: expected a JSON object")
        kind = str(data.get("type", "PERSP")).upper()
        if kind == "PANO":
            raise SSDOInputError(
                f"{source}: panoramic cameras are not supported by screen-space methods; "
                "use a perspective or orthographic camera")
        missing = [key for key in ("width", "height", "world_to_camera", "world_to_ndc") if key not in data]
        if missing:
            raise SSDOInputError(f"{source}: missing {', '.join(missing)}")
        try:
            return cls(width=int(data["width"]), height=int(data["height"]),
                       world_to_camera=np.array(data["world_to_camera"], dtype=np.float64),
                       world_to_ndc=np.array(data["world_to_ndc"], dtype=np.float64))
        except (TypeError, ValueError) as error:  # SSDOInputError is a ValueError too
            raise SSDOInputError(f"{source}: {error}") from None

    @classmethod
    def from_json(cls, path) -> "Camera":
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as error:
            raise SSDOInputError(f"cannot read camera file {path}: {error.strerror or error}") from None
        except json.JSONDecodeError as error:
            raise SSDOInputError(f"camera file {path} is not valid JSON: {error}") from None
        return cls.from_dict(data, source=f"camera file {path}")

    @classmethod
    def from_exr_attributes(cls, world_to_camera_rowvec, world_to_ndc_rowvec, width, height) -> "Camera":
        """From OpenEXR's Imath row-vector matrices (16 numbers each, row-major)."""
        w2c = np.asarray(world_to_camera_rowvec, dtype=np.float64).reshape(4, 4).T
        w2n = np.asarray(world_to_ndc_rowvec, dtype=np.float64).reshape(4, 4).T
        return cls(width=int(width), height=int(height), world_to_camera=w2c, world_to_ndc=w2n)

    def to_dict(self) -> dict:
        return {"width": int(self.width), "height": int(self.height),
                "world_to_camera": self.world_to_camera.tolist(),
                "world_to_ndc": self.world_to_ndc.tolist()}

    def as_stored(self) -> "Camera":
        """This camera as an EXR header holds it (float32 matrices), so that passes re-lit from
        their file's header give the same bits as the run that wrote them."""
        return Camera(width=self.width, height=self.height,
                      world_to_camera=self.world_to_camera.astype(np.float32).astype(np.float64),
                      world_to_ndc=self.world_to_ndc.astype(np.float32).astype(np.float64))

    def window(self, left: int, top: int, width: int, height: int) -> "Camera":
        """The camera of a window of this frame, as Blender renders a border cropped to itself:
        the window's pixel (col, row) is this camera's (left + col, top + row), rows from the top.

        In NDC the window spans x in [-1 + 2 left / W, -1 + 2 (left + width) / W] (y likewise,
        pointing up): x' = (x - centre) W / width, which on the clip rows is
        row_x' = (row_x - centre row_w) W / width."""
        if not (0 <= left < left + width <= self.width and 0 <= top < top + height <= self.height):
            raise SSDOInputError(f"the window {width}x{height} at ({left}, {top}) is not inside the "
                                 f"{self.width}x{self.height} frame")
        ndc = self.world_to_ndc.copy()
        centre_x = -1.0 + (2.0 * left + width) / self.width
        centre_y = 1.0 - (2.0 * top + height) / self.height
        ndc[0] = (self.world_to_ndc[0] - centre_x * self.world_to_ndc[3]) * (self.width / width)
        ndc[1] = (self.world_to_ndc[1] - centre_y * self.world_to_ndc[3]) * (self.height / height)
        return Camera(width=width, height=height, world_to_camera=self.world_to_camera, world_to_ndc=ndc)

    def exr_attributes(self) -> dict:
        """The matrices as OpenEXR row-vector attributes (16 floats each)."""
        return {"worldToCamera": tuple(float(v) for v in self.world_to_camera.T.ravel()),
                "worldToNDC": tuple(float(v) for v in self.world_to_ndc.T.ravel())}

    # -- geometry -----------------------------------------------------------------------------

    @property
    def is_orthographic(self) -> bool:
        w_row = self.world_to_ndc[3]
        return float(np.abs(w_row[:3]).max()) <= _ORTHO_TOLERANCE * float(np.abs(self.world_to_ndc).max())

    @property
    def scale(self) -> float:
        """Camera units per scene unit: 1 unless the camera object itself is scaled (its matrix_world
        holds the scale, so view depths and w come out in its units, not the scene's)."""
        return float(np.cbrt(abs(np.linalg.det(self.world_to_camera[:3, :3]))))

    @property
    def origin_world(self) -> np.ndarray:
        """Camera position in world space (float64)."""
        origin = np.linalg.solve(self.world_to_camera, np.array([0.0, 0.0, 0.0, 1.0]))
        return origin[:3] / origin[3]

    def relative_transforms(self):
        """Matrices for camera-relative points p_rel = p_world - origin_world (float64).

        Returns (pixel_rows, depth_row):
        - pixel_rows (3x4): [col*w, row*w, w] = pixel_rows @ [p_rel, 1], where col/row are
          continuous pixel coordinates with pixel (0, 0) covering [0, 1)^2 at the top-left
          of the image, so floor() gives the pixel index. Row 0 is the top row, as in EXR.
        - depth_row (4,): view depth (distance along the view axis) = depth_row @ [p_rel, 1].
        """
        shift = np.eye(4)
        shift[:3, 3] = self.origin_world
        ndc_rel = self.world_to_ndc @ shift
        x_row, y_row, w_row = ndc_rel[0], ndc_rel[1], ndc_rel[3]
        half_w, half_h = 0.5 * self.width, 0.5 * self.height
        # col = (x/w * 0.5 + 0.5) * W ;  row = (0.5 - y/w * 0.5) * H   (EXR row 0 is the top)
        col_row = half_w * x_row + half_w * w_row
        row_row = -half_h * y_row + half_h * w_row
        pixel_rows = np.stack([col_row, row_row, w_row])
        depth_row = -(self.world_to_camera @ shift)[2]
        return pixel_rows, depth_row


def border_window(border, width: int, height: int) -> tuple[int, int, int, int] | None:
    """(left, top, width, height), rows from the top, of the image Blender renders for a border
    (min_x, max_x, min_y, max_y: fractions of the frame, y up) cropped to itself: each edge is the
    float32 fraction times the frame size, truncated, as Blender's RE_InitState makes its disprect.
    None for a border with no pixel inside."""
    edge = lambda fraction, size: int(np.float32(fraction) * np.float32(size))
    min_x, max_x, min_y, max_y = border
    left, right = edge(min_x, width), edge(max_x, width)
    bottom, top = edge(min_y, height), edge(max_y, height)
    if right <= left or top <= bottom:
        return None
    return left, height - top, right - left, top - bottom


def camera_rays(camera: Camera):
    """World-space origins and unit directions through each pixel centre, (H, W, 3) float64."""
    h, w = camera.height, camera.width
    cols = (np.arange(w) + 0.5) / w * 2.0 - 1.0
    rows = 1.0 - (np.arange(h) + 0.5) / h * 2.0
    ndc_x, ndc_y = np.meshgrid(cols, rows)
    inverse = np.linalg.inv(camera.world_to_ndc)

    def unproject(z_ndc):
        clip = np.stack([ndc_x, ndc_y, np.full_like(ndc_x, z_ndc), np.ones_like(ndc_x)], axis=-1)
        world = clip @ inverse.T
        return world[..., :3] / world[..., 3:4]

    near, far = unproject(-1.0), unproject(1.0)
    direction = far - near
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    return near, direction
