"""Crawl: does the noise move over surfaces when the camera moves? (no Blender needed)

    python -m bench.temporal            # 320x240 and 1280x720, 5 frames of a slow camera move

The analytic room is lit for a few frames of a slow orbit. Between two frames the light on the
surfaces changes a little because the view does; the converged estimator (64 slices, every pixel,
no smoothing) shows how much. Whatever the default changes beyond that is its noise moving: the
table gives both frame-to-frame differences (relative RMSE of SSDO Indirect over pixels that are
geometry in both frames) and their ratio, 1 meaning no crawl at all.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssdo_addon import SSDOSettings, compute_ssdo  # noqa: E402
from ssdo_addon.metrics import relative_rmse  # noqa: E402
from ssdo_addon.synthetic import ROOM_EYE, room_scene  # noqa: E402

FRAMES = 5
DEGREES_PER_FRAME = 0.25      # about 1.5 pixels of motion per frame at 320x240
CONVERGED = dict(samples=64, resolution=1, smoothing=0)


def orbit(frame: int):
    x, y, z = ROOM_EYE
    angle = math.radians(DEGREES_PER_FRAME * frame)
    return (x * math.cos(angle) - y * math.sin(angle), x * math.sin(angle) + y * math.cos(angle), z)


def frame_to_frame(width: int, height: int, settings: SSDOSettings) -> float:
    """Mean relative RMSE between consecutive frames' SSDO Indirect."""
    frames = []
    for frame in range(FRAMES):
        camera, scene = room_scene(width, height, eye=orbit(frame))
        result = compute_ssdo(scene.position, scene.normal, camera, radiance=scene.radiance, mask=scene.mask,
                              settings=settings)
        frames.append((result.indirect, scene.mask))
    return float(np.mean([relative_rmse(b, a, ma & mb) for (a, ma), (b, mb) in zip(frames, frames[1:])]))


def crawl(sizes=((320, 240), (1280, 720))) -> list[dict]:
    rows = []
    for width, height in sizes:
        default = frame_to_frame(width, height, SSDOSettings(radius=1.5))
        converged = frame_to_frame(width, height, SSDOSettings(radius=1.5, **CONVERGED))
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
