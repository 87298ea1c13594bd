"""Crawl: does the noise move over surfaces when the camera moves? (no Blender needed)

    python -m bench.temporal            # 320x240 and 640x480, 5 frames of a slow camera move

The analytic room is lit for a few frames of a slow orbit. Diffuse light does not depend on the
view, so a surface point should keep its SSDO Indirect from one frame to the next: each frame's
pixels are looked up in the next frame at the pixel their surface point lands on (only where that
pixel sees the same point). What changes there is the estimator's noise moving over the surface,
plus what a screen-space method legitimately changes when the view does (surfaces entering and
leaving the screen); the converged estimator (32 slices, every pixel, no smoothing) shows the
latter. The table gives both (relative RMSE of SSDO Indirect) and their ratio, 1 being no crawl.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssdo_addon import SSDOSettings  # noqa: E402
from ssdo_addon.base.metrics import relative_rmse  # noqa: E402
from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes  # noqa: E402
from ssdo_addon.scene.synthetic import ROOM_EYE, room_scene  # noqa: E402

FRAMES = 5
DEGREES_PER_FRAME = 0.25      # about 1.5 pixels of motion per frame at 320x240
CONVERGED = dict(samples=32, resolution=1, smoothing=0)
# A pixel of the next frame sees "the same point" when it is this close to it (scene units).
SAME_POINT = 0.01


def orbit(frame: int):
    x, y, z = ROOM_EYE
    angle = math.radians(DEGREES_PER_FRAME * frame)
    return (x * math.cos(angle) - y * math.sin(angle), x * math.sin(angle) + y * math.cos(angle), z)


def _reprojected(indirect_b, scene_a, scene_b, camera_b):
    """Frame B's Indirect at the pixels of frame A's surface points, and where that is valid."""
    rows, _ = camera_b.relative_transforms()
    p_rel = scene_a.position.astype(np.float64) - camera_b.origin_world
    q = np.einsum("rc,hwc->hwr", rows[:, :3], p_rel) + rows[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        col, row = np.floor(q[..., 0] / q[..., 2]), np.floor(q[..., 1] / q[..., 2])
    inside = scene_a.mask & (q[..., 2] > 0) & (col >= 0) & (col < camera_b.width) & (row >= 0) & (row < camera_b.height)
    col, row = np.where(inside, col, 0).astype(int), np.where(inside, row, 0).astype(int)
    same = inside & scene_b.mask[row, col] & (
        np.linalg.norm(scene_b.position[row, col] - scene_a.position, axis=-1) < SAME_POINT)
    return indirect_b[row, col], same


def frame_to_frame(width: int, height: int, settings: SSDOSettings) -> float:
    """Mean relative RMSE of SSDO Indirect on the same surface points in consecutive frames."""
    frames = []
    for frame in range(FRAMES):
        camera, scene = room_scene(width, height, eye=orbit(frame))
        result = light_passes(scene.as_render_passes(), camera, settings, NORMAL_RENDER)
        frames.append((result.indirect, scene, camera))
    differences = []
    for (a, scene_a, _), (b, scene_b, camera_b) in zip(frames, frames[1:]):
        b_at_a, same = _reprojected(b, scene_a, scene_b, camera_b)
        differences.append(relative_rmse(b_at_a, a, same))
    return float(np.mean(differences))


def crawl(sizes=((320, 240), (640, 480))) -> list[dict]:
    rows = []
    for width, height in sizes:
        default = frame_to_frame(width, height, SSDOSettings())
        converged = frame_to_frame(width, height, SSDOSettings(**CONVERGED))
        rows.append({"size": (width, height), "default": default, "converged": converged,
                     "ratio": default / converged})
    return rows


def table(rows) -> list[str]:
    lines = ["| size | default frame-to-frame | converged frame-to-frame | ratio |", "| --- | --- | --- | --- |"]
    lines += [f"| {r['size'][0]}x{r['size'][1]} | {r['default']:.4f} | {r['converged']:.4f} | {r['ratio']:.2f} |"
              for r in rows]
    return lines


if __name__ == "__main__":
    print("\n".join(table(crawl())))
