"""One frame's light blended with the light its shot's other frames give the same surfaces.

A screen-space estimate is only as good as what its frame sees around a point: near the frame's
border half of the point's surroundings are out of view, and a wall that leaves the frame takes
its bounce with it. Another frame of the shot may see the same point in the middle of its view.
So each pixel's SSDO light (before albedo) becomes a weighted mean over the frames of its window
that see the same surface (surfaces.landing), each weighted by how far inside that frame the
point is seen: its distance to the nearest border over BORDER_SHARE of the frame's smaller side,
at least CONFIDENCE_FLOOR, at most 1. Every frame of the window counts alike otherwise: a step in
one frame's light (a wall leaving its context) is then spread evenly over the 2 x window + 1
frames that see it, half the largest change per frame that weights falling off with the offset
(a tent) leave; on bench/shot.py's moves the even window also popped less at every size.

For static geometry and lights every frame of the window that sees a point then gives it nearly
the same mean, which is what holds the light still. Nothing is reused that changed: a frame lit
with another world (its digest), or whose engine light on the shared points differs on the whole
(a lamp animated: LIGHTS_CHANGED), is left out; a pixel whose own engine light differs there (a
shadow that moved, an object that moved over it) keeps to the frames that agree with it. A pixel
no other frame sees keeps its own frame's light exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..base.parallel import over_row_bands
from .surfaces import SurfaceView, landing

BORDER_SHARE = 0.25
CONFIDENCE_FLOOR = 0.05
# A pixel's engine light differing by more than this share of the larger one (above the frame's
# dark floor) is another light: a shadow or an object moved over the point.
ENGINE_LIGHT_CHANGE = 0.5
ENGINE_LIGHT_FLOOR = 0.02
# Two frames whose engine light on the points both see differs by more than this on the whole
# were lit differently (a lamp animated, switched, dimmed): nothing is taken from the other.
LIGHTS_CHANGED = 0.05


def confidence(rows: np.ndarray, cols: np.ndarray, height: int, width: int) -> np.ndarray:
    """How far inside its frame each pixel lies, from CONFIDENCE_FLOOR at the border to 1 from
    BORDER_SHARE of the frame's smaller side inwards."""
    inside = np.minimum(np.minimum(cols + 0.5, width - cols - 0.5), np.minimum(rows + 0.5, height - rows - 0.5))
    return np.clip(inside / (BORDER_SHARE * min(height, width)), CONFIDENCE_FLOOR, 1.0).astype(np.float32)


@dataclass
class BlendedLight:
    """A frame's SSDO light blended over its window, and what each other frame gave."""

    direct: np.ndarray
    indirect: np.ndarray
    shared: dict = field(default_factory=dict)    # offset: share of the frame's geometry taken from it
    left_out: dict = field(default_factory=dict)  # offset: why nothing was taken from it

    def note(self) -> str:
        used = [offset for offset, share in self.shared.items() if share > 0]
        note = f"shot: blended with {len(used)} other frame(s) that see the same surfaces"
        if used:
            note += f" ({100 * float(np.mean([self.shared[o] for o in used])):.0f} % of the frame shared on average)"
        if self.left_out:
            note += "; left out: " + ", ".join(f"{offset:+d} ({why})" for offset, why in sorted(self.left_out.items()))
        return note


def blended_light(centre: SurfaceView, others) -> BlendedLight:
    """The centre frame's direct and indirect SSDO light, blended with `others`, an iterable of
    (offset in the shot, SurfaceView) read one at a time (so only two frames are held at once)."""
    height, width = centre.mask.shape
    rows, cols = np.indices((height, width), dtype=np.int32)
    own = np.where(centre.mask, confidence(rows, cols, height, width), 0).astype(np.float32)
    total = own.copy()
    direct = centre.direct * own[..., None]
    indirect = centre.indirect * own[..., None]
    geometry = max(int(centre.mask.sum()), 1)
    floor = ENGINE_LIGHT_FLOOR * float(centre.engine_light[centre.mask].mean()) if centre.mask.any() else 0.0
    result = BlendedLight(direct=centre.direct, indirect=centre.indirect)
    for offset, view in others:
        if view.lights_key != centre.lights_key:
            result.left_out[offset] = "another world light"
            continue
        land = landing(centre, view)
        mine = centre.engine_light[land.seen]
        theirs = view.engine_light[land.rows[land.seen], land.cols[land.seen]]
        if mine.size and abs(float(theirs.mean()) - float(mine.mean())) > LIGHTS_CHANGED * max(
                float(mine.mean()), float(theirs.mean()), 1e-12):
            result.left_out[offset] = "lit differently"
            continue
        taken = np.zeros(height, np.int64)

        def add(band, view=view, land=land, taken=taken):
            seen = land.seen[band]
            if not seen.any():
                return
            at = (land.rows[band][seen], land.cols[band][seen])
            mine, theirs = centre.engine_light[band][seen], view.engine_light[at]
            agree = np.abs(theirs - mine) <= ENGINE_LIGHT_CHANGE * np.maximum(theirs, mine) + floor
            seen[seen] = agree
            at = (at[0][agree], at[1][agree])
            weight = confidence(at[0], at[1], view.camera.height, view.camera.width)
            total[band][seen] += weight
            direct[band][seen] += weight[:, None] * view.direct[at]
            indirect[band][seen] += weight[:, None] * view.indirect[at]
            taken[band.start] = int(seen.sum())
        over_row_bands(height, add)
        result.shared[offset] = float(taken.sum()) / geometry
    blended = centre.mask & (total > own)
    for mean, kept in ((direct, centre.direct), (indirect, centre.indirect)):
        mean[blended] /= total[blended][:, None]
        mean[~blended] = kept[~blended]          # seen by no other frame: its own light exactly
    result.direct, result.indirect = direct, indirect
    return result
