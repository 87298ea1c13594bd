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

Consecutive samples on one surface (one plane, or two planes meeting between them: _connect)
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
import importlib.util
import math
import os
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..scene.environment import OctahedralMap, UniformEnvironment
from ..base.memory import zeros
from ..base.parallel import shared_array

if TYPE_CHECKING:
    from .kernel import FrameContext

SECTORS = 32
# Table resolution: pseudo-angle a in [-2, 2] (see _pseudo_angle) and gamma in [-pi/2, pi/2].
ANGLE_BINS = 512
GAMMA_BINS = 96
# Step t covers ((k + u) / steps) ** STEP_EXPONENT of the radius. Evenly spaced steps measured
# best on the benchmark (exponent 1.0: Cornell box 0.157, 1.5: 0.159, 2.0: 0.163 at 32 steps):
# the light lost between steps far out matters more than detail near the pixel.
STEP_EXPONENT = 1.0
# Steps past the frame's border into a context view, as a share of the steps within it: the
# context's cells are as coarse as the traced grid's, and what lies there is far.
CONTEXT_STEP_SHARE = 1.0 / 3.0
# What a sender seen from behind sends (module doc): "fitted", its visible side's light scaled by
# the frame's fitted dependence on orientation; "black" (nothing) and "visible" (its visible side's
# light) are the alternatives measured against it (python -m bench.context_view --hidden-sides).
HIDDEN_SIDE = "fitted"
HIDDEN_SIDES = ("fitted", "black", "visible")
# Geometry pixels the orientation fit reads, at most (evenly strided beyond that).
FIT_PIXELS = 1 << 16
# SSDO_COMPILED=0 in the environment: the NumPy steps even where numba is installed (compiled_march.py)
COMPILED_SWITCH = "SSDO_COMPILED"
# Half-slice steps from which a march is compiled in a process where numba is not set up yet:
# setting it up costs about 0.7 s of CPU (importing numba, its compiler's registries, loading the
# march from its cache), and a compiled step saves about 15 ns (26 -> 11 ns on the 2-core
# machine), so it pays from ~47 M steps; twice that, so that it pays where a frame is lit once
# (a 4K default traces about 115 M, a 1080p one 29 M: compiled where the process was set up
# beforehand, as the add-on does beside its pass render). The first time on a machine, numba
# compiles the march instead of loading it (about 8 s, once; kept in numba's cache).
COMPILED_PAYS_FROM = 100_000_000
# CPU seconds a compiled half-slice step saves (26 -> 11 ns, above): a march waits for numba's
# set-up, begun on a thread (load_compiled_steps_early), at most as long as compiling it saves.
COMPILED_STEP_SAVES = 15e-9
# Environment maps are looked up once per group of sectors (4 groups of 8).
ENV_GROUPS = 4
PLANE_TOLERANCE = np.float32(1e-5)
# Consecutive samples on one surface (one plane, or two that meet between them) cover the sectors
# between them too (_connect; settings.connect_surfaces). The tolerance is relative to the change
# of f (1 / depth; the depth for an orthographic camera) between the two samples; the floor
# relative to f itself (float32 positions rebuilt from depth keys).
CONNECT_TOLERANCE = np.float32(0.05)
CONNECT_FLOOR = np.float32(1e-4)
_GAMMA_LIMIT = 0.5 * math.pi - 1e-3
_TINY = np.float32(1e-30)


def _inner_integral(h, gamma):
    """F(h) = int_0^h cos(x - gamma) |sin x| dx (odd-symmetric pieces joined at 0)."""
    g = -np.cos(2.0 * h - gamma) / 4.0 + h * np.sin(gamma) / 2.0
    g0 = -np.cos(-gamma) / 4.0
    return np.where(h >= 0, g - g0, -(g - g0))


def _angle_of_pseudo(a):
    """Inverse of _pseudo_angle for |xv| + |xe| = 1."""
    c = 1.0 - np.abs(a)                          # xv / (|xv| + |xe|)
    return np.arctan2(np.sign(a) * (1.0 - np.abs(c)), c)


def _gamma_centres():
    return np.linspace(-_GAMMA_LIMIT, _GAMMA_LIMIT, GAMMA_BINS)


def _build_tables():
    """(sector boundary table, inverse CDF at the environment groups' centres, bit masks, popcounts)."""
    gamma = _gamma_centres()[:, None]
    a = (np.arange(ANGLE_BINS + 1) - ANGLE_BINS / 2) / (ANGLE_BINS / 4)
    h = np.clip(_angle_of_pseudo(a)[None, :], gamma - 0.5 * math.pi, gamma + 0.5 * math.pi)
    low = _inner_integral(gamma - 0.5 * math.pi, gamma)
    total = _inner_integral(gamma + 0.5 * math.pi, gamma) - low
    fraction = np.clip((_inner_integral(h, gamma) - low) / total, 0.0, 1.0)
    boundary = np.rint(fraction * SECTORS).astype(np.uint8).ravel()
    # Environment groups: the angle whose running fraction is each group's centre (bisection).
    targets = (np.arange(ENV_GROUPS) + 0.5) / ENV_GROUPS
    lo = np.broadcast_to(gamma - 0.5 * math.pi, (GAMMA_BINS, ENV_GROUPS)).copy()
    hi = np.broadcast_to(gamma + 0.5 * math.pi, (GAMMA_BINS, ENV_GROUPS)).copy()
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        below = (_inner_integral(mid, gamma) - low) / total < targets
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    group_angles = (0.5 * (lo + hi)).astype(np.float32)
    start = np.arange(SECTORS + 1)[:, None]
    stop = np.arange(SECTORS + 1)[None, :]
    width = np.clip(stop - start, 0, SECTORS)
    masks = ((np.left_shift(np.uint64(1), width.astype(np.uint64)) - np.uint64(1))
             << start.astype(np.uint64)).astype(np.uint32).ravel()
    values, popcount16 = np.arange(1 << 16, dtype=np.uint32), np.zeros(1 << 16, np.uint8)
    for bit in range(16):            # whole-array shifts: a Python loop over 65,536 ints cost 20 ms per start
        popcount16 += ((values >> np.uint32(bit)) & np.uint32(1)).astype(np.uint8)
    return boundary, group_angles, masks, popcount16, total.ravel().astype(np.float32)


BOUNDARY, GROUP_ANGLES, MASKS, POPCOUNT16, SLICE_INTEGRAL = _build_tables()


def popcount(bits: np.ndarray) -> np.ndarray:
    """Set bits per uint32 element, as float32."""
    low = POPCOUNT16.take(bits & np.uint32(0xFFFF))
    high = POPCOUNT16.take(bits >> np.uint32(16))
    return np.add(low, high, dtype=np.float32)


def _pseudo_angle(xv, xe, abs_xe, out):
    """A monotonic stand-in for atan2(xe, xv) over (-pi, pi]: sign(xe) (1 - xv / (|xv| + |xe|)),
    in [-2, 2]; 0 towards the camera, +-1 across the view, +-2 straight away from it. (0, 0)
    gives NaN: only a sample at the receiver itself, which the plane test rejects anyway.)"""
    np.abs(xv, out=out)
    out += abs_xe
    np.divide(xv, out, out=out)
    np.subtract(1.0, out, out=out)
    return np.copysign(out, xe, out=out)


@dataclass(frozen=True, eq=False)
class BitmaskContext:
    """What every Bitmask tile shares: the frame (kernel.FrameContext), the camera geometry of the
    slices and the per-pixel slice pattern.

    Scene units: camera-relative world coordinates (x . v, x . e, the radius and the thickness, as
    the settings give them); camera units: the depth key, and the plane tolerance relative to it."""

    frame: "FrameContext"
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
    # Samples on one surface cover the sectors between them (_connect), with each pixel's tangent
    # plane as d f / d col and d f / d row, f = 1 / key (key, orthographic): (2, padded pixels)
    # float32 (_plane_slopes); None when not connecting, and with few receivers (computed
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

    @classmethod
    def build(cls, frame, camera, settings, slices, workers: int, region=None,
              few_receivers: bool = False, records=None, open_beyond_border: bool = False, *,
              receivers: int) -> "BitmaskContext":
        """few_receivers: a handful of pixels (the thin surfaces traced at full resolution): their
        senders are read from the G-buffer where they are hit, not from a table of every pixel.
        receivers: how many pixels the march traces, which decides whether compiling it pays
        (_compiled_march_usable).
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
            senders=_sender_rows(frame.g, workers)
            if frame.do_indirect and not few_receivers and records is None else None,
            region=region, context_steps=max(1, round(settings.steps * CONTEXT_STEP_SHARE)) if region else 0,
            # recorded claims are lit afterwards, each bounce with its own fit (api.py)
            lighting_fit=lighting_fit(frame.g) if frame.do_indirect and records is None else None,
            connect=settings.connect_surfaces,
            plane_slope=_plane_slopes(frame, inverse, offset)
            if settings.connect_surfaces and not few_receivers else None,
            records=records, open_beyond_border=open_beyond_border)
        global compiled_marches
        compiled = _compiled_march_usable(ctx, receivers, workers)
        compiled_marches += compiled
        return dataclasses.replace(ctx, compiled=compiled)


_early_load: threading.Thread | None = None
_numba_missing = False           # found not installed by load_compiled_steps_early: not looked for again
_early_load_lock = threading.Lock()
_numba_set_up = False
# Why numba could not be used in this process (a broken install: llvmlite's library not loading,
# a numpy it was not built for, a compile that failed), or None; the march then runs in NumPy.
numba_failure: str | None = None


# Marches this process has run compiled: a lighting that ran one says so (api's stats["compiled_march"]).
compiled_marches = 0


def load_compiled_steps_early(settings=None, wait: bool = False) -> None:
    """Start importing numba and setting its compiler up on a thread, for a caller with other work
    to do first (the add-on's pass render): about 0.5-0.7 s of imports, once per process (the
    first time on a machine, about 8 s to compile the march), that would otherwise come before
    the first march, and after which every march the compiled steps can run is compiled whatever
    its size. Nothing for settings (SSDOSettings) of another mode than Bitmask, where numba is
    not installed or is switched off, or once started. wait: return once it is set up (a
    benchmark timing marches in a process that set numba up first).
    The thread imports only numba and compiled_march; the forked workers import nothing."""
    global _early_load, _numba_missing
    other_mode = settings is not None and settings.mode != "bitmask"
    if other_mode or _numba_missing or (_early_load is not None and not wait):
        return                       # (not installed, or started already: what the panel's redraws find)
    with _early_load_lock:           # the render thread (Apply on Render) and the main thread
        if _early_load is None and not _switched_off():
            _numba_missing = importlib.util.find_spec("numba") is None
            if not _numba_missing:
                # not a daemon: the interpreter's exit waits for it (Blender's quit too, up to a first
                # compile's 8 s) instead of stopping it inside an import. Published once started: a
                # march that finds it joins a running thread.
                loader = threading.Thread(target=_set_up_numba, name="ssdo-load-numba")
                loader.start()
                _early_load = loader
        started = _early_load
    if wait and started is not None:
        started.join()


def _switched_off() -> bool:
    return os.environ.get(COMPILED_SWITCH, "1") == "0"


def _set_up_numba() -> bool:
    """Import numba and compile (or load) the march once; False, with numba_failure said, where
    numba is broken. Any exception: a broken numba must not stop a render that NumPy can light."""
    global _numba_set_up, numba_failure
    if _numba_set_up or numba_failure is not None:
        return _numba_set_up
    try:
        from . import compiled_march
        if compiled_march.numba is None:      # not installed (nothing to say), or broken
            numba_failure = compiled_march.numba_failure
            return False
        compiled_march.set_up()
    except Exception as error:
        numba_failure = f"{type(error).__name__}: {error}"
        return False
    _numba_set_up = True
    return True


def _compiled_march_usable(ctx: BitmaskContext, receivers: int, workers: int) -> bool:
    """numba is installed, works (and is not switched off), the context takes only branches the
    compiled steps have, and setting numba up pays: it is set up already in this process, or the
    march of `receivers` pixels is long enough to repay it (COMPILED_PAYS_FROM; the thin surfaces
    of a coarse trace, marched again at full resolution, are a few). Set up here, in the parent
    before any fork, so that the workers share the compiled code instead of each loading it.

    Where a thread is setting numba up (load_compiled_steps_early), the march waits for it at most
    as long as compiling saves it (COMPILED_STEP_SAVES on `workers` cores), then takes the NumPy
    steps (the same bits) and leaves the thread to finish for the next march: numba's first
    compile on a machine takes about 8 s, which the first frame after an install need not wait
    for. Forking beside that thread is safe: the workers run numpy on arrays made before the fork
    and import nothing, and the thread's locks are numba's and its imports'."""
    if _switched_off() or numba_failure is not None:
        return False
    half_slice_steps = receivers * 2 * ctx.slices.samples * (ctx.steps + ctx.context_steps)
    if not _numba_set_up and _early_load is None and half_slice_steps < COMPILED_PAYS_FROM:
        return False
    if _early_load is not None:
        _early_load.join(timeout=half_slice_steps * COMPILED_STEP_SAVES / max(1, workers))
        if _early_load.is_alive():
            return False
    if not _set_up_numba():
        return False
    from . import compiled_march
    return compiled_march.usable(ctx)


def _plane_slopes(frame, inverse, offset, pixels=None) -> np.ndarray:
    """(2, K) float32: how f (1 / key; the key for an orthographic camera) changes per column and
    per row on the tangent plane n . p = n . p_pixel of each padded pixel given (default: all).

    With p = inverse @ q - offset and k = inverse^T n, the plane is k . q = n . p_pixel + n . offset
    = D. Perspective, q = (c w, r w, w): 1 / w = (k0 c + k1 r + k2) / D, slopes k0 / D, k1 / D.
    Orthographic, q = (c, r, key): key = (D - k0 c - k1 r) / k2, slopes -k0 / k2, -k1 / k2.
    A plane through the eye (D = 0) or edge-on (k2 = 0) has none; they and background pixels are
    NaN, never one surface."""
    g = frame.g
    take = (lambda a: a) if pixels is None else (lambda a: a.take(pixels, axis=-1))
    normal = take(g.normal_pad)
    # einsum, not @: BLAS would start threads of its own inside forked workers (kernel.py)
    k = np.einsum("ci,cp->ip", inverse.astype(np.float32), normal)      # (3, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        if frame.orthographic:
            slopes = k[:2] / -k[2]
        else:
            plane = np.einsum("cp,cp->p", normal, take(g.position_pad)) \
                + np.einsum("c,cp->p", offset.astype(np.float32), normal)
            slopes = k[:2] / plane
    slopes[:, ~np.isfinite(take(frame.key_pad))] = np.nan
    slopes[~np.isfinite(slopes)] = np.nan            # NaN, not inf: inf x 0 would warn at every step
    return slopes


def lighting_fit(g, radiance_pad=None, basis=None) -> np.ndarray:
    """(4,) float32 least-squares fit (solved in float64) of the senders' luminance as c0 + c . n over the frame's
    geometry pixels (at most FIT_PIXELS, evenly strided): the first-order (linear spherical-
    harmonic) dependence of the frame's light on orientation. Albedo varies from pixel to pixel
    too; only the ratio of the fit at two normals is used (_add_senders). radiance_pad: what the
    senders send, (3, padded pixels) (default the G-buffer's radiance); basis: fit_basis(g), for
    several fits over one G-buffer."""
    radiance_pad = g.radiance_pad if radiance_pad is None else radiance_pad
    pixels, basis, gram = fit_basis(g) if basis is None else basis
    if pixels.size < 4:
        return np.float32([1.0, 0.0, 0.0, 0.0])
    # einsum, not @: a matrix product this long wakes BLAS's own threads, which then spin for a
    # while after each call, on the cores the workers and threads of the lighting need (measured:
    # about a CPU-second of spinning per 1080p lighting on 2 cores, a fifth of its wall time)
    luminance = np.einsum("c,ck->k", np.array([0.2126, 0.7152, 0.0722]),
                          radiance_pad.take(pixels, axis=1).astype(np.float64))
    return np.linalg.solve(gram, np.einsum("ik,k->i", basis, luminance)).astype(np.float32)


def fit_basis(g) -> tuple:
    """(pixels, basis, Gram matrix) of lighting_fit over g's geometry pixels: what every fit of
    one G-buffer's light shares, whatever light it fits."""
    pixels = np.flatnonzero(np.isfinite(g.depth_pad))
    pixels = pixels[::max(1, -(-pixels.size // FIT_PIXELS))]
    if pixels.size < 4:
        return pixels, None, None
    normal = g.normal_pad.take(pixels, axis=1).astype(np.float64)
    basis = np.concatenate([np.ones((1, pixels.size)), normal])
    gram = np.einsum("ik,jk->ij", basis, basis) + 1e-9 * pixels.size * np.eye(4)
    return pixels, basis, gram


def _sender_rows(g, workers: int) -> np.ndarray:
    """What a sender contributes, one row per padded pixel so that a hit gathers one row:
    [normal, normal . position (its plane), radiance, 0]; shared with forked workers."""
    shape = (g.position_pad.shape[1], 8)
    senders = shared_array(shape) if workers > 1 else zeros(shape)
    return _fill_sender_rows(senders, g.normal_pad, g.position_pad, g.radiance_pad)


def _sender_rows_at(g, pixels: np.ndarray) -> np.ndarray:
    """_sender_rows for the padded pixels given alone, (K, 8), the same numbers."""
    return _fill_sender_rows(np.zeros((pixels.size, 8), np.float32), g.normal_pad.take(pixels, axis=1),
                             g.position_pad.take(pixels, axis=1), g.radiance_pad.take(pixels, axis=1))


def _fill_sender_rows(rows, normal, position, radiance) -> np.ndarray:
    rows[:, 0:3] = normal.T
    rows[:, 3] = np.einsum("cp,cp->p", normal, position)
    rows[:, 4:7] = radiance.T
    return rows


def light_tile(ctx: BitmaskContext, set_index: int, pixels: np.ndarray, out, slots=None, tile: int = 0) -> None:
    """AO, Direct and Indirect for one tile's pixels by visibility-bitmask slices (with
    ctx.records, Indirect's claims recorded as tile number `tile` instead).

    Both halves of a slice (+d and -d) are marched as rows of one array: they share the slice
    frame (v, e, gamma) and set disjoint bits (h > 0 and h < 0), so their masks are OR-ed at the end.
    """
    slots = pixels if slots is None else slots      # the columns of `out` the tile writes
    receivers = _receivers(ctx, pixels)
    slices = _slice_frames(ctx, receivers)
    march = _half_slices(ctx, receivers, slices)
    occluded, indirect = _march_half_slices(ctx, receivers, march, slots, tile)
    occluded = occluded[:slices.count] | occluded[slices.count:]
    if ctx.open_beyond_border:       # every sector whose far part the frame shows counts as taken
        beyond = _beyond_border(ctx, receivers, march)
        occluded |= np.invert(beyond[:slices.count] | beyond[slices.count:])
    _write_layers(ctx, out, slots, receivers, slices, occluded, indirect)


def _beyond_border(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices) -> np.ndarray:
    """(2N, T) uint32: the sectors of each half-slice whose directions leave the frame.

    Seen from the eye, a direction from the receiver vanishes at one point of the half-slice's
    screen line: at the receiver's own pixel for the direction straight away from the eye, further
    out the nearer the direction turns towards the eye, past the border beyond the view ray through
    the half-slice's last pixel inside the frame. The sectors between that ray and the eye's
    direction v are the ones whose far part no pixel shows: an occluder or sender there is beyond
    the frame (a near one is on screen, and the march has seen it). An orthographic camera's rays
    are parallel: every direction but the one straight away from the eye leaves the frame."""
    scale = np.float32(ANGLE_BINS / 4)
    shape = m.step_col.shape
    angle = np.empty(shape, np.float32)
    if ctx.frame.orthographic:       # each half's far end: the direction straight away from the eye
        far = np.repeat(np.uint8([SECTORS, 0]), shape[0] // 2)[:, None] * np.ones((1, shape[1]), np.uint8)
    else:
        # the ray through the border pixel: (col, row, 1) x w -> p_rel as w grows, the offset vanishing
        col = m.col0 + m.step_col * m.border_reach
        row = m.row0 + m.step_row * m.border_reach
        ray = (ctx.inverse[:, 0, None, None] * col + ctx.inverse[:, 1, None, None] * row
               + ctx.inverse[:, 2, None, None]).astype(np.float32)                 # (3, 2N, T)
        ray_v = np.einsum("cnt,ct->nt", ray, r.view)
        ray_e = np.einsum("cnt,cnt->nt", ray, m.e)
        far = _sector(ray_v, ray_e, np.abs(ray_e), m.table_base, scale, angle)
    along_view = np.zeros(shape, np.float32)        # x . e of the direction towards the eye
    eye = _sector(np.ones(shape, np.float32), along_view, along_view, m.table_base, scale, angle)
    low, high = np.minimum(eye, far).astype(np.intp), np.maximum(eye, far)
    low *= SECTORS + 1
    low += high
    return MASKS.take(low)


@dataclass(frozen=True, eq=False)
class _Receivers:
    """The tile's pixels as receivers: (T,) image coordinates, (3, T) camera-relative position,
    normal and unit view vector v (towards the eye), and their depth keys (camera units)."""

    cols: np.ndarray
    rows: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    view: np.ndarray
    key: np.ndarray

    @property
    def count(self) -> int:
        return self.cols.size


def _receivers(ctx: BitmaskContext, pixels: np.ndarray) -> _Receivers:
    """Gather the receivers from the padded G-buffer; an orthographic camera has one view vector
    and a key of 1 (its pixel footprint does not shrink with depth)."""
    fc = ctx.frame
    count = pixels.size
    rows, cols = np.divmod(pixels, fc.g.width)
    padded = (rows + 1) * fc.padded_width + cols + 1
    position = fc.g.position_pad.take(padded, axis=1)                 # (3, T) camera-relative
    normal = fc.g.normal_pad.take(padded, axis=1)
    if fc.orthographic:
        view = np.ascontiguousarray(np.broadcast_to(ctx.ortho_view[:, None], (3, count)))
        key = np.ones(count, np.float32)
    else:
        view = -position / np.maximum(np.sqrt(np.einsum("ct,ct->t", position, position)), _TINY)
        key = np.einsum("c,ct->t", fc.rows[2, :3], position) + fc.rows[2, 3]
    return _Receivers(cols=cols, rows=rows, position=position, normal=normal, view=view, key=key)


@dataclass(frozen=True, eq=False)
class _SliceFrames:
    """Each receiver's slices, (N, T) per slice: the screen direction d = (d_col, d_row), its world
    move (3, N, T), the unit e in the slice plane perpendicular to v along +d (3, N, T), the
    normal's table row gamma_bin, the slice weight |n_p| x (inner integral) and the step jitter."""

    d_col: np.ndarray
    d_row: np.ndarray
    world_dir: np.ndarray
    e: np.ndarray
    gamma_bin: np.ndarray
    weight: np.ndarray
    jitter: np.ndarray

    @property
    def count(self) -> int:
        return self.d_col.shape[0]


def _slice_frames(ctx: BitmaskContext, r: _Receivers) -> _SliceFrames:
    """The slice plane of each (pixel, slice direction) and the normal's angle gamma in it: the
    sector tables are indexed by gamma, and the slice's weight normalises the estimate (module doc)."""
    # per frame pixel: a context view around the frame shifts the grid, not the pattern
    origin_col, origin_row = (ctx.region[0], ctx.region[1]) if ctx.region else (0, 0)
    angles, jitter = ctx.slices.at(r.cols - origin_col, r.rows - origin_row)   # (N, T) each, per pixel
    d_col, d_row = np.cos(angles), np.sin(angles)
    world_dir = (d_col[None] * ctx.screen_x[:, None, None] + d_row[None] * ctx.screen_y[:, None, None])
    world_dir = world_dir.astype(np.float32)                       # (3, N, T)
    # e: unit vector in the slice plane, perpendicular to v, pointing along +d.
    along = np.einsum("cnt,ct->nt", world_dir, r.view)
    e = world_dir - along[None] * r.view[:, None, :]               # (3, N, T)
    e /= np.maximum(np.sqrt(np.einsum("cnt,cnt->nt", e, e)), _TINY)
    n_view = np.einsum("ct,ct->t", r.normal, r.view)              # n . v
    n_e = np.einsum("ct,cnt->nt", r.normal, e)                    # n . e
    gamma = np.clip(np.arctan2(n_e, n_view[None, :]), -_GAMMA_LIMIT, _GAMMA_LIMIT)
    gamma_bin = np.rint((gamma + _GAMMA_LIMIT) * ((GAMMA_BINS - 1) / (2 * _GAMMA_LIMIT))).astype(np.intp)
    weight = (np.sqrt(n_e * n_e + n_view[None, :] ** 2) * SLICE_INTEGRAL.take(gamma_bin)).astype(np.float32)
    return _SliceFrames(d_col=d_col, d_row=d_row, world_dir=world_dir, e=e, gamma_bin=gamma_bin, weight=weight,
                        jitter=jitter)


def _radius_in_pixels(ctx: BitmaskContext, key: np.ndarray):
    """(radius in pixels, shortest step) per receiver, (T,) float32 each.

    Steps are at least one pixel long, so that none reads the pixel itself; a radius under a
    pixel cannot be resolved at all: its steps stay on the pixel, which never occludes itself.
    The whole frame (radius 0) is an infinite radius, clamped to the frame's border later."""
    if ctx.radius_scene > 0:
        radius_px = (ctx.radius_scene * ctx.pixels_per_unit / np.maximum(key, _TINY)).astype(np.float32)
    else:
        radius_px = np.full(key.size, np.inf, np.float32)
    resolvable = radius_px >= 1
    radius_px *= resolvable
    return radius_px, resolvable.astype(np.float32)


@dataclass(frozen=True, eq=False)
class _HalfSlices:
    """The march of a tile's half-slices, (2N, T) rows: 0..N-1 march +d, N..2N-1 march -d.

    step_col/row: the screen step; col0/row0: the receiver's padded pixel centre; radius_half:
    how far (pixels) the steps spread, reach: how far they may go, border_reach: the last pixel
    inside the frame; table_base: the row of the sector table (gamma); lin_v, lin_e, lin_n:
    x . v, x . e, x . n of a sample as linear functions of its pixel and key (_linear_coefficients);
    outward: the halves' world steps, only when the march continues past the border."""

    e: np.ndarray                    # (3, 2N, T)
    table_base: np.ndarray
    step_col: np.ndarray
    step_row: np.ndarray
    col0: np.ndarray                 # (T,)
    row0: np.ndarray
    reach: np.ndarray
    radius_half: np.ndarray
    border_reach: np.ndarray
    min_step: np.ndarray             # (T,)
    context_start: np.ndarray | None   # with a context view: where its steps start (the frame's edge)
    context_span: np.ndarray | None    # and how far on they spread
    jitter: np.ndarray
    weight: np.ndarray
    lin_v: tuple
    lin_e: tuple
    lin_n: tuple
    outward: np.ndarray | None


def _both(a):
    """a for both halves of each slice: (..., N, T) -> (..., 2N, T)."""
    return np.concatenate([a, a], axis=-2)


def _half_slices(ctx: BitmaskContext, r: _Receivers, s: _SliceFrames) -> _HalfSlices:
    """Everything the march's steps read, set up once per tile.

    How far each half-slice can step before it leaves the padded image (its border pixels are
    background) is its reach: stepping is clamped there instead of clamping every coordinate. The
    radius in pixels is clamped to the reach before the steps are spaced: steps past the image
    would all read its border (background), so a radius wider than the screen would find nothing
    at all instead of the surfaces the screen holds."""
    fc = ctx.frame
    e2 = _both(s.e)
    step_col = np.concatenate([s.d_col, -s.d_col]).astype(np.float32)   # (2N, T): +d, then -d
    step_row = np.concatenate([s.d_row, -s.d_row]).astype(np.float32)
    col0 = (r.cols + 1.5).astype(np.float32)
    row0 = (r.rows + 1.5).astype(np.float32)
    reach = np.minimum(_reach(col0, step_col, float(fc.max_col) + 0.999),
                       _reach(row0, step_row, float(fc.max_row) + 0.999)).astype(np.float32)
    radius_px, min_step = _radius_in_pixels(ctx, r.key)
    radius_half = np.minimum(radius_px[None, :], reach)
    context_start = context_span = None
    if ctx.region is not None:
        # the frame's own steps spread to the frame's edge (its padding ring, as without context),
        # the context's from there to the context's edge
        first_col, first_row, cols, rows = ctx.region
        frame_reach = np.minimum(_reach(col0 - first_col, step_col, cols + 1.999),
                                 _reach(row0 - first_row, step_row, rows + 1.999)).astype(np.float32)
        # a context cell itself (a receiver of the pre-passes, whose light it sends on) spreads its
        # own steps over its whole reach, as a frame without context would: its context steps then
        # re-read the reach's end, and find nothing more
        inside = ((r.cols >= first_col) & (r.cols < first_col + cols)
                  & (r.rows >= first_row) & (r.rows < first_row + rows))[None, :]
        context_start = np.where(inside, np.minimum(radius_px[None, :], frame_reach), radius_half)
        context_span = np.maximum(radius_half - context_start, 0)
        radius_half = context_start
    border_reach = np.minimum(_reach(col0 - 1.001, step_col, float(fc.max_col) - 1.002),
                              _reach(row0 - 1.001, step_row, float(fc.max_row) - 1.002)).astype(np.float32)
    # p . v, p . e, p . n, so that x . axis = s . axis - p . axis needs no per-step subtraction
    p_view = np.einsum("ct,ct->t", r.position, r.view)
    p_e = np.einsum("ct,cnt->nt", r.position, e2)
    p_n = np.einsum("ct,ct->t", r.position, r.normal)
    return _HalfSlices(
        e=e2, table_base=_both((s.gamma_bin * (ANGLE_BINS + 1) + ANGLE_BINS // 2).astype(np.float32) + np.float32(0.5)),
        step_col=step_col, step_row=step_row, col0=col0, row0=row0, reach=reach,
        radius_half=radius_half, border_reach=border_reach, min_step=min_step,
        context_start=context_start, context_span=context_span,
        jitter=_both(s.jitter.astype(np.float32)), weight=_both(s.weight),
        lin_v=_linear_coefficients(ctx, r.view, p_view), lin_e=_linear_coefficients(ctx, e2, p_e),
        lin_n=_linear_coefficients(ctx, r.normal, p_n),
        # reaching the whole frame, the surface seen at the border continues past it: _continuation_boundary
        outward=np.concatenate([s.world_dir, -s.world_dir], axis=1) if ctx.continue_past_border else None)


class _StepBuffers:
    """Scratch arrays for one step of the march, (2N, T) each, reused by every step; and the last
    step's sample (its pixel and front), which _connect carries into the next."""

    def __init__(self, shape):
        for name in ("distance", "fraction", "col", "row", "xv", "xe", "xn", "tmp", "angle", "xe_abs", "xv_back"):
            setattr(self, name, np.empty(shape, np.float32))
        self.pix = np.empty(shape, np.intp)
        self.pix_col = np.empty(shape, np.intp)
        # the last sample (_connect): its front's sector and its pixel (before the first: padding,
        # which is background)
        self.front1 = np.zeros(shape, BOUNDARY.dtype)
        self.pix1 = np.zeros(shape, np.intp)
        self.above = np.empty(shape, bool)


def _march_half_slices(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices, slots=None, tile: int = 0):
    """March every half-slice from near to far, claiming sectors: (occluded bits (2N, T) uint32,
    gathered Indirect (3, T) or None). A sector's sender is the nearest sample that covers it.
    With ctx.records, the claims are recorded (receiver: its column `slots` in the output).

    With the continuation past the border, one more step after the last reads the last pixel
    inside the frame and continues its surface flat past the border."""
    shape = m.step_col.shape
    buffers = _StepBuffers(shape)
    occluded = np.zeros(shape, np.uint32)
    indirect = np.zeros((3, r.count), np.float32) if ctx.frame.do_indirect and ctx.records is None else None
    claims = [] if ctx.records is not None else None
    position_rows = np.ascontiguousarray(r.position.T)                # (T, 3) for the senders' plane test
    infinite_back = None
    if ctx.thickness_scene <= 0:   # the back of every sample is the end of its half of the slice
        n_slices = shape[0] // 2
        infinite_back = np.repeat(np.uint8([SECTORS, 0]), n_slices)[:, None] * np.ones((1, r.count), np.uint8)
    first = 0
    if ctx.compiled:                 # the same steps compiled (compiled_march.py): the same bits
        from . import compiled_march

        compiled_claims = compiled_march.march(ctx, r, m, occluded, indirect)
        if compiled_claims is not None and compiled_claims[0].size:
            claims.append(compiled_claims)
        first = ctx.steps + ctx.context_steps
    for step in range(first, ctx.steps + ctx.context_steps + ctx.continue_past_border):
        border = step == ctx.steps + ctx.context_steps
        _step_distance(ctx, m, step, border, buffers)
        pix, key_s = _gather_sample(ctx, m, buffers)
        bits = _covered_sectors(ctx, r, m, buffers, pix, key_s, border, infinite_back)
        new = np.bitwise_and(bits, np.invert(occluded), out=bits)    # sectors no nearer sample had
        occluded |= new
        if indirect is not None:
            _add_senders(ctx, indirect, new, pix, position_rows, m.weight, r.count)
        elif claims is not None:
            _claim(claims, new, pix, m.weight, r.count)
    if claims:
        ctx.records.store(tile, *(np.concatenate(part) for part in zip(*claims)), slots)
    return occluded, indirect


def _step_distance(ctx: BitmaskContext, m: _HalfSlices, step: int, border: bool, b: _StepBuffers) -> None:
    """b.distance: how far (pixels) step `step` lies along each half-slice. Step t covers
    ((t + u) / steps) ** STEP_EXPONENT of the radius, u the slice's jitter, at least one pixel and
    no further than the reach; the border step reads the last pixel inside the frame."""
    if border:
        np.copyto(b.distance, m.border_reach)
        return
    if step >= ctx.steps:            # into the context view: from the frame's edge to the context's
        np.add(m.jitter, np.float32(step - ctx.steps), out=b.fraction)
        b.fraction *= np.float32(1.0 / ctx.context_steps)
        np.multiply(b.fraction, m.context_span, out=b.distance)
        b.distance += m.context_start
        np.maximum(b.distance, m.min_step, out=b.distance)
        np.minimum(b.distance, m.reach, out=b.distance)
        return
    np.add(m.jitter, np.float32(step), out=b.fraction)
    b.fraction *= np.float32(1.0 / ctx.steps)
    if STEP_EXPONENT != 1.0:
        np.power(b.fraction, np.float32(STEP_EXPONENT), out=b.fraction)
    np.maximum(np.multiply(b.fraction, m.radius_half, out=b.distance), m.min_step, out=b.distance)
    np.minimum(b.distance, m.reach, out=b.distance)


def _gather_sample(ctx: BitmaskContext, m: _HalfSlices, b: _StepBuffers):
    """(padded pixel index, depth key) of each step's sample, with b.xv, b.xe, b.xn set to its
    x . v, x . e, x . n (x = sample - receiver, scene units).

    x . axis for x = s - p, s rebuilt from (pixel centre, key): linear in the centre's (col, row),
    times the key for a perspective camera, plus the key for an orthographic one."""
    np.multiply(m.step_col, b.distance, out=b.col)
    b.col += m.col0
    np.multiply(m.step_row, b.distance, out=b.row)
    b.row += m.row0
    colf = np.floor(b.col, out=b.col)
    rowf = np.floor(b.row, out=b.row)
    # The gathered pixel's index in integers: a float32 index is exact only below 2^24
    # padded pixels (an 8K frame has more).
    np.copyto(b.pix, rowf, casting="unsafe")
    b.pix *= ctx.frame.padded_width
    np.copyto(b.pix_col, colf, casting="unsafe")
    b.pix += b.pix_col
    key_s = ctx.key.take(b.pix)
    for target, (l0, l1, l2, const) in ((b.xv, m.lin_v), (b.xe, m.lin_e), (b.xn, m.lin_n)):
        np.multiply(colf, l0, out=target)
        target += np.multiply(rowf, l1, out=b.tmp)
        target += l2
        if ctx.frame.orthographic:
            target += np.multiply(key_s, const[1], out=b.tmp)
        else:
            target *= key_s
        target -= const[0]
    return b.pix, key_s


def _covered_sectors(ctx: BitmaskContext, r: _Receivers, m: _HalfSlices, b: _StepBuffers, pix, key_s,
                     border: bool, infinite_back):
    """The sectors (uint32 bits, (2N, T)) each sample covers: from its front (the surface point)
    to its back (the same point `thickness_scene` further from the camera, the end of the
    half-slice when infinitely thick, or the border surface's continuation).

    Nothing at or below the tangent plane occludes (the slice coordinates drop the part of the
    sample off the slice plane, which could lift a coplanar neighbour above it; the tolerance
    covers float32 rounding in the rebuilt position, relative to its depth)."""
    fc = ctx.frame
    scale = np.float32(ANGLE_BINS / 4)
    abs_xe = np.abs(b.xe, out=b.xe_abs)          # front and back share it
    front = _sector(b.xv, b.xe, abs_xe, m.table_base, scale, b.angle)
    if border:
        back = _continuation_boundary(ctx, fc.g.position_pad.take(pix, axis=1), fc.g.normal_pad.take(pix, axis=1),
                                      m.outward, r.view, m.e, m.table_base, scale, front, b.xv, b.xe)
    elif infinite_back is not None:
        back = infinite_back
    else:
        np.subtract(b.xv, np.float32(ctx.thickness_scene), out=b.xv_back)
        back = _sector(b.xv_back, b.xe, abs_xe, m.table_base, scale, b.angle)
    # The plane test cannot be finer than the input positions themselves (float32 far from the
    # origin, half floats passed in as such): their rounding, in scene units, is a floor under it.
    np.multiply(key_s, ctx.plane_tolerance_camera, out=b.tmp)
    b.tmp += np.float32(fc.g.plane_floor)
    above = np.greater(b.xn, b.tmp, out=b.above)
    low, high = np.minimum(front, back), np.maximum(front, back)
    if ctx.connect and not border:
        _connect(ctx, b, pix, key_s, front, low, high, above)
    lo = low.astype(np.intp)
    lo *= SECTORS + 1
    lo += high
    bits = MASKS.take(lo)
    bits *= above
    return bits


def _connect(ctx: BitmaskContext, b: _StepBuffers, pix, key_s, front, low, high, above) -> None:
    """Widen [low, high] to the last sample's front where the surface runs on between the last
    sample and this one: where a slab of fixed thickness leaves gaps (a facade or a floor seen at a
    grazing angle, whose samples lie far apart in depth; the corner where a street meets a facade).
    Then this step's sample becomes the last one.

    On a plane, f = 1 / key (the key itself for an orthographic camera) is affine in the pixel's
    (col, row), so each sample's tangent plane (ctx.plane_slope) gives f along the screen segment
    between the two pixels. The difference of the two planes' f (this one's less the last one's)
    is affine too: at the last pixel it is this plane's miss of the last f, at this pixel minus the
    last plane's miss of this f. The planes meet on the segment (a crease: the two sides of a
    corner) when the two ends differ in sign; it is one plane when both are ~0, so their product
    may exceed 0 by (CONNECT_TOLERANCE x the change of f between the samples, and a float32
    floor, and the input positions' own rounding)^2, all relative to f. Only samples whose range
    does not already reach the last front, and that lie above the receiver's tangent plane
    (`above`: the others cover nothing), are tested. Background samples are NaN: never one
    surface.

    What the two samples do not show stays a guess: a floor sample before a rail floating above
    the floor and one on the rail's face meet in a crease between them, so the gap under the rail
    is closed where no step falls in it (thickness says what lies behind a surface, not under)."""
    gap = np.flatnonzero(((b.front1 < low) | (b.front1 > high)) & above)
    if gap.size:
        # this sample's pixel and the last one's side by side, (2, k): one call per step for both
        # (a few thousand samples a tile, where each numpy call's own cost is most of its time)
        pixels = np.stack([pix.ravel().take(gap), b.pix1.ravel().take(gap)])
        f = np.stack([key_s.ravel().take(gap), ctx.key.take(pixels[1])])
        # the keys' own rounding (the input positions', in camera units) in f
        rounding = np.float32(ctx.frame.g.plane_floor * ctx.frame.camera_scale)
        if not ctx.frame.orthographic:
            f = np.reciprocal(f)
            rounding = rounding * f[1] * f[1]
        rows, cols = np.divmod(pixels, ctx.frame.padded_width)
        dcol = (cols[1] - cols[0]).astype(np.float32)                 # this pixel -> the last one
        drow = (rows[1] - rows[0]).astype(np.float32)
        if ctx.plane_slope is not None:
            slopes = ctx.plane_slope.take(pixels, axis=1)                 # (2, 2, k): d/dcol, d/drow
        else:
            slopes = _plane_slopes(ctx.frame, ctx.inverse, ctx.offset, pixels.ravel()).reshape(2, 2, -1)
        df = f[0] - f[1]
        # (here, last): each plane's miss of the other sample's f
        miss = slopes[0] * dcol + slopes[1] * drow + df
        scale = np.abs(f[1])
        tolerance = np.abs(df) * CONNECT_TOLERANCE + scale * CONNECT_FLOOR + rounding
        # relative to f: no under- or overflow (the march ignores the divisions by a zero f)
        miss /= scale
        tolerance /= scale
        joined = gap[miss[0] * miss[1] <= tolerance * tolerance]
        fronts = b.front1.ravel().take(joined)
        low.ravel()[joined] = np.minimum(low.ravel().take(joined), fronts)
        high.ravel()[joined] = np.maximum(high.ravel().take(joined), fronts)
    # this sample becomes the last: its pixel buffer is swapped in, not copied (the next step
    # writes the other one), and its fronts are a new array every step
    b.front1 = front
    b.pix1, b.pix = b.pix, b.pix1


def _write_layers(ctx: BitmaskContext, out, slots, r: _Receivers, s: _SliceFrames, occluded, indirect) -> None:
    """Weighted sums and their weight (see kernel.RawLayers): the layers are sums / weight, divided
    after the denoiser's blur. AO and a uniform world count the unset bits; a world map is looked
    up per group of sectors (_map_direct); Bounce scales the gathered light."""
    out.weight[0, slots] = s.weight.sum(axis=0)
    visible = (np.float32(SECTORS) - popcount(occluded)) * s.weight
    ao_sum = visible.sum(axis=0) * np.float32(1.0 / SECTORS)
    out.ao[0, slots] = ao_sum
    env = ctx.frame.environment
    if isinstance(env, OctahedralMap):
        out.direct[:, slots] = _map_direct(env, occluded, s.gamma_bin, r.view, s.e, s.weight)
    elif isinstance(env, UniformEnvironment) and not env.is_black:
        out.direct[:, slots] = env.color[:, None] * ao_sum[None, :]
    if indirect is not None:
        indirect *= np.float32(ctx.bounce / SECTORS)
        out.indirect[:, slots] = indirect


def _sector(xv, xe, abs_xe, table_base, scale, out):
    """The sector boundary (0..32) at the slice angle of (x . v, x . e): the table lookup every
    sample's front and back go through (abs_xe = |x . e|; out: a float32 scratch array)."""
    _pseudo_angle(xv, xe, abs_xe, out=out)
    out *= scale
    out += table_base
    return BOUNDARY.take(out.astype(np.intp), mode="clip")


def _continuation_boundary(ctx, border_position, border_normal, outward, view, e, table_base, scale,
                           front, front_v, front_e):
    """The sector where the surface seen at the frame's border, continued flat past the border,
    ends as seen from the receiver: its tangent plane meets the slice plane in a line, and the
    receiver's rays between the border sample and that line's far end hit the plane off screen
    (a wall running up out of the frame, a floor running under its bottom edge).

    The line's direction is n_border x (v x e). Which way along it lies *past* the border is the
    camera's question, not the receiver's: the way that turns the eye's ray to the border sample
    the same way as stepping outward on the screen (`outward`, the half's world step). A border
    surface facing away from the eye, a line along the eye's ray, or a sweep that would pass behind
    the receiver (not one range of sectors) gives no continuation: the front itself is returned."""
    slice_normal = _cross(view[:, None, :], e)                                 # (3, 2N, T)
    line = _cross(border_normal, slice_normal)
    if ctx.frame.orthographic:
        ray = np.broadcast_to(-ctx.ortho_view[:, None, None], line.shape)
    else:
        ray = border_position
    turn = np.einsum("cnt,cnt->nt", _cross(ray, line), _cross(ray, outward))
    facing = np.einsum("cnt,cnt->nt", border_normal, ray) < 0
    sign = np.sign(turn).astype(np.float32)
    line_v = np.einsum("cnt,ct->nt", line, view) * sign
    line_e = np.einsum("cnt,cnt->nt", line, e) * sign
    # the sweep from the border sample to the line's far end is under pi: one range of sectors
    # unless it passes the direction straight away from the camera (behind the receiver)
    sweep = np.abs(np.arctan2(line_e, line_v) - np.arctan2(front_e, front_v))
    usable = facing & (sign != 0) & (sweep < np.pi) & np.isfinite(sweep)
    angle = np.empty(line_v.shape, np.float32)
    usable_e = np.where(usable, line_e, 0.0).astype(np.float32)
    boundary = _sector(np.where(usable, line_v, 1.0).astype(np.float32), usable_e, np.abs(usable_e),
                       table_base, scale, angle)
    return np.where(usable, boundary, front)


def _cross(a, b):
    """np.cross(a, b, axis=0) for (3, ...) arrays, the same products and differences without its
    copies to and from a last axis of 3 (a third of the border step's time)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _reach(start, direction, limit):
    """Largest t >= 0 with 0 <= start + t direction <= limit (inf along a zero direction)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(direction > 0, (limit - start) / direction, np.where(direction < 0, -start / direction, np.inf))
    return np.maximum(t, 0)


def _linear_coefficients(ctx, axis, p_axis):
    """(l0, l1, l2, (const, key factor)) with x . axis = (l0 col + l1 row + l2) key - const
    (perspective) or l0 col + l1 row + l2 + key factor x key - const (orthographic), where
    (col, row) is the floor of the padded pixel coordinate.

    p_rel = inverse @ (q - m) with q = (c w, r w, w) (or (c, r, depth) for an orthographic
    camera) and c = col + 0.5 at the centre of padded pixel col (the rows include the padding)."""
    inverse = ctx.inverse.astype(np.float32)
    coeff = np.einsum("ci,c...->i...", inverse, axis)                      # inverse^T axis: (3, ...)
    offset_dot = np.einsum("c,c...->...", ctx.offset.astype(np.float32), axis)
    l0, l1, l2 = coeff[0], coeff[1], coeff[2]
    if ctx.frame.orthographic:
        base = 0.5 * (l0 + l1)
        return l0, l1, base, (p_axis + offset_dot, l2)
    return l0, l1, l2 + 0.5 * (l0 + l1), (p_axis + offset_dot, None)


def _add_senders(ctx, indirect, new, pix, position_rows, slice_weight, count):
    """Light from the samples that claimed sectors: L_sender x new bits x slice weight, where
    L_sender is what a sender facing the receiver (receiver above its plane) sends, and for one
    seen from behind its hidden side's estimate (module doc, hidden_side_factor)."""
    hits = np.flatnonzero(new != 0)                  # on booleans: 2.6x faster than on the bits
    if not hits.size:
        return
    pixel_of = hits % count
    sender_pixels = pix.ravel().take(hits)
    if ctx.senders is None:                                             # few receivers: gather per hit
        rows = _sender_rows_at(ctx.frame.g, sender_pixels)
    else:
        rows = ctx.senders.take(sender_pixels, axis=0)                  # (K, 8)
    receiver = position_rows.take(pixel_of, axis=0)                    # (K, 3)
    facing = np.einsum("ki,ki->k", rows[:, 0:3], receiver) > rows[:, 3]
    sent = rows[:, 4:7]
    if not facing.all() and HIDDEN_SIDE != "visible":
        behind = np.flatnonzero(~facing)
        if HIDDEN_SIDE == "black":
            sent[behind] = 0.0
        else:
            sent[behind] *= hidden_side_factor(ctx.lighting_fit, ctx.frame.g.position_pad, rows[behind, 0:3],
                                               receiver[behind], sender_pixels.take(behind))[:, None]
    weight = popcount(new.ravel().take(hits))
    weight *= slice_weight.ravel().take(hits)
    for c in range(3):
        indirect[c] += np.bincount(pixel_of, weights=sent[:, c] * weight, minlength=count).astype(np.float32)


def _claim(claims: list, new, pix, slice_weight, count) -> None:
    """Record the samples that claimed sectors this step: (tile column of the receiver, sender's
    padded pixel, bits x slice weight), what _add_senders multiplies by the sender's light."""
    hits = np.flatnonzero(new != 0)
    if not hits.size:
        return
    weight = popcount(new.ravel().take(hits))
    weight *= slice_weight.ravel().take(hits)
    claims.append((hits % count, pix.ravel().take(hits), weight))


def hidden_side_factor(fit, position_pad, visible_normal, receiver, sender_pixels) -> np.ndarray:
    """(K,) float32: fit(towards the receiver) / fit(visible normal), clipped to [0, 1], for the
    hidden sides of K senders seen from behind (module doc); `receiver` (K, 3) camera-relative,
    fit: lighting_fit's."""
    return fitted_ratio(fit, visible_normal, towards_receivers(receiver, position_pad.take(sender_pixels, axis=1).T))


def towards_receivers(receiver, sender_position) -> np.ndarray:
    """(K, 3) float32 unit vectors from each sender to its receiver, both (K, 3): hidden_side_factor's
    geometry, which no fit changes (the bounces' transport keeps it). Sums written out, not einsum
    (twice as long over (K, 3) rows), in the same order."""
    towards = receiver - sender_position
    length = towards[:, 0] * towards[:, 0]
    length += towards[:, 1] * towards[:, 1]
    length += towards[:, 2] * towards[:, 2]
    towards /= np.maximum(np.sqrt(length), _TINY)[:, None]
    return towards


def fitted_ratio(fit, visible_normal, towards) -> np.ndarray:
    """(K,) float32: fit(towards) / fit(visible normal), clipped to [0, 1] (hidden_side_factor)."""
    c0, c = fit[0], fit[1:]
    seen = c0 + (visible_normal[:, 0] * c[0] + visible_normal[:, 1] * c[1] + visible_normal[:, 2] * c[2])
    hidden = c0 + (towards[:, 0] * c[0] + towards[:, 1] * c[1] + towards[:, 2] * c[2])
    return np.clip(hidden / np.maximum(seen, _TINY), 0.0, 1.0).astype(np.float32)


def _map_direct(env, occluded, gamma_bin, view, e, slice_weight):
    """sum over slices and sector groups of L_in(group centre) x visible fraction x slice weight
    (a weighted sum, like the other layers: divided by the weight later)."""
    per_group = SECTORS // ENV_GROUPS
    total = np.zeros((3, occluded.shape[1]), np.float32)
    group_mask = np.uint32((1 << per_group) - 1)
    for group in range(ENV_GROUPS):
        h = GROUP_ANGLES[:, group].take(gamma_bin)                 # (N, T)
        direction = np.cos(h)[None] * view[:, None, :] + np.sin(h)[None] * e   # (3, N, T)
        radiance = env.lookup(*(d.ravel() for d in direction)).reshape(3, *h.shape)
        hidden = popcount((occluded >> np.uint32(group * per_group)) & group_mask)
        visible = (np.float32(per_group) - hidden) * slice_weight * np.float32(1.0 / SECTORS)
        total += np.einsum("cnt,nt->ct", radiance, visible)
    return total
