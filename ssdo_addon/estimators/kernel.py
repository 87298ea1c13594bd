"""The SSDO estimator (Ritschel, Grosch, Seidel 2009) over prepared G-buffers.

For a geometry pixel P with unit normal n and sample set s, sample i steps lambda_i along the
direction w_i (uniform on the hemisphere, dw = 2 pi / N) to S_i = P + lambda_i w_i and projects
S_i into the image. The surface seen at that pixel, P_s with normal n_s, occludes S_i when

    depth(S_i) > depth(P_s)   and   (S_i - P_s) . n_s < -eps

i.e. S_i lies behind the visible surface and below its tangent plane. The second test is the
depth test corrected to first order for the pixel grid: a sample above a flat surface stays
unoccluded however coarsely the surface is sampled. With V_i = 0 for occluded samples,

    AO       = sum_i V_i cos(theta_i) / sum_i cos(theta_i)
    Direct   = sum_i L_in(w_i) V_i cos(theta_i) / sum_i cos(theta_i)
    Indirect = sum_i (1 - V_i) L_pixel(P_s) A_s / pi * cos(theta_s) cos(theta_r) / max(d, d_min)^2

Direct is the paper's (1/pi) sum L_in V cos dw with the Monte Carlo weight dw = 2 pi / N
replaced by its exact normalisation, so an open surface under a uniform sky gets exactly L_in.
A_s = bounce * pi r_max^2 / N; d_min = sqrt(A_s / pi), the radius of the sender's disk, bounds
one sample's contribution by L_pixel. Back-facing senders (cos(theta_s) <= 0) and senders
below the receiver's horizon (cos(theta_r) <= 0) give nothing. Direct and Indirect are light
*before* albedo, as Blender's Diffuse Direct/Indirect passes are.

Mode "bitmask" integrates each direction's whole slice of the hemisphere instead of testing points;
it lives in bitmask.py and shares this module's tiles, buffers and output.

Work is split into tiles of pixels that share one sample set, so the sample coefficients are the
same for the whole tile (Bitmask's slices vary per pixel and its tiles take any pixels), and only
geometry pixels are visited. A tile holds all N samples of
its T pixels at once ((N, T) arrays of about 32K elements): big enough that numpy's loops, which
release the GIL, dominate the Python overhead, small enough to stay in a core's L2 cache. Tiles
run on forked workers (parallel.py) and write disjoint pixels, so the result does not depend on scheduling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base.memory import zeros
from ..base.parallel import can_fork, run_jobs, run_threaded, shared_array
from ..config.settings import SSDOSettings
from ..scene.camera import Camera
from ..scene.environment import OctahedralMap, UniformEnvironment
from . import bitmask, bitmask_march
from .gbuffer import GBuffer
from .sampling import SamplePattern, make_slices, pattern_set_index
from .sectors import SECTORS
from .transport import SenderRecords, Transport

# Elements (samples x pixels) per tile array: ~128 KB of float32.
TILE_ELEMENTS = 32768
# Occlusion needs the sample this far below the occluder's tangent plane (fraction of r_max),
# so rounding in a flat surface's positions never reads as occlusion.
PLANE_EPSILON = 1e-4
# Smallest denominator in the form factor: 0/0 at d = 0 becomes 0, never NaN.
_TINY = np.float32(1e-30)


class RawLayers:
    """Per-pixel estimates before denoising: one (7, H*W) float32 array, rows AO, Direct RGB,
    Indirect RGB, so that the denoiser and the output take it without a copy.

    A ratio estimator (Bitmask) adds an eighth row, its weight: rows 0-6 then hold weighted sums
    and the layers are sums / weight. Blurring sums and weight alike before dividing (see
    `normalise`) gives the ratio over the whole neighbourhood rather than a mean of per-pixel
    ratios, which is biased when the weights differ between the pattern's sample sets."""

    def __init__(self, planes: np.ndarray):
        self.planes = planes
        self.ao, self.direct, self.indirect = planes[0:1], planes[1:4], planes[4:7]
        self.weight = planes[7:8] if planes.shape[0] > 7 else None
        self.transport = None        # estimate(record=True): the march's claims (transport.py)


def normalise(planes: np.ndarray) -> np.ndarray:
    """(7, ...) layers from (8, ...) weighted sums and weight; pixels of weight 0 keep rows 0-6."""
    if planes.shape[0] == 7:
        return planes
    weight = planes[7:8]
    layers = np.divide(planes[:7], weight, out=planes[:7].copy(), where=weight > 0)
    np.clip(layers[0], 0.0, 1.0, out=layers[0])
    return layers


def _projection_rows(camera: Camera) -> np.ndarray:
    """(3, 4) float32 rows giving [col, row, key] * w of a camera-relative point [p_rel, 1].

    col/row are pixel coordinates in the one-pixel padded buffer. key orders points along
    each pixel's ray: w itself for a perspective camera (w = view depth), view depth for an
    orthographic one (where w = 1 and the rows need no divide).
    """
    pixel_rows, depth_row = camera.relative_transforms()
    col_row = pixel_rows[0] + pixel_rows[2]      # +1 pixel for the padding, times w
    row_row = pixel_rows[1] + pixel_rows[2]
    key_row = depth_row if camera.is_orthographic else pixel_rows[2]
    return np.stack([col_row, row_row, key_row]).astype(np.float32)


def tangent_frame(n: np.ndarray):
    """Orthonormal t, b for unit normals n (3, T); branch-free (Duff et al. 2017)."""
    nx, ny, nz = n
    sign = np.where(nz >= 0, np.float32(1), np.float32(-1))
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    t = np.stack([1.0 + sign * nx * nx * a, sign * b, -sign * nx])
    bt = np.stack([b, sign + ny * ny * a, -ny])
    return t.astype(np.float32, copy=False), bt.astype(np.float32, copy=False)


@dataclass(frozen=True, eq=False)
class FrameContext:
    """What every estimator's tiles share: the padded G-buffer, how camera-relative points project
    into it, the depth key of the surface seen through each pixel, and the world light.

    Camera units: the key (see _projection_rows) and anything compared with it; scene units: the
    settings and the camera-relative positions of the G-buffer. They differ by `camera_scale`."""

    g: GBuffer
    rows: np.ndarray                 # (3, 4) float32, _projection_rows
    orthographic: bool
    padded_width: int
    max_col: np.float32              # the padded buffer's last column and row
    max_row: np.float32
    key_pad: np.ndarray              # (padded pixels,) float32 key of the surface seen; +inf off geometry
    camera_scale: float              # camera units per scene unit (Camera.scale)
    environment: object              # the prepared world light
    do_indirect: bool                # bounce asked for and some sender holds light

    @classmethod
    def build(cls, gbuffer: GBuffer, camera: Camera, settings: SSDOSettings, environment) -> "FrameContext":
        rows = _projection_rows(camera)
        key = np.einsum("c,cp->p", rows[2, :3], gbuffer.position_pad) + rows[2, 3]
        return cls(g=gbuffer, rows=rows, orthographic=camera.is_orthographic, padded_width=camera.width + 2,
                   max_col=np.float32(camera.width + 1), max_row=np.float32(camera.height + 1),
                   key_pad=np.where(np.isfinite(gbuffer.depth_pad), key, np.inf).astype(np.float32),
                   camera_scale=camera.scale, environment=environment,
                   do_indirect=settings.bounce > 0 and gbuffer.radiance_pad is not None
                   and bool(np.any(gbuffer.radiance_pad)))


@dataclass(frozen=True, eq=False)
class PointContext:
    """The point estimators' sample sets (Classic and Marched): per set, the local offsets
    lambda * (x, y, z) as (N, 3) in scene units, and each sample's visibility weight cos(theta)
    (all ones when the cosine is in the sampling density) with their sum."""

    frame: FrameContext
    offsets_scene: np.ndarray        # (sets, N, 3) float32
    cosines: np.ndarray              # (sets, N) float32
    cos_sum: np.ndarray              # (sets,) float32
    plane_eps_scene: np.float32      # how far below an occluder's tangent plane a sample must lie

    @staticmethod
    def _sample_sets(frame: FrameContext, pattern: SamplePattern, settings: SSDOSettings) -> dict:
        radius_scene = float(settings.radius)
        cosines = pattern.local_z.astype(np.float32)
        cos_sum = pattern.cos_sum().astype(np.float32)
        if pattern.cosine_weighted:  # the cosine is in the density: every sample weighs the same
            cosines = np.ones_like(cosines)
            cos_sum = np.full_like(cos_sum, pattern.samples)
        return dict(frame=frame, cosines=cosines, cos_sum=cos_sum,
                    offsets_scene=(np.stack([pattern.local_x, pattern.local_y, pattern.local_z], axis=-1)
                                   * (radius_scene * pattern.step)[..., None]).astype(np.float32),
                    # relative to the radius, and never finer than the input positions are stored
                    plane_eps_scene=np.float32(PLANE_EPSILON * radius_scene + frame.g.plane_floor))


@dataclass(frozen=True, eq=False)
class ClassicContext(PointContext):
    """Classic mode: one point per direction, patch senders of area A_s (see the module doc)."""

    # A_s / pi, which is also d_min^2: the sender disk's radius squared bounds the form factor
    sender_area_over_pi: np.float32

    @classmethod
    def build(cls, frame: FrameContext, pattern: SamplePattern, settings: SSDOSettings) -> "ClassicContext":
        return cls(**cls._sample_sets(frame, pattern, settings),
                   sender_area_over_pi=np.float32(settings.sender_area / math.pi))


@dataclass(frozen=True, eq=False)
class MarchedContext(PointContext):
    """Marched mode (see _march): unit directions, per-sample jitter, a slab `thickness_camera` deep."""

    directions: np.ndarray           # (sets, N, 3) float32, unit, local frame
    jitter: np.ndarray               # (sets, N) float32 in (0, 1]
    steps: int
    radius_scene: float
    thickness_camera: float          # the setting's scene units times the camera's scale; 0: infinite
    bounce_over_n: np.float32

    @classmethod
    def build(cls, frame: FrameContext, pattern: SamplePattern, settings: SSDOSettings) -> "MarchedContext":
        return cls(**cls._sample_sets(frame, pattern, settings),
                   directions=np.stack([pattern.local_x, pattern.local_y, pattern.local_z],
                                       axis=-1).astype(np.float32),
                   jitter=pattern.step.astype(np.float32), steps=settings.steps,
                   radius_scene=float(settings.radius),
                   # the thickness is in scene units; the depth key it is added to in camera units
                   thickness_camera=float(settings.thickness) * frame.camera_scale,
                   bounce_over_n=np.float32(settings.bounce / pattern.samples))


def _tile_pixels(pattern: SamplePattern, settings: SSDOSettings) -> int:
    """Pixels per tile, so that a tile's (lanes, T) arrays hold about TILE_ELEMENTS elements
    (the bitmask estimator marches both halves of each slice in one array)."""
    lanes = pattern.samples * (2 if settings.mode == "bitmask" else 1)
    return max(16, TILE_ELEMENTS // lanes)


def _occluders(ctx: PointContext, offsets, base, projected, position, frame, thickness_camera=0.0):
    """Samples P + offset_i (local frame) that lie behind the visible surface and below its tangent
    plane (and, with a thickness, no deeper behind it than that).

    Returns (flat (sample, pixel) indices of the hits, their sender pixels in the padded buffer,
    receiver - sender vectors (3, K), sender normals (3, K)).
    """
    fc = ctx.frame
    g = fc.g
    samples, count = offsets.shape[0], base.shape[1]
    # sample[r, i, t] = base[r, t] + sum_k offsets[i, k] * projected[k, r, t]
    sample = np.empty((3, samples, count), np.float32)
    tmp = np.empty_like(sample)
    np.multiply(projected[0][:, None, :], offsets[None, :, 0, None], out=sample)
    for k in (1, 2):
        np.multiply(projected[k][:, None, :], offsets[None, :, k, None], out=tmp)
        sample += tmp
    sample += base[:, None, :]
    col, row, key = sample
    if not fc.orthographic:
        inv_w = np.divide(1.0, key, out=tmp[0])
        col *= inv_w
        row *= inv_w
    np.fmin(np.fmax(col, 0, out=col), fc.max_col, out=col)
    np.fmin(np.fmax(row, 0, out=row), fc.max_row, out=row)
    pix = row.astype(np.intp)
    pix *= fc.padded_width
    pix += col.astype(np.intp)
    seen = fc.key_pad.take(pix, out=tmp[1])
    behind = key > seen
    if not fc.orthographic:
        behind &= key > 0
    if thickness_camera > 0:
        seen += thickness_camera
        behind &= key <= seen
    candidates = np.flatnonzero(behind)                         # flat (sample i, pixel t)
    if not candidates.size:
        empty = np.empty((3, 0), np.float32)
        return candidates, candidates, empty, empty
    sample_of, pixel_of = np.divmod(candidates, count)
    sender = pix.ravel().take(candidates)
    sender_pos = g.position_pad.take(sender, axis=1)
    sender_nrm = g.normal_pad.take(sender, axis=1)
    to_receiver = position.take(pixel_of, axis=1)
    to_receiver -= sender_pos                                  # receiver - sender
    # S - sender = (receiver - sender) + sum_k offset_k * frame_k
    cand_offsets = offsets.take(sample_of, axis=0)              # (K, 3)
    cand_frame = frame.take(pixel_of, axis=2)                   # (3, 3, K)
    s_minus_sender = to_receiver.copy()
    for k in range(3):
        s_minus_sender += cand_frame[k] * cand_offsets[:, k]
    below = np.einsum("ij,ij->j", s_minus_sender, sender_nrm)
    occluded = below < -ctx.plane_eps_scene
    return candidates[occluded], sender[occluded], to_receiver[:, occluded], sender_nrm[:, occluded]


def _light_tile(ctx: PointContext, set_index: int, pixels: np.ndarray, out: RawLayers, slots=None) -> None:
    """One tile's layers by Classic or Marched (ctx's type), written to columns `slots` of `out`
    (default: the pixels' own)."""
    slots = pixels if slots is None else slots
    fc = ctx.frame
    g = fc.g
    marched = isinstance(ctx, MarchedContext)
    count = pixels.size
    rows, cols = np.divmod(pixels, g.width)
    padded = (rows + 1) * fc.padded_width + cols + 1
    position = g.position_pad.take(padded, axis=1)              # (3, T)
    normal = g.normal_pad.take(padded, axis=1)                  # (3, T)
    tangent, bitangent = tangent_frame(normal)
    frame = np.stack([tangent, bitangent, normal])              # (3 axes, 3 xyz, T)
    m3, m_t = fc.rows[:, :3], fc.rows[:, 3]
    # projected[k] = what local axis k adds to (col*w, row*w, key) per unit offset; base = P's.
    projected = np.einsum("rc,kct->krt", m3, frame).astype(np.float32)   # (3, 3 rows, T)
    # einsum, not @: BLAS would start threads of its own inside forked workers.
    base = (np.einsum("rc,ct->rt", m3, position) + m_t[:, None]).astype(np.float32)   # (3 rows, T)
    weights = ctx.cosines[set_index]                            # per-sample visibility weight

    indirect = np.zeros((3, count), np.float32) if fc.do_indirect else None
    if marched:
        hit, sender, to_receiver, sender_nrm = _march(ctx, set_index, base, projected, position, frame)
    else:
        hit, sender, to_receiver, sender_nrm = _occluders(ctx, ctx.offsets_scene[set_index], base, projected,
                                                          position, frame)
    sample_of, hit_pixel = np.divmod(hit, count)
    occluded_cos = np.bincount(hit_pixel, weights=weights.take(sample_of), minlength=count).astype(np.float32)
    if indirect is not None and hit.size:
        if marched:
            _add_marched_bounce(ctx, indirect, hit_pixel, sample_of, sender, sender_nrm, frame, set_index, count)
        else:
            _add_bounce(ctx, indirect, hit_pixel, sender, -to_receiver, normal.take(hit_pixel, axis=1),
                        sender_nrm, count)

    cos_sum = ctx.cos_sum[set_index]
    ao = 1.0 - occluded_cos / cos_sum
    np.clip(ao, 0.0, 1.0, out=ao)
    out.ao[0, slots] = ao
    env = fc.environment
    if isinstance(env, OctahedralMap):
        out.direct[:, slots] = _map_direct(ctx, set_index, frame, hit) / cos_sum
    elif isinstance(env, UniformEnvironment) and not env.is_black:
        out.direct[:, slots] = env.color[:, None] * ao[None, :]
    if indirect is not None:
        out.indirect[:, slots] = indirect


def _march(ctx: MarchedContext, set_index: int, base, projected, position, frame):
    """First hit along each direction, stepping out to r_max (Marched mode).

    Step k of S tests the point at distance r_max * (k + u_i) / S, u_i the sample's stratified
    jitter, so the S steps of a direction cover (0, r_max] once. A sample resolved at one step
    is not tested again; its sender is the surface seen at its first hit.
    """
    count = base.shape[1]
    directions = ctx.directions[set_index]                      # (N, 3) unit, local frame
    jitter = ctx.jitter[set_index]                              # (N,) in (0, 1]
    samples = directions.shape[0]
    resolved = np.zeros(samples * count, bool)
    parts = []
    for step in range(ctx.steps):
        distance = (ctx.radius_scene * (step + jitter) / ctx.steps).astype(np.float32)
        hit, sender, to_receiver, sender_nrm = _occluders(ctx, directions * distance[:, None], base, projected,
                                                          position, frame, ctx.thickness_camera)
        new = ~resolved[hit]
        hit, sender, to_receiver, sender_nrm = hit[new], sender[new], to_receiver[:, new], sender_nrm[:, new]
        resolved[hit] = True
        parts.append((hit, sender, to_receiver, sender_nrm))
    hit = np.concatenate([p[0] for p in parts])
    order = np.argsort(hit, kind="stable")                      # deterministic, scheduling-free order
    return (hit[order], np.concatenate([p[1] for p in parts])[order],
            np.concatenate([p[2] for p in parts], axis=1)[:, order],
            np.concatenate([p[3] for p in parts], axis=1)[:, order])


def _add_marched_bounce(ctx: MarchedContext, indirect, hit_pixel, sample_of, sender, sender_nrm, frame, set_index, count):
    """Cosine-weighted estimator: Indirect = (1/N) sum over hits of L_pixel(sender), for senders
    that face back along the ray (n_s . w_i < 0); the cosine is in the sampling density."""
    directions = ctx.directions[set_index].take(sample_of, axis=0)        # (K, 3) local
    local_frame = frame.take(hit_pixel, axis=2)                         # (3 axes, 3 xyz, K)
    world = local_frame[0] * directions[:, 0] + local_frame[1] * directions[:, 1] + local_frame[2] * directions[:, 2]
    facing = np.einsum("ij,ij->j", world, sender_nrm) < 0
    weight = np.where(facing, ctx.bounce_over_n, np.float32(0)).astype(np.float32)
    radiance = ctx.frame.g.radiance_pad.take(sender, axis=1)
    radiance *= weight
    for c in range(3):
        indirect[c] += np.bincount(hit_pixel, weights=radiance[c], minlength=count).astype(np.float32)


def _map_direct(ctx: PointContext, set_index: int, frame: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """sum_i L_in(w_i) V_i cos(theta_i) for an environment map, (3, T)."""
    offsets = ctx.offsets_scene[set_index]                      # (N, 3); direction up to length
    directions = np.einsum("ik,kct->cit", offsets, frame)       # (3, N, T)
    count = frame.shape[2]
    radiance = ctx.frame.environment.lookup(*(d.ravel() for d in directions))   # (3, N*T)
    weight = np.repeat(ctx.cosines[set_index], count)
    weight[hit] = 0
    radiance *= weight
    return radiance.reshape(3, -1, count).sum(axis=1)


def _add_bounce(ctx: ClassicContext, indirect, hit_pixel, sender, to_sender, receiver_nrm,
                sender_nrm, count):
    """Patch-light transfer from the occluders' pixels to their receivers (see module doc):
    L x (A_s / pi) cos(theta_r) cos(theta_s) / max(d, d_min)^2, with the cosines formed from
    the unit direction, so no power of d above the second is ever formed (d^4 overflows float32
    from d ~ 4e9, inside the camera range)."""
    dist_sq = np.einsum("ij,ij->j", to_sender, to_sender)
    inv_length = np.maximum(dist_sq, _TINY)
    np.sqrt(inv_length, out=inv_length)
    np.divide(1.0, inv_length, out=inv_length)
    cos_r = np.einsum("ij,ij->j", receiver_nrm, to_sender)      # cos(theta_r) * |d|
    cos_s = np.einsum("ij,ij->j", sender_nrm, to_sender)        # -cos(theta_s) * |d|
    cos_r *= inv_length
    cos_s *= inv_length
    np.maximum(cos_r, 0, out=cos_r)
    np.minimum(cos_s, 0, out=cos_s)
    weight = np.multiply(cos_r, cos_s, out=cos_r)               # in [-1, 0]
    denominator = np.maximum(dist_sq, ctx.sender_area_over_pi)   # d_min^2 = A_s / pi
    np.maximum(denominator, _TINY, out=denominator)
    np.divide(-ctx.sender_area_over_pi, denominator, out=denominator)  # A_s / pi / d^2, at most about 1
    weight *= denominator
    radiance = ctx.frame.g.radiance_pad.take(sender, axis=1)
    radiance *= weight
    for c in range(3):
        indirect[c] += np.bincount(hit_pixel, weights=radiance[c], minlength=count).astype(np.float32)


def _tiles(valid: np.ndarray, pattern_size: int, tile_pixels: int):
    """(set index, flat pixel indices) per tile, covering each geometry pixel once, in order."""
    height, width = valid.shape
    flat_valid = valid.ravel()
    # one set (Bitmask's tiles need not share one): no per-pixel set index to compare
    sets = pattern_set_index(height, width, pattern_size).ravel() if pattern_size > 1 else None
    tiles = []
    for s in range(pattern_size ** 2):
        pixels = np.flatnonzero(flat_valid & (sets == s) if sets is not None else flat_valid)
        for start in range(0, pixels.size, tile_pixels):
            tiles.append((s, pixels[start:start + tile_pixels]))
    return tiles


def estimate(gbuffer: GBuffer, camera: Camera, pattern: SamplePattern, settings: SSDOSettings,
             environment, progress=None, visit=None, region=None, record: bool = False,
             open_beyond_border: bool = False) -> RawLayers:
    """Raw per-pixel AO, Direct and Indirect (planar, background left at AO 1, light 0).

    visit: (H, W) bool, the geometry pixels to light (default all, in a (rows, H*W) output, the
    others left as background); given, the output holds those pixels alone, (rows, count), in
    flat order (a few thin-surface pixels need no full-frame layers).
    region: Bitmask with a context view (context.py): the frame's cells in this grid.
    record: Bitmask only: Indirect is left at 0 and the march's claims are returned instead, as
    the layers' `transport` (transport.py), for the light to be applied to them afterwards.
    open_beyond_border: Bitmask only: AO counts only the sectors that leave the frame unoccluded
    (beyond_frame.py's probe)."""
    workers = settings.worker_count
    rows = 8 if settings.mode == "bitmask" else 7
    visited = gbuffer.valid if visit is None else visit & gbuffer.valid
    columns = gbuffer.width * gbuffer.height if visit is None else int(np.count_nonzero(visited))
    out = RawLayers(shared_array((rows, columns)) if workers > 1 else zeros((rows, columns)))
    out.ao.fill(1.0)
    if not visited.any():
        if record:
            out.transport = Transport.empty()
        return out
    frame = FrameContext.build(gbuffer, camera, settings, environment)
    # Bitmask slices vary per pixel (sampling.SlicePattern), so its tiles need not share a set.
    tiles = _tiles(visited, 1 if settings.mode == "bitmask" else pattern.pattern_size, _tile_pixels(pattern, settings))
    order = None if visit is None else np.flatnonzero(visited)
    records = None
    if settings.mode == "bitmask":
        if record:   # each claim takes at least one of its half-slice's 32 sectors
            records = SenderRecords([pixels.size for _, pixels in tiles], 2 * settings.samples * SECTORS,
                                    shared=workers > 1 and can_fork())
        bctx = bitmask.BitmaskContext.build(frame, camera, settings, make_slices(settings.samples, settings.seed),
                                            workers, region=region,
                                            few_receivers=visit is not None and columns * 64 < visited.size,
                                            records=records, open_beyond_border=open_beyond_border,
                                            receivers=int(np.count_nonzero(visited)))
        light = lambda index, set_index, pixels, slots: bitmask_march.light_tile(bctx, set_index, pixels, out, slots,
                                                                           tile=index)
    else:
        if record:
            raise ValueError("only the Bitmask estimator records its transport")
        ctx = (MarchedContext if settings.mode == "marched" else ClassicContext).build(frame, pattern, settings)
        light = lambda index, set_index, pixels, slots: _light_tile(ctx, set_index, pixels, out, slots)

    def run(job):
        index, (set_index, pixels) = job
        slots = None if order is None else np.searchsorted(order, pixels)
        # errstate is per thread: samples that project to infinity or behind the camera (and
        # Bitmask's NaN background) are expected.
        with np.errstate(all="ignore"):
            light(index, set_index, pixels, slots)

    # the compiled march releases the GIL: threads, on every platform (parallel.run_threaded)
    compiled = settings.mode == "bitmask" and bctx.compiled
    (run_threaded if compiled else run_jobs)(list(enumerate(tiles)), run, workers, progress)
    if records is not None:
        out.transport = records.collected()
    return out
