"""How much of a frame's light comes from surfaces beyond it: the measure Auto Context decides by.

Every half-slice the Bitmask march follows ends at the frame's border. The sectors still open
there whose directions leave the frame (bitmask_march._beyond_border) are where a context view could
bring what the frame cannot show: with the world in screen space, the occluders of that part of
the sky; with the world traced, the senders of the bounce there. Their cosine-weighted share of
the hemisphere, averaged over the frame's geometry, is the frame's *open share* (it also counts
directions turned towards the camera, which no view from its centre shows).

The open share alone does not say whether anything is out there: it is 0.85 for an object on a
ground under the sky (nothing beyond the frame but ground and sky) and 0.42 for the Cornell box
(its open front), where a context view changes nothing at all. What does say it is the frame's
own border: where a surface runs up to the border (a facade, a street, the ground, the walls of
a room seen from inside), the scene goes on past it. The share of the hemisphere that those
surfaces, continued flat past the border, would cover (the open share without the continuation
less the open share with it) is the *continuing share*: 0.009 for the Cornell box, 0.02 for the
object on its ground (whose sides see the ground past the border) and under open sky, 0.18-0.30
in streets and a window-lit room (bench/results/context_view.md), the scenes whose error a
context view takes 10-50 % of.

Both are measured by a coarse march of their own on the pass render's positions and normals
(at most PROBE_PIXELS cells, PROBE_SLICES slices, no light, the probe's own settings: tens of
milliseconds at any frame size), before any context is rendered.
"""

from __future__ import annotations

import math

import numpy as np

from ..config.settings import SSDOSettings
from ..scene.camera import Camera
from ..scene.environment import UniformEnvironment
from .gbuffer import prepare_gbuffer
from .kernel import estimate
from .resolution import low_resolution_camera
from .sampling import make_pattern

PROBE_PIXELS = 1 << 12
PROBE_SLICES = 2
# The probe's own settings, whatever the run's: what lies past the border is a property of the
# passes, not of the kernel settings (a Radius > 0 would turn the continuation off and measure 0;
# and the measure is cached with the passes).
PROBE_SETTINGS = SSDOSettings(mode="bitmask", samples=PROBE_SLICES, threads=1, bounce=0.0, radius=0.0)


def _probe_grid(position, normal, camera: Camera, mask):
    """(G-buffer, camera) of every k-th row and column, at most PROBE_PIXELS cells."""
    height, width = np.shape(position)[:2]
    factor = max(1, math.ceil(math.sqrt(height * width / PROBE_PIXELS)))
    coarse = lambda a: None if a is None else np.ascontiguousarray(np.asarray(a)[::factor, ::factor])
    grid_camera = low_resolution_camera(camera, factor) if factor > 1 else camera
    return prepare_gbuffer(coarse(position), coarse(normal), grid_camera, mask=coarse(mask), workers=1), grid_camera


def _open(grid, grid_camera: Camera, continued: bool) -> float:
    if not grid.valid.any():
        return 0.0
    probe = PROBE_SETTINGS.with_(continue_past_border=continued)
    pattern = make_pattern(probe.samples, probe.pattern_size, probe.seed)
    raw = estimate(grid, grid_camera, pattern, probe, UniformEnvironment((0.0, 0.0, 0.0)), open_beyond_border=True)
    valid = grid.valid.ravel()
    weight = raw.weight[0, valid]
    shares = np.divide(raw.ao[0, valid], weight, out=np.zeros_like(weight), where=weight > 0)
    return float(np.clip(shares.mean(), 0.0, 1.0))


def open_share(position, normal, camera: Camera, mask=None, continued: bool = True) -> float:
    """The share (0..1) of the frame's hemispheres, cosine-weighted and averaged over its geometry
    pixels, that leaves the frame unoccluded (module doc). position, normal: (H, W, 3) as the
    passes hold them; mask: (H, W) geometry, or None for every finite position. continued: whether
    the surface at the border counts as continuing past it. 0 for a frame with no geometry."""
    return _open(*_probe_grid(position, normal, camera, mask), continued)


def continuing_share(position, normal, camera: Camera, mask=None) -> float:
    """The share (0..1) of the frame's hemispheres that leaves the frame over a surface running on
    past its border: the open share without the continuation past the border less the open share
    with it (module doc)."""
    grid, grid_camera = _probe_grid(position, normal, camera, mask)
    return max(0.0, _open(grid, grid_camera, False) - _open(grid, grid_camera, True))
