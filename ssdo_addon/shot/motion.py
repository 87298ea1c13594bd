"""Which pixels show something that moves on its own: an object animated, a character deformed.

A shot reuses light only for what did not change, and what moved is stated by the render, not
guessed from the light: Blender's Vector pass gives each pixel's motion on screen towards the
previous and the next frame, the camera's and the surface's own together. The camera's part is
known (its cameras at those frames), so a pixel whose motion differs from where the camera alone
takes its point, by more than MOTION_TOLERANCE pixels (plus MOTION_SHARE of that motion, for a
camera that moves fast), moves on its own, and the shot leaves it to its own frame's light.
"""

from __future__ import annotations

import numpy as np

MOTION_TOLERANCE = 0.5
MOTION_SHARE = 0.05


def camera_motion(position: np.ndarray, mask: np.ndarray, camera, other) -> np.ndarray:
    """(H, W, 2): where `other` (the camera at another frame) sees each pixel's point, less where
    `camera` sees it, in pixels with y up (the Vector pass's convention); NaN off geometry or behind."""
    moved = np.full(mask.shape + (2,), np.nan, np.float32)
    points = position[mask].astype(np.float64)
    here, there = _pixels(camera, points), _pixels(other, points)
    moved[mask] = np.stack([there[:, 0] - here[:, 0], here[:, 1] - there[:, 1]], axis=-1)
    return moved


def _pixels(camera, points):
    rows, _ = camera.relative_transforms()
    q = (points - camera.origin_world) @ rows[:, :3].T + rows[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        found = q[:, :2] / q[:, 2:3]
    return np.where(q[:, 2:3] > 0, found, np.nan)


def moving_mask(passes, camera, before=None, after=None) -> np.ndarray | None:
    """Where `passes` (with a Vector pass) show a surface moving on its own, seen by `camera`, with
    `before` and `after` the cameras of the previous and the next frame (None: not in the shot).
    None where the passes have no Vector pass: nothing can be said, so nothing is."""
    if passes.vector is None or (before is None and after is None):
        return None
    moving = np.zeros(passes.mask.shape, bool)
    # a Vector pass of three channels (Blender 5's File Output keeps a vector's XYZ) lacks the next
    # frame's y: the x it has is compared alone
    for other, stated in ((before, passes.vector[..., :2]), (after, -passes.vector[..., 2:4])):
        if other is None or stated.shape[-1] == 0:
            continue
        expected = camera_motion(passes.position, passes.mask, camera, other)[..., :stated.shape[-1]]
        off = np.linalg.norm(stated - expected, axis=-1)
        limit = MOTION_TOLERANCE + MOTION_SHARE * np.linalg.norm(expected, axis=-1)
        moving |= passes.mask & ~(off <= limit)           # NaN (behind the other camera) counts as moving
    return moving


def with_surroundings(moving: np.ndarray | None) -> np.ndarray | None:
    """`moving` grown by the moving surfaces' own size on screen (the square root of their pixel
    count, at most half the frame's smaller side): what moves shadows and lights the surfaces
    round it by about its own size, so the still floor under a walking character keeps its own
    frame's light too, and its contact shadow does not trail behind it."""
    if moving is None or not moving.any():
        return moving
    height, width = moving.shape
    reach = min(int(np.ceil(np.sqrt(np.count_nonzero(moving)))), min(height, width) // 2)
    table = np.zeros((height + 1, width + 1), np.int64)
    np.cumsum(np.cumsum(moving, axis=0, dtype=np.int64), axis=1, out=table[1:, 1:])
    rows, cols = np.arange(height), np.arange(width)
    top, bottom = np.clip(rows - reach, 0, height), np.clip(rows + reach + 1, 0, height)
    left, right = np.clip(cols - reach, 0, width), np.clip(cols + reach + 1, 0, width)
    inside = (table[bottom][:, right] - table[top][:, right] - table[bottom][:, left] + table[top][:, left])
    return inside > 0
