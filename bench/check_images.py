"""The images an artist looks at beside the tables: the default, the default with the paper's blur
alone and the reference side by side, and the regions where they differ most, magnified."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Regions an artist looks at first, as fractions of the frame (top, bottom, left, right): in the
# Cornell box the ceiling (lit by the bounce alone) and the blocks' faces and bases.
CROPS = {"cornell_box": {"ceiling": (0.04, 0.22, 0.26, 0.74), "blocks": (0.42, 0.96, 0.28, 0.72)}}
CHECK_CONTENDERS = ("SSDO default", "SSDO default, pattern blur only (smoothing 0)", "reference")
CROP_ZOOM = 3


def _display(image) -> np.ndarray:
    from .metrics import tonemap

    return (tonemap(image) * 255 + 0.5).astype(np.uint8)


def write_check_image(out: Path, scene_name: str, images: dict) -> None:
    """check_<scene>.png: the default, the default with the paper's blur alone, and the reference,
    side by side at 100%; crops_<scene>.png: the CROPS regions of each, magnified CROP_ZOOM times
    (nearest neighbour, so every pixel shows as it is)."""
    import OpenImageIO as oiio

    default = next(image for name, image in images.items() if name.startswith("SSDO default:"))
    chosen = [default] + [images[name] for name in CHECK_CONTENDERS[1:]]
    frames = [_display(image) for image in chosen]
    gap = np.full((frames[0].shape[0], 4, 3), 255, np.uint8)
    strip = np.concatenate(sum(([f, gap] for f in frames), [])[:-1], axis=1)
    oiio.ImageBuf(np.ascontiguousarray(strip)).write(str(out / f"check_{scene_name}.png"))
    crops = CROPS.get(scene_name)
    if not crops:
        return
    height, width = frames[0].shape[:2]
    rows = []
    for top, bottom, left, right in crops.values():
        region = (slice(int(top * height), int(bottom * height)), slice(int(left * width), int(right * width)))
        pieces = [np.repeat(np.repeat(f[region], CROP_ZOOM, 0), CROP_ZOOM, 1) for f in frames]
        gap = np.full((pieces[0].shape[0], 8, 3), 255, np.uint8)
        rows.append(np.concatenate(sum(([p, gap] for p in pieces), [])[:-1], axis=1))
    width_max = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 8), (0, width_max - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    oiio.ImageBuf(np.ascontiguousarray(np.concatenate(rows, axis=0))).write(str(out / f"crops_{scene_name}.png"))
