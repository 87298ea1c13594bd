"""The one entry point: passes and settings in, SSDO layers out."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .denoise import atrous, geometry_aware_blur
from .environment import EquirectEnvironment, UniformEnvironment
from .errors import SSDOInputError
from .gbuffer import prepare_gbuffer
from .kernel import estimate, normalise
from .resolution import downsample, low_resolution_camera, trace_factor, upsample
from .sampling import make_pattern
from .settings import SSDOSettings

# The world-bounce pre-pass marches this many times fewer steps (see _estimate_with_world_bounce).
FIRST_PASS_STEP_DIVISOR = 4
# Pixels the upsampler cannot fill are traced at full resolution with at least this many slices.
UNRESOLVED_SLICES = 16


@dataclass
class SSDOResult:
    """Layers shaped (H, W, 3) / (H, W), float32, row 0 at the top, always finite.

    direct, indirect: light before albedo (multiply by Diffuse Color, as Blender's passes);
    ao: cosine-weighted visibility in [0, 1] (1 on background).
    stats: what was computed and skipped, and seconds per stage.
    """

    direct: np.ndarray
    indirect: np.ndarray
    ao: np.ndarray
    stats: dict = field(default_factory=dict)


def compute_ssdo(position, normal, camera: Camera, radiance=None, mask=None,
                 environment=None, settings: SSDOSettings | None = None,
                 progress=None, albedo=None) -> SSDOResult:
    """Screen-space directional occlusion and one diffuse bounce from render passes.

    position, normal: (H, W, 3) world-space passes (Blender's Position and Normal).
    camera: the render camera (`Camera`), matching the passes' resolution.
    radiance: (H, W, 3) direct light leaving each pixel (the bounce's sender radiance), e.g.
        Diffuse Direct * Diffuse Color + Emission; None switches the indirect term off.
    mask: (H, W) bool, true on geometry; without it, pixels with zero/NaN normals are background.
    environment: `UniformEnvironment`, `EquirectEnvironment`, an RGB triple, or None (white sky).
    progress: optional callable taking a fraction in [0, 1].
    albedo: (H, W, 3) Diffuse Color. When given, senders also pass on the world light that
        SSDO finds on them (Direct x albedo), so that a scene lit only by its sky still bounces;
        this costs a second estimator pass. Use it when `radiance` holds lamp light only.

    The light is traced on the grid `settings.resolution` asks for (resolution.py), denoised
    there (pattern blur, then `settings.smoothing` a-trous levels) and brought back to full size.
    """
    settings = (settings or SSDOSettings()).validated()
    if not isinstance(camera, Camera):
        raise SSDOInputError("a camera is required (a Camera, e.g. from Camera.from_json)")
    environment = _as_environment(environment)
    timings = {}

    start = time.perf_counter()
    prepared_env = environment.prepared(map_lookups(settings))
    world_bounce = albedo is not None and settings.bounce > 0 and not prepared_env.is_black
    if world_bounce and radiance is None:
        radiance = np.zeros(np.shape(position)[:2] + (3,), np.float32)
    workers = settings.worker_count
    full = prepare_gbuffer(position, normal, camera, radiance=radiance, mask=mask, workers=workers)
    if world_bounce:
        albedo = _albedo_planes(albedo, (full.height, full.width))
    factor = trace_factor(settings.resolution, full.height)
    if factor > 1:
        gbuffer, traced_camera = downsample(full, factor, workers), low_resolution_camera(camera, factor)
    else:
        gbuffer, traced_camera = full, camera
    pattern = make_pattern(settings.samples, settings.pattern_size, settings.seed,
                           cosine_weighted=settings.mode == "marched")
    timings["prepare"] = time.perf_counter() - start

    start = time.perf_counter()
    if world_bounce:
        small_albedo = albedo[:, ::factor, ::factor] if factor > 1 else albedo
        raw = _estimate_with_world_bounce(gbuffer, traced_camera, pattern, settings, prepared_env,
                                          small_albedo, progress)
    else:
        raw = estimate(gbuffer, traced_camera, pattern, settings, prepared_env, progress=progress)
    timings["estimate"] = time.perf_counter() - start

    layers = raw.planes.reshape(raw.planes.shape[0], gbuffer.height, gbuffer.width)
    del raw
    if settings.denoise and gbuffer.valid.any():
        start = time.perf_counter()
        normals = gbuffer.unpadded(gbuffer.normal_pad)
        layers = geometry_aware_blur(layers, normals, gbuffer.depth, gbuffer.valid, settings.pattern_size, workers)
        if settings.smoothing:
            layers = atrous(layers, normals, gbuffer.unpadded(gbuffer.position_pad), gbuffer.scene_depth(),
                            gbuffer.valid, settings.smoothing, workers)
        timings["denoise"] = time.perf_counter() - start
    layers = normalise(layers)
    full_resolution_pixels = 0
    if factor > 1:
        start = time.perf_counter()
        layers, unresolved = upsample(layers, gbuffer, full, factor, workers)
        full_resolution_pixels = int(unresolved.sum())
        if full_resolution_pixels:
            _trace_unresolved(layers, unresolved, full, camera, pattern, settings, prepared_env,
                              albedo if world_bounce else None)
        timings["upsample"] = time.perf_counter() - start
    height, width = full.height, full.width
    geometry_pixels = int(full.valid.sum())
    del gbuffer, full  # the largest buffers; free them before the output copies
    non_finite = _repair_non_finite(layers)

    stats = {
        "pixels": width * height,
        "geometry_pixels": geometry_pixels,
        "samples": settings.samples,
        "resolution": factor,
        "full_resolution_pixels": full_resolution_pixels,
        "indirect": settings.bounce > 0 and radiance is not None,
        "world_bounce": world_bounce,
        "environment": "black" if prepared_env.is_black else type(prepared_env).__name__,
        "non_finite_repaired": non_finite,
        "seconds": timings,
    }
    return SSDOResult(direct=np.ascontiguousarray(np.moveaxis(layers[1:4], 0, -1)),
                      indirect=np.ascontiguousarray(np.moveaxis(layers[4:7], 0, -1)),
                      ao=np.ascontiguousarray(layers[0]), stats=stats)


def map_lookups(settings: SSDOSettings) -> int:
    """How many world-map lookups share a receiver's hemisphere, so the map is prefiltered to
    what one lookup stands for. Classic and Marched: one per direction. Bitmask: one per group of
    sectors of each slice, and the denoiser's blur joins the slices of every interleaved set, so
    one lookup stands for 1 / (slices x groups x sets) of the hemisphere (at the default 1 slice,
    1/64, where prefiltering to one slice blurred the map over the whole hemisphere)."""
    if settings.mode != "bitmask":
        return settings.samples
    from .bitmask import ENV_GROUPS

    sets = settings.pattern_size ** 2 if settings.denoise else 1
    return settings.samples * ENV_GROUPS * sets


def _estimate_with_world_bounce(gbuffer, camera, pattern, settings, environment, albedo, progress):
    """Two estimator passes: the world light on every pixel first, then everything, with senders
    passing on lamp + world light.

    The first pass only feeds the bounce (a second-order term), so the marching modes run it with
    a quarter of the steps; the output's Direct and AO come from the full second pass.
    Measured on the benchmark's sky-lit scenes (Bitmask, 32 steps, 320x240): 15-25% less kernel
    time for a final error 0.0646 -> 0.0662 (outdoor) and 0.0232 -> 0.0234 (object)."""
    first_settings = settings.with_(bounce=0.0)
    if settings.mode != "classic":
        first_settings = first_settings.with_(steps=max(1, settings.steps // FIRST_PASS_STEP_DIVISOR))
    first_share = 0.2 if settings.mode != "classic" else 0.5
    head = (lambda f: progress(first_share * f)) if progress else None
    first = estimate(gbuffer, camera, pattern, first_settings, environment, progress=head)
    senders = gbuffer.unpadded(gbuffer.radiance_pad)
    world_light = normalise(first.planes)[1:4]
    senders += world_light.reshape(3, gbuffer.height, gbuffer.width) * albedo
    del first
    rest = (lambda f: progress(first_share + (1 - first_share) * f)) if progress else None
    return estimate(gbuffer, camera, pattern, settings, environment, progress=rest)


def _trace_unresolved(layers, unresolved, full, camera, pattern, settings, environment, albedo):
    """Trace at full resolution the pixels the upsampler could not fill (surfaces thinner than a
    traced block), in place. With albedo (screen-space world light), senders pass on the world
    light the upsampled Direct found on them, as the traced grid's pre-pass did."""
    if albedo is not None and full.radiance_pad is not None:
        full.unpadded(full.radiance_pad)[:] += layers[1:4] * albedo
    # A few pixels: trace them with more slices, so that they are not noisier than the filtered rest.
    settings = settings.with_(samples=max(settings.samples, UNRESOLVED_SLICES))
    pattern = make_pattern(settings.samples, settings.pattern_size, settings.seed,
                           cosine_weighted=settings.mode == "marched")
    raw = estimate(full, camera, pattern, settings, environment, visit=unresolved)
    traced = normalise(raw.planes)
    flat = np.flatnonzero(unresolved)
    layers.reshape(layers.shape[0], -1)[:, flat] = traced[:, flat]


def _albedo_planes(albedo, shape) -> np.ndarray:
    """Diffuse Color as finite, non-negative (3, H, W) planes; checked before any work is done."""
    albedo = np.asarray(albedo, np.float32)
    if albedo.shape != tuple(shape) + (3,):
        raise SSDOInputError(f"the albedo pass must be shaped ({shape[0]}, {shape[1]}, 3), got {albedo.shape}")
    return np.moveaxis(np.where(np.isfinite(albedo), np.maximum(albedo, 0), 0), -1, 0)


def _repair_non_finite(layers: np.ndarray) -> int:
    """Count and zero NaN/inf, band by band. A bug if it ever finds any; it never reaches the user."""
    count = 0
    flat = layers.reshape(-1)
    for start in range(0, flat.size, 1 << 20):
        chunk = flat[start:start + (1 << 20)]
        bad = ~np.isfinite(chunk)
        if bad.any():
            count += int(bad.sum())
            chunk[bad] = 0.0
    return count


def _as_environment(environment):
    if environment is None:
        return UniformEnvironment((1.0, 1.0, 1.0))
    if isinstance(environment, (UniformEnvironment, EquirectEnvironment)):
        return environment
    array = np.asarray(environment)
    if array.ndim == 3:
        return EquirectEnvironment(array)
    return UniformEnvironment(array)
