"""The one entry point: passes and settings in, SSDO layers out."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..base.memory import zeros
from ..base.parallel import over_row_bands
from ..config.settings import SSDOSettings
from ..errors import SSDOInputError
from ..estimators import compiled_steps
from ..estimators.denoise import atrous, geometry_aware_blur
from ..estimators.gbuffer import check_passes, prepare_gbuffer
from ..estimators.kernel import estimate, normalise
from ..estimators.resolution import downsample, low_resolution_camera, trace_factor, upsample
from ..estimators.sampling import make_pattern
from ..scene.camera import Camera
from ..scene.context import ContextView, border_of, extended_grid, frame_region
from ..scene.environment import EquirectEnvironment, UniformEnvironment
from .bounces import estimate_with_transport
from .previous_frame import PREVIOUS_FRAME, FrameInputs
from .result import SKIP_AO, SKIP_NO_GEOMETRY, SKIP_NO_LIGHT, SSDOResult

# The pre-passes march this many times fewer steps (see _estimate_with_pre_passes).
FIRST_PASS_STEP_DIVISOR = 4
# Pixels the upsampler cannot fill are traced at full resolution with at least this many slices.
UNRESOLVED_SLICES = 16
# The filter runs on threads on a traced grid smaller than this, on forked workers above: forking
# workers for its 4 passes costs more than they save there. Measured with 2 workers (interleaved,
# medians): 1920x1080 (a 480x270 grid) filtered in 0.165 s on 2 processes, 0.087 s on 1;
# 3840x2160 (960x540) 0.26 s on 2, 0.36 on 1.
PARALLEL_FILTER_PIXELS = 1 << 18


def compute_ssdo(position, normal, camera: Camera, radiance=None, mask=None,
                 environment=None, settings: SSDOSettings | None = None,
                 progress=None, albedo=None, ao: bool = True, reuse: bool = False,
                 context: ContextView | None = None) -> SSDOResult:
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

    ao: whether the AO layer is wanted. When not, it is neither filtered nor upsampled and is
        returned as ones (float32, like the others), and a frame with no other light to find is
        not traced at all.
    context: a context.ContextView, the frame's surroundings seen from the same camera centre
        (Bitmask mode): the slices march on into it past the frame's border, so occluders and
        senders the frame does not show count. Its camera must be the traced grid's widened
        (context.widened_camera of trace_camera(camera, settings)).
    reuse: for a sequence of frames (--frames, Apply on Render): a frame whose inputs are those
        of the previous reuse call's, byte for byte, gets its layers back (bit-identical) instead
        of being lit again (see _PreviousFrame). Off by default: one-off calls and benchmarks
        keep no state.

    The light is traced on the grid `settings.resolution` asks for (resolution.py), denoised
    there (pattern blur, then `settings.smoothing` a-trous levels) and brought back to full size.
    Work the frame does not need is skipped and named in stats["skipped"] (the SKIP_* strings).
    """
    settings = (settings or SSDOSettings()).validated()
    if not isinstance(camera, Camera):
        raise SSDOInputError("a camera is required (a Camera, e.g. from Camera.from_json)")
    environment = _as_environment(environment)
    start = time.perf_counter()
    if context is not None and settings.mode != "bitmask":
        raise SSDOInputError(f"a context view needs mode bitmask (mode {settings.mode} samples within a radius)")
    reuse = reuse and context is None          # a context view is no part of a still's fingerprint
    if reuse:
        inputs = FrameInputs(position, normal, radiance, mask, albedo, camera, settings, environment, ao)
        reused = PREVIOUS_FRAME.recall(inputs)
        if reused is not None:
            reused.stats["seconds"] = {"reuse": time.perf_counter() - start}
            if progress:
                progress(1.0)
            return reused
    result = _compute(position, normal, camera, radiance, mask, environment, settings, progress, albedo, ao,
                      start, context)
    if reuse:
        PREVIOUS_FRAME.remember(inputs, result)
    return result


def forget_previous_frame() -> None:
    """Drop the layers kept for a still (see compute_ssdo's reuse), e.g. when a scene is closed."""
    PREVIOUS_FRAME.clear()


@dataclass(eq=False)
class _Prepared:
    """A frame made ready to trace: the full-resolution G-buffer and the grid that is traced
    (the same one at full resolution), the world light, and whether senders pass it on."""

    full: object                     # gbuffer.GBuffer at the passes' resolution
    traced: object                   # gbuffer.GBuffer of the traced grid
    traced_camera: Camera
    factor: int                      # traced grid: one pixel in factor x factor
    pattern: object                  # sampling.SamplePattern
    environment: object              # the prepared world light
    world_bounce: bool               # senders pass on the world light SSDO finds (albedo given)
    albedo: np.ndarray | None        # (H, W, 3) as given, with a world bounce or more bounces
    radiance: np.ndarray | None      # the senders' radiance as the stats see it
    more_bounces: int = 0            # bounces past the first (settings.diffuse_bounces - 1, albedo given)
    context: object = None           # _Context, when a context view is given

    def albedo_planes(self, step: int) -> np.ndarray:
        """(3, H', W') Diffuse Color of every step-th row and column (the traced grid's at
        step = factor), made finite and non-negative there only."""
        return _finite_planes(self.albedo[::step, ::step] if step > 1 else self.albedo)


@dataclass(eq=False)
class _Context:
    """The traced grid inside its context view: the grid that is marched, its camera, the border
    (cells per side) and the frame's cells in it; albedo (3, H', W') with a world bounce."""

    grid: object
    camera: Camera
    border: tuple
    region: np.ndarray
    albedo: np.ndarray | None


def trace_camera(camera: Camera, settings: SSDOSettings) -> Camera:
    """The camera of the grid `settings` trace a frame seen by `camera` on (what a context view widens)."""
    factor = trace_factor(settings.validated().resolution, camera.height)
    return low_resolution_camera(camera, factor) if factor > 1 else camera


def _compute(position, normal, camera, radiance, mask, environment, settings, progress, albedo, ao, start,
             context=None):
    """Prepare, trace, denoise, upsample, stats: one frame's layers (compute_ssdo's work)."""
    timings = {}
    skipped = [] if ao else [SKIP_AO]
    marches_compiled = compiled_steps.active().compiled_marches
    check_passes(position, normal, camera, radiance, mask)
    prepared_env = environment.prepared(map_lookups(settings))
    world_bounce = albedo is not None and settings.bounce > 0 and not prepared_env.is_black
    if radiance is None and context is not None and context.radiance is not None:
        radiance = zeros(np.shape(position)[:2] + (3,))   # the context's senders still send
    senders = radiance if context is None or context.radiance is None else (radiance, context.radiance)
    untraced = _untraced_reason(senders, mask, settings, prepared_env, world_bounce, ao)
    if untraced:
        return _untraced(position, normal, radiance, mask, settings, skipped + [untraced], start)
    # more bounces need light to bounce: the senders' own, or the world's found on them
    more_bounces = settings.diffuse_bounces - 1 if albedo is not None and settings.bounce > 0 and (
        world_bounce or radiance is not None) else 0
    frame = _prepare(position, normal, camera, radiance, mask, settings, prepared_env, world_bounce, albedo,
                     more_bounces)
    if context is not None:
        frame.context = _prepare_context(context, frame, settings)
    timings["prepare"] = time.perf_counter() - start

    start = time.perf_counter()
    layers = _trace(frame, settings, progress)
    timings["estimate"] = time.perf_counter() - start
    # The rows that are filtered and upsampled: AO's (row 0) only when it is asked for.
    first = 0 if ao else 1
    if settings.denoise and frame.traced.valid.any():
        start = time.perf_counter()
        layers = _denoise(layers, frame.traced, settings, first)
        timings["denoise"] = time.perf_counter() - start
    layers = normalise(layers)[first:]
    full_resolution_pixels = 0
    if frame.factor > 1:
        start = time.perf_counter()
        layers, full_resolution_pixels = _upsample(layers, frame, camera, settings, first)
        timings["upsample"] = time.perf_counter() - start
    return _finished(layers, frame, settings, skipped, timings, full_resolution_pixels, first,
                     compiled_march=compiled_steps.active().compiled_marches > marches_compiled)


def _untraced_reason(radiance, mask, settings, prepared_env, world_bounce, ao) -> str | None:
    """The SKIP_* reason a frame needs no tracing at all, or None.

    Nothing but AO to find: no world light to add, and no sender holds light (the gbuffer keeps
    only finite positive radiance, so none > 0 here means none there: the traced run finds 0).
    radiance: the frame's senders, or (the frame's, the context view's)."""
    lit = lambda r: r is not None and bool(np.any(np.asarray(r) > 0))
    any_lit = any(lit(r) for r in radiance) if isinstance(radiance, tuple) else lit(radiance)
    no_light = prepared_env.is_black and not world_bounce and not (settings.bounce > 0 and any_lit)
    return SKIP_NO_LIGHT if no_light and not ao else \
        SKIP_NO_GEOMETRY if mask is not None and not np.any(mask) else None


def _prepare(position, normal, camera, radiance, mask, settings, prepared_env, world_bounce, albedo,
             more_bounces=0) -> _Prepared:
    """The G-buffer at full resolution and on the traced grid, and the sample pattern. With a world
    bounce and no radiance, the senders start black (the pre-pass adds the world light to them)."""
    if (world_bounce or more_bounces) and radiance is None:
        radiance = zeros(np.shape(position)[:2] + (3,))
    workers = settings.worker_count
    full = prepare_gbuffer(position, normal, camera, radiance=radiance, mask=mask, workers=workers)
    keep_albedo = world_bounce or more_bounces > 0
    if keep_albedo:
        albedo = _checked_albedo(albedo, (full.height, full.width))
    factor = trace_factor(settings.resolution, full.height)
    if factor > 1:
        traced, traced_camera = downsample(full, factor, workers), low_resolution_camera(camera, factor)
    else:
        traced, traced_camera = full, camera
    pattern = make_pattern(settings.samples, settings.pattern_size, settings.seed,
                           cosine_weighted=settings.mode == "marched")
    return _Prepared(full=full, traced=traced, traced_camera=traced_camera, factor=factor, pattern=pattern,
                     environment=prepared_env, world_bounce=world_bounce,
                     albedo=albedo if keep_albedo else None, radiance=radiance, more_bounces=more_bounces)


def _prepare_context(view: ContextView, frame: _Prepared, settings) -> _Context:
    """The context view's G-buffer with the traced grid pasted in (context.extended_grid)."""
    border = border_of(view.camera, frame.traced_camera)
    radiance = view.radiance
    if radiance is None and frame.traced.radiance_pad is not None:
        radiance = zeros(np.shape(view.position)[:2] + (3,))
    grid = prepare_gbuffer(view.position, view.normal, view.camera, radiance=radiance, mask=view.mask,
                           workers=settings.worker_count)
    if frame.traced.radiance_pad is None:
        grid.radiance_pad = None
    grid = extended_grid(frame.traced, grid, border)
    albedo = None
    if frame.albedo is not None:
        albedo = _albedo_planes(view.albedo if view.albedo is not None else
                                zeros(np.shape(view.position)[:2] + (3,)), (grid.height, grid.width))
        bx, by = border
        albedo[:, by:by + frame.traced.height, bx:bx + frame.traced.width] = frame.albedo_planes(frame.factor)
    return _Context(grid=grid, camera=view.camera, border=border, region=frame_region(border, frame.traced, grid),
                    albedo=albedo)


def _trace_in_context(frame: _Prepared, settings, progress) -> np.ndarray:
    """The traced grid's raw planes, marched on into the context view (receivers: the frame's cells)."""
    ctx, traced = frame.context, frame.traced
    bx, by = ctx.border
    region = (bx, by, traced.width, traced.height)
    visit = ctx.region & ctx.grid.valid
    if frame.albedo is not None and settings.mode == "bitmask":
        # every cell of the view a receiver, as the senders' light needs (the context's with a
        # quarter of the steps, as a pre-pass had them: their light is only passed on), the frame's cut out
        context_cells = ~ctx.region & ctx.grid.valid
        coarse = settings.with_(steps=max(1, settings.steps // FIRST_PASS_STEP_DIVISOR))
        raw = _with_claims_or_none(ctx.grid, ctx.camera, frame.pattern, settings, frame.environment, ctx.albedo,
                                   progress, frame.world_bounce, frame.more_bounces, region=region,
                                   marches=((visit, settings), (context_cells, coarse)))
        if raw is not None:
            grid = raw.planes.reshape(raw.planes.shape[0], ctx.grid.height, ctx.grid.width)
            return np.ascontiguousarray(grid[:, by:by + traced.height, bx:bx + traced.width])
    if frame.albedo is not None:
        raw = _estimate_with_pre_passes(ctx.grid, ctx.camera, frame.pattern, settings, frame.environment,
                                        ctx.albedo, progress, frame.world_bounce, frame.more_bounces,
                                        visit=visit, region=region)
    else:
        raw = estimate(ctx.grid, ctx.camera, frame.pattern, settings, frame.environment, progress=progress,
                       visit=visit, region=region)
    planes = np.zeros((raw.planes.shape[0], traced.height * traced.width), np.float32)
    planes[0] = 1.0                                                   # AO of the cells not lit: open
    rows, cols = np.divmod(np.flatnonzero(visit), ctx.grid.width)
    planes[:, (rows - by) * traced.width + (cols - bx)] = raw.planes
    return planes.reshape(planes.shape[0], traced.height, traced.width)


def _with_claims_or_none(gbuffer, camera, pattern, settings, *arguments, **keywords):
    """_estimate_with_transport's layers, or None where the bounces take a march each instead: a
    grid too large for its claims (settings.claims_limit), or claims whose memory could
    not be mapped (a system that commits what it maps, vm.overcommit_memory 2)."""
    if int(gbuffer.valid.sum()) * settings.samples > settings.claims_limit:
        return None
    try:
        return estimate_with_transport(gbuffer, camera, pattern, settings, *arguments, **keywords)
    except OSError:
        return None


def _trace(frame: _Prepared, settings, progress) -> np.ndarray:
    """The estimator's raw planes on the traced grid, (rows, h, w) (kernel.RawLayers); with a
    world bounce or more bounces, the senders' light passed on (from the claims, or a march each)."""
    if frame.context is not None:
        return _trace_in_context(frame, settings, progress)
    gbuffer = frame.traced
    if frame.albedo is not None:
        small_albedo = frame.albedo_planes(frame.factor)
        arguments = (gbuffer, frame.traced_camera, frame.pattern, settings, frame.environment, small_albedo,
                     progress, frame.world_bounce, frame.more_bounces)
        raw = _with_claims_or_none(*arguments) if settings.mode == "bitmask" else None
        if raw is None:
            raw = _estimate_with_pre_passes(*arguments)
    else:
        raw = estimate(gbuffer, frame.traced_camera, frame.pattern, settings, frame.environment, progress=progress)
    return raw.planes.reshape(raw.planes.shape[0], gbuffer.height, gbuffer.width)


def _denoise(layers, gbuffer, settings, first: int) -> np.ndarray:
    """The pattern blur, then `settings.smoothing` a-trous levels, over rows `first` on (AO's row 0
    left as traced when it is not asked for); on threads on a small grid (PARALLEL_FILTER_PIXELS)."""
    workers = settings.worker_count
    on_threads = gbuffer.width * gbuffer.height < PARALLEL_FILTER_PIXELS
    normals = gbuffer.unpadded(gbuffer.normal_pad)
    blurred = geometry_aware_blur(layers[first:], normals, gbuffer.depth, gbuffer.valid,
                                  settings.pattern_size, workers, on_threads)
    if settings.smoothing:
        blurred = atrous(blurred, normals, gbuffer.unpadded(gbuffer.position_pad), gbuffer.scene_depth(),
                         gbuffer.valid, settings.smoothing, workers, on_threads)
    if first:
        layers[first:] = blurred
        return layers
    return blurred


def _upsample(layers, frame: _Prepared, camera, settings, first: int):
    """(full-resolution layers, how many pixels were traced at full resolution): the traced grid's
    layers brought back to full size, and the pixels the upsampler cannot fill traced there."""
    layers, unresolved = upsample(layers, frame.traced, frame.full, frame.factor, settings.worker_count,
                                  ao_row=not first)
    full_resolution_pixels = int(unresolved.sum())
    if full_resolution_pixels:
        _trace_unresolved(layers, unresolved, frame.full, camera, frame.pattern, settings, frame.environment,
                          frame.albedo, first)
    return layers, full_resolution_pixels


def _finished(layers, frame: _Prepared, settings, skipped, timings, full_resolution_pixels, first,
              compiled_march: bool = False) -> SSDOResult:
    """The result: layers (7 - first, H, W) made finite and split into (H, W, 3) / (H, W), with stats
    (compiled_march: a march ran compiled, compiled_march.py)."""
    height, width = frame.full.height, frame.full.width
    geometry_pixels = int(frame.full.valid.sum())
    traced_pixels = int(frame.traced.valid.sum())
    context = frame.context
    frame.full = frame.traced = frame.context = None  # the largest buffers; free them before the output copies
    non_finite = _repair_non_finite(layers)     # before the copies below: they spread no NaN
    stats = _stats(width * height, geometry_pixels, settings, frame.factor, frame.radiance, frame.world_bounce,
                   frame.environment, skipped, timings, full_resolution_pixels=full_resolution_pixels,
                   traced_pixels=traced_pixels, non_finite_repaired=non_finite,
                   context_border=context.border if context is not None else None, compiled_march=compiled_march)
    direct, indirect = (np.empty((height, width, 3), np.float32) for _ in range(2))

    def interleave(rows):            # planar (3, H, W) to (H, W, 3), a band of rows per thread
        direct[rows] = np.moveaxis(layers[1 - first:4 - first, rows], 0, -1)
        indirect[rows] = np.moveaxis(layers[4 - first:7 - first, rows], 0, -1)
    over_row_bands(height, interleave)
    return SSDOResult(direct=direct, indirect=indirect,
                      ao=np.ascontiguousarray(layers[0]) if not first else np.ones((height, width), np.float32),
                      stats=stats)


def _stats(pixels, geometry_pixels, settings, factor, radiance, world_bounce, prepared_env, skipped, timings,
           **extra) -> dict:
    """What was computed and skipped, and seconds per stage (SSDOResult.stats)."""
    return {
        "pixels": pixels,
        "geometry_pixels": geometry_pixels,
        "samples": settings.samples,
        "resolution": factor,
        "full_resolution_pixels": 0,
        "traced_pixels": 0,
        "indirect": settings.bounce > 0 and radiance is not None,
        "world_bounce": world_bounce,
        "environment": "black" if prepared_env.is_black else type(prepared_env).__name__,
        "non_finite_repaired": 0,
        "traced": True,
        "compiled_march": False,
        **extra,
        "skipped": skipped,
        "seconds": timings,
    }


def _untraced(position, normal, radiance, mask, settings, skipped, start) -> SSDOResult:
    """The layers of a frame with nothing to trace (passes checked), as the traced run gives
    them: no Direct, no Indirect, AO 1 (open, or not asked)."""
    height, width = np.shape(position)[:2]
    # the mask's count (tracing would also drop pixels with invalid positions or normals)
    geometry_pixels = int(np.count_nonzero(mask)) if mask is not None else \
        int(np.count_nonzero(np.any(np.asarray(normal) != 0, axis=-1)))
    stats = _stats(width * height, geometry_pixels, settings, trace_factor(settings.resolution, height), radiance,
                   False, UniformEnvironment((0.0, 0.0, 0.0)), skipped, {"prepare": time.perf_counter() - start},
                   traced=False)
    return SSDOResult(direct=zeros((height, width, 3)),
                      indirect=zeros((height, width, 3)),
                      ao=np.ones((height, width), np.float32), stats=stats)


def map_lookups(settings: SSDOSettings) -> int:
    """How many world-map lookups share a receiver's hemisphere, so the map is prefiltered to
    what one lookup stands for. Classic and Marched: one per direction. Bitmask: one per group of
    sectors of each slice, and the denoiser's blur joins the slices of every interleaved set, so
    one lookup stands for 1 / (slices x groups x sets) of the hemisphere (at the default 1 slice,
    1/64, where prefiltering to one slice blurred the map over the whole hemisphere)."""
    if settings.mode != "bitmask":
        return settings.samples
    from ..estimators.sectors import ENV_GROUPS

    sets = settings.pattern_size ** 2 if settings.denoise else 1
    return settings.samples * ENV_GROUPS * sets


def _estimate_with_pre_passes(gbuffer, camera, pattern, settings, environment, albedo, progress,
                              world_bounce: bool, more_bounces: int, visit=None, region=None):
    """Estimator passes whose light the senders pass on, then the full pass.

    With a world bounce, the first finds the world light on every pixel, so that senders pass on
    lamp + world light. With more bounces (settings.diffuse_bounces > 1), each pass also gathers
    the bounce, and the senders' radiance becomes their own light plus what the last pass found
    on them (its Direct and Indirect, times the albedo): bounce k + 1 is gathered from bounce k.

    These passes only feed the bounce (a second-order term), so the marching modes run them with
    a quarter of the steps; the output's Direct and AO come from the full last pass.
    Measured on the benchmark's sky-lit scenes (Bitmask, 32 steps, 320x240): 15-25% less kernel
    time for a final error 0.0646 -> 0.0662 (outdoor) and 0.0232 -> 0.0234 (object)."""
    passes = int(world_bounce) + more_bounces     # the world's light needs its own first pass
    world_settings = settings.with_(bounce=0.0)
    if settings.mode != "classic":
        world_settings = world_settings.with_(steps=max(1, settings.steps // FIRST_PASS_STEP_DIVISOR))
    bounce_settings = world_settings.with_(bounce=settings.bounce)
    first_share = (0.2 if settings.mode != "classic" else 0.5) * passes / (passes + 0.25 * (passes - 1))
    senders = gbuffer.unpadded(gbuffer.radiance_pad)
    own = senders.copy() if passes > 1 else None
    for index in range(passes):
        # the world's own pass finds its light alone: a bounce gathered there too would give the
        # lamps' light one bounce more than asked
        bounced = index >= int(world_bounce)
        head = (lambda f, i=index: progress(first_share * (i + f) / passes)) if progress else None
        first = estimate(gbuffer, camera, pattern, bounce_settings if bounced else world_settings, environment,
                         progress=head, region=region)
        found = normalise(first.planes)
        light = found[1:4] + found[4:7] if bounced else found[1:4]
        del first, found
        if own is not None:
            senders[:] = own
        senders += light.reshape(3, gbuffer.height, gbuffer.width) * albedo
    rest = (lambda f: progress(first_share + (1 - first_share) * f)) if progress else None
    return estimate(gbuffer, camera, pattern, settings, environment, progress=rest, visit=visit, region=region)


def _trace_unresolved(layers, unresolved, full, camera, pattern, settings, environment, albedo, first=0):
    """Trace at full resolution the pixels the upsampler could not fill (surfaces thinner than a
    traced block), in place. With albedo ((H, W, 3) Diffuse Color: screen-space world light),
    senders pass on the world light the upsampled Direct found on them, as the traced grid's
    pre-pass did. layers: (7 - first, H, W), the layers from row `first` (1: AO left out)."""
    if albedo is not None and full.radiance_pad is not None:
        radiance = full.unpadded(full.radiance_pad)

        def pass_on(rows):           # in blocks of rows: no full-frame temporaries for a few pixels
            found = layers[1 - first:4 - first, rows]
            # and their bounce: all of the traced grid's (the last bounce's own input is not kept), so
            # these few pixels get one bounce more than asked, the smallest of them
            if settings.diffuse_bounces > 1:
                found = found + layers[4 - first:7 - first, rows]
            radiance[:, rows] += found * _finite_planes(albedo[rows])
        over_row_bands(full.height, pass_on)
    # A few pixels: trace them with more slices, so that they are not noisier than the filtered rest.
    settings = settings.with_(samples=max(settings.samples, UNRESOLVED_SLICES))
    pattern = make_pattern(settings.samples, settings.pattern_size, settings.seed,
                           cosine_weighted=settings.mode == "marched")
    raw = estimate(full, camera, pattern, settings, environment, visit=unresolved)
    traced = normalise(raw.planes)[first:]     # the unresolved pixels alone, in flat order
    layers.reshape(layers.shape[0], -1)[:, np.flatnonzero(unresolved)] = traced


def _checked_albedo(albedo, shape) -> np.ndarray:
    """Diffuse Color as float32 (H, W, 3), its shape checked before any work is done."""
    albedo = np.asarray(albedo, np.float32)
    if albedo.shape != tuple(shape) + (3,):
        raise SSDOInputError(f"the albedo pass must be shaped ({shape[0]}, {shape[1]}, 3), got {albedo.shape}")
    return albedo


def _albedo_planes(albedo, shape) -> np.ndarray:
    """Diffuse Color as finite, non-negative (3, H, W) planes; checked before any work is done."""
    return _finite_planes(_checked_albedo(albedo, shape))


def _finite_planes(albedo) -> np.ndarray:
    """(H, W, 3) Diffuse Color as finite, non-negative (3, H, W) planes."""
    return np.moveaxis(np.where(np.isfinite(albedo), np.maximum(albedo, 0), 0), -1, 0)


def _repair_non_finite(layers: np.ndarray) -> int:
    """Count and zero NaN/inf, in bands of rows on threads. A bug if it ever finds any; it never
    reaches the user."""
    counts = []

    def repair(rows):
        band = layers[:, rows]
        bad = ~np.isfinite(band)
        if bad.any():
            counts.append(int(bad.sum()))
            band[bad] = 0.0
    over_row_bands(layers.shape[1], repair)
    return sum(counts)


def _as_environment(environment):
    if environment is None:
        return UniformEnvironment((1.0, 1.0, 1.0))
    if isinstance(environment, (UniformEnvironment, EquirectEnvironment)):
        return environment
    array = np.asarray(environment)
    if array.ndim == 3:
        return EquirectEnvironment(array)
    return UniformEnvironment(array)


