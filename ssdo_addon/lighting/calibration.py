"""Calibrate's search, without Blender: fit radius, bounce and thickness to a reference image.

The candidates are lit through the one recipe (recipe.light_passes) and scored with the
benchmark's metric (relative RMSE of the lit image over interior geometry pixels). The search
is a radius x bounce grid, then (marching modes) a range of thicknesses at the best pair, then
the bounce again at the best thickness: the benchmark found thickness the most scene-dependent
setting (its best value differed by 2x between scenes). For Bitmask the whole frame (radius 0)
is one of the radii tried; from 0 the search keeps it (light has no range; a shorter reach
fitted to one small frame would trade the bounce's physics for that frame's error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.metrics import interior_mask, relative_rmse
from ..config.settings import WHOLE_FRAME
from ..errors import SSDOInputError
from .recipe import light_passes

RADIUS_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
BOUNCES = (0.5, 1.0, 1.5, 2.0, 3.0)
THICKNESS_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class Fit:
    radius: float
    bounce: float
    thickness: float
    before: float    # the start settings' error
    after: float     # the fitted settings' error
    tried: int

    def describe(self, start) -> str:
        reach = lambda radius: f"{radius:.3g}" if radius != WHOLE_FRAME else "whole frame"
        return (f"calibrated: radius {reach(start.radius)} -> {reach(self.radius)}, bounce {start.bounce:.3g} -> "
                f"{self.bounce:.3g}, thickness {start.thickness:.3g} -> {self.thickness:.3g}; error "
                f"{self.before:.3f} -> {self.after:.3f} (relative RMSE, {self.tried} tried)")


def fit(passes, camera, settings, contents, reference, environment=None) -> Fit:
    """Search from `settings` for the values whose lit image is closest to `reference` (H, W, 3)."""
    if not passes.mask.any():
        raise SSDOInputError("nothing is visible from the camera: every pixel is background")
    scored = interior_mask(passes.mask)
    if not scored.any():
        scored = passes.mask
    tried = {}

    def error(key):
        radius, bounce, thickness = key
        candidate = settings.with_(radius=radius, bounce=bounce, thickness=thickness)
        lighting = light_passes(passes, camera, candidate, contents, environment)
        return relative_rmse(lighting.lit, reference, scored)

    def best(candidates):
        for key in candidates:
            if key not in tried:
                tried[key] = error(key)
        finite = {key: tried[key] for key in candidates if np.isfinite(tried[key])}
        if not finite:
            raise SSDOInputError("the calibration reference is black: nothing to fit against")
        return min(finite.items(), key=lambda item: item[1])

    start = (settings.radius, settings.bounce, settings.thickness)
    before = best([start])[1]
    radii = [settings.radius * f for f in RADIUS_FACTORS]
    if settings.mode == "bitmask":
        radii.append(WHOLE_FRAME)
    (radius, bounce, thickness), after = best([start] + [(r, b, settings.thickness) for r in radii for b in BOUNCES])
    if settings.mode != "classic" and settings.thickness > 0:
        (radius, bounce, thickness), after = best([(radius, bounce, thickness)] + [
            (radius, bounce, settings.thickness * f) for f in THICKNESS_FACTORS])
        (radius, bounce, thickness), after = best([(radius, bounce, thickness)] + [
            (radius, b, thickness) for b in BOUNCES])
    return Fit(radius, bounce, thickness, before, after, len(tried))
