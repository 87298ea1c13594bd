"""Visibility-bitmask slices (mode "bitmask"): the hemisphere integrated slice by slice.

The point estimators (Classic, Marched) learn one bit per direction: is this ray blocked. Here
each direction is a *slice*: the plane through the eye that contains the pixel's view vector v
and a screen direction d. Every pixel of the image that lies on the screen line through P along
+-d also lies in that plane, so marching the line in screen space reads real surface points, not
points in free air, and each one covers an interval of angles in the slice: from its front (the
surface point itself) to its back (the same point pushed `thickness` away from the camera, the
slab of Therrien, Levesque and Gilet 2023, "Screen Space Indirect Lighting with Visibility
Bitmask"). The slice's half-circle above the surface is split into 32 sectors of *equal
cosine-weighted solid angle*, one bit each, so

    visibility of the slice = unset bits / 32
    light from a sender     = L_sender x (bits it sets that no nearer sample had) / 32

and sectors that no sample covers see the world. Steps go from near to far, so a sector's
sender is the nearest surface in it.

Consecutive samples on one surface (one plane, or two planes meeting between them: connect_samples)
also cover the sectors between them: a slab of fixed thickness leaves gaps where samples lie far
apart in depth (a facade or a street seen at a grazing angle), and the sky leaked through them.

A sender whose visible side faces away from the receiver (the receiver behind its tangent plane)
is seen from behind: the receiver looks at a side the camera does not show (the back of a block,
the floor behind it). What that side sends is not in the passes. It is estimated from how the
frame's own light depends on orientation: a first-order fit of the senders' luminance, c0 + c . n
(a linear spherical-harmonic irradiance, least squares over the frame), gives the hidden side,
facing the receiver, the visible side's light times fit(towards the receiver) / fit(visible
normal), at most 1. Under a sun behind the camera the backs stay dark; under a sky or in a room
lit all round they send about what their fronts do. Counted black, a box of uniformly lit walls
kept 0.76 of its ray-traced bounce (0.93 with the fit), and on the six benchmark scenes the fit
was better than black at one and two bounces (bench/results/context_view.md, "hidden sides").

Measure. With v as the pole, a direction is (slice angle phi in [0, pi), signed angle h from v
in the slice), d omega = |sin h| dh dphi, and

    E / pi = (1 / pi) int_0^pi |n_p| int L(h) cos(h - gamma)^+ |sin h| dh dphi

where n_p is the normal projected into the slice, |n_p| its length and gamma its angle from v.
A sector boundary is where the inner integral's running fraction crosses k / 32; the map from a
sample's angle to that fraction is a small table over (gamma, pseudo-angle), so the kernel does
no trigonometry per step. Slices are weighted by |n_p| x (their inner integral), whose mean over
phi is exactly 1, and the result is divided by the sum of those weights, so an open surface under
a uniform sky gets exactly L_in. The division comes after the denoiser's blur (the tile writes
weighted sums and the weight, kernel.RawLayers): with one slice per pixel, dividing first would
average per-pixel ratios whose weights differ by up to 5x between slice directions on surfaces
seen at grazing angles, which measured 7% more error in the benchmark's Cornell box.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import compiled_steps
from .bitmask_senders import sender_rows
from .bitmask_surfaces import plane_slopes
from .hidden_side import lighting_fit
from .sectors import CONTEXT_STEP_SHARE, PLANE_TOLERANCE


@dataclass(frozen=True, eq=False)
class BitmaskContext:
    """What every Bitmask tile shares: the frame (kernel.FrameContext), the camera geometry of the
    slices and the per-pixel slice pattern.

    Scene units: camera-relative world coordinates (x . v, x . e, the radius and the thickness, as
    the settings give them); camera units: the depth key, and the plane tolerance relative to it."""

    frame: object                    # kernel.FrameContext
    slices: object                   # sampling.SlicePattern
    steps: int
    radius_scene: float              # 0: the whole frame
    thickness_scene: float           # 0: infinitely thick
    bounce: float
    continue_past_border: bool       # the settings' switch, and only when reaching the whole frame
    screen_x: np.ndarray             # (3,) float64: the world move of one column (times w)
    screen_y: np.ndarray             # (3,) float64: the world move of one row (times w)
    pixels_per_unit: float           # pixels per scene unit at key 1
    ortho_view: np.ndarray           # (3,) float32 view vector of an orthographic camera
    plane_tolerance_camera: np.float32
    key: np.ndarray                  # (padded pixels,) float32 depth key, NaN on background
    inverse: np.ndarray              # (3, 3) float64: (c w, r w, w) -> p_rel (x w)
    offset: np.ndarray               # (3,) float64: p_rel = inverse @ q - offset
    senders: np.ndarray | None       # (padded pixels, 8) float32: [normal, normal . position, radiance, 0]
    # With a context view (context.py): the frame's cells in the padded grid (first column, first
    # row, columns, rows), where the march's own steps stay; context_steps more go on past them.
    region: tuple | None = None
    context_steps: int = 0
    # What the frame's light does with orientation: luminance ~ c0 + c . n, fitted over the
    # frame's senders (lighting_fit), for the hidden sides of senders seen from behind.
    lighting_fit: np.ndarray | None = None
    # Samples on one surface cover the sectors between them (connect_samples), with each pixel's tangent
    # plane as d f / d col and d f / d row, f = 1 / key (key, orthographic): (2, padded pixels)
    # float32 (plane_slopes); None when not connecting, and with few receivers (computed
    # where their samples fall).
    connect: bool = False
    plane_slope: np.ndarray | None = None
    # More bounces (transport.py): each claim's (receiver, sender, weight) is recorded instead of
    # its light gathered; the light is applied from the records afterwards.
    records: object = None
    # The probe of how much light comes from beyond the frame (beyond_frame.py): AO counts only
    # the sectors that leave the frame unoccluded (_beyond_border).
    open_beyond_border: bool = False
    # The ordinary steps run compiled (compiled_march.py: numba installed, this context's branches)
    compiled: bool = False
    # What a sender seen from behind sends (settings.hidden_side; hidden_side.py)
    hidden_side: str = "fitted"

    @classmethod
    def build(cls, frame, camera, settings, slices, workers: int, region=None,
              few_receivers: bool = False, records=None, open_beyond_border: bool = False, *,
              receivers: int) -> "BitmaskContext":
        """few_receivers: a handful of pixels (the thin surfaces traced at full resolution): their
        senders are read from the G-buffer where they are hit, not from a table of every pixel.
        receivers: how many pixels the march traces, which decides whether compiling it pays
        (compiled_march_usable).
        records: a transport.SenderRecords that the claims are written to (no light gathered).
        open_beyond_border: AO counts only what leaves the frame unoccluded (beyond_frame.py)."""
        rows = frame.rows.astype(np.float64)
        inverse = np.linalg.inv(rows[:, :3])
        offset = inverse @ rows[:, 3]
        screen_x, screen_y = inverse[:, 0], inverse[:, 1]
        _, depth_row = camera.relative_transforms()
        forward = depth_row[:3] / np.linalg.norm(depth_row[:3])
        radius_scene = float(settings.radius)
        ctx = cls(
            frame=frame, slices=slices, steps=settings.steps, radius_scene=radius_scene,
            thickness_scene=float(settings.thickness), bounce=settings.bounce,
            # Only for the whole frame: a radius in scene units limits what is found, on screen or past it.
            continue_past_border=settings.continue_past_border and radius_scene <= 0,
            screen_x=screen_x, screen_y=screen_y,
            pixels_per_unit=2.0 / (np.linalg.norm(screen_x) + np.linalg.norm(screen_y)),
            ortho_view=(-forward).astype(np.float32),
            # the tangent-plane tolerance is relative to the depth in scene units; keys are camera units
            plane_tolerance_camera=np.float32(PLANE_TOLERANCE / frame.camera_scale),
            # A sample's position is rebuilt from its pixel centre and its depth key (the key of
            # kernel._projection_rows), so a step gathers one float. NaN marks background: every
            # test on a background sample is then false.
            key=np.where(np.isfinite(frame.key_pad), frame.key_pad, np.nan).astype(np.float32),
            inverse=inverse, offset=offset,
            senders=sender_rows(frame.g, workers)
            if frame.do_indirect and not few_receivers and records is None else None,
            region=region, context_steps=max(1, round(settings.steps * CONTEXT_STEP_SHARE)) if region else 0,
            # recorded claims are lit afterwards, each bounce with its own fit (lighting/bounces.py)
            lighting_fit=lighting_fit(frame.g) if frame.do_indirect and records is None else None,
            connect=settings.connect_surfaces,
            plane_slope=plane_slopes(frame, inverse, offset)
            if settings.connect_surfaces and not few_receivers else None,
            records=records, open_beyond_border=open_beyond_border, hidden_side=settings.hidden_side)
        compiled = compiled_steps.active().march_usable(ctx, receivers, workers)
        return dataclasses.replace(ctx, compiled=compiled)


