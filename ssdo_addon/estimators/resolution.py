"""Tracing at a lower resolution (the `resolution` setting, as Eevee's ray-tracing "Resolution").

The estimator's cost is per pixel and its light is smooth, so at production sizes it pays to
trace one pixel in every k x k block and bring the result back with a joint upsampler.

The traced pixel of each block is always its top-left one, and the low-resolution camera is the
full one moved by a constant fraction of a pixel, so that those pixels' centres are exactly its
pixel centres. The small G-buffer then holds real surface points where the kernel expects them
(the kernel rebuilds positions from pixel centres and depth), so flat surfaces stay flat.
A sender's radiance is the mean over its block's pixels on the same surface (less noise than one
pixel's).

Upsampling weighs the four traced neighbours of a pixel bilinearly, times how alike their surface
is to the pixel's (normal, and distance from the pixel's tangent plane), so light never crosses a
geometric edge. A pixel with no alike neighbour (a surface thinner than a block) is traced at
full resolution afterwards: `upsample` returns those pixels.
"""

from __future__ import annotations

import numpy as np

from ..base.parallel import run_threaded
from ..scene.camera import Camera
from .gbuffer import GBuffer

RESOLUTIONS = (1, 2, 4)
# "Auto" traces the coarsest grid that keeps at least this many rows: the bounce is resolved to
# the same fraction of the frame at any size (320x240 traces 160x120, 1920x1080 480x270), so the
# kernel's cost stops growing with the frame where its light has no more detail to show.
AUTO_MIN_ROWS = 120
# Similarity of a traced neighbour q to pixel p: max(0, n_p . n_q)^NORMAL_POWER x
# max(0, 1 - |n_p . (x_q - x_p)| / (PLANE_TOLERANCE x depth_p)).
NORMAL_POWER = 8
PLANE_TOLERANCE = 0.02
# Below this total weight a pixel has no alike neighbour and is traced at full resolution.
MIN_WEIGHT = 0.05
# Full rows per upsampling job (and per job of the traced grid's block radiance). Each numpy call of
# a job must run long enough with the GIL released for two threads to pay: at 32 rows (15K pixels
# a call at quarter resolution) two threads upsampled 1.2x as fast as one, at 128 rows 1.6x
# (0.128 -> 0.090 s at 1080p), no faster beyond.
_BAND_ROWS = 128


def trace_factor(resolution: int, height: int) -> int:
    """The divisor the `resolution` setting means for a frame `height` rows tall (0: auto)."""
    if resolution:
        return resolution
    return max(k for k in RESOLUTIONS if k == 1 or -(-height // k) >= AUTO_MIN_ROWS)


def low_resolution_camera(camera: Camera, factor: int) -> Camera:
    """The camera of the traced grid: pixel (i, j) there is centred on full pixel (k i, k j)'s centre.

    col' = col / k + c and row' = row / k + c with c = (1 - 1/k) / 2, written into world_to_ndc
    (x' = a x + (a + 2c / W' - 1) w with a = W / (k W'), and likewise for y, which points up)."""
    width, height = -(-camera.width // factor), -(-camera.height // factor)
    c = 0.5 * (1.0 - 1.0 / factor)
    a = camera.width / (factor * width)
    b = camera.height / (factor * height)
    ndc = camera.world_to_ndc.copy()
    w_row = camera.world_to_ndc[3]
    ndc[0] = a * camera.world_to_ndc[0] + (a + 2.0 * c / width - 1.0) * w_row
    ndc[1] = b * camera.world_to_ndc[1] + (1.0 - b - 2.0 * c / height) * w_row
    return Camera(width=width, height=height, world_to_camera=camera.world_to_camera, world_to_ndc=ndc)


def downsample(g: GBuffer, factor: int, workers: int = 1) -> GBuffer:
    """The G-buffer of the traced pixels (every factor-th row and column, from the top-left)."""
    height, width = -(-g.height // factor), -(-g.width // factor)
    padded = (height + 2) * (width + 2)
    make = lambda shape, fill=0: np.full(shape, fill, np.float32)    # filled on threads: plain arrays
    small = GBuffer(width=width, height=height, valid=g.valid[::factor, ::factor].copy(),
                    position_pad=make((3, padded)), normal_pad=make((3, padded)),
                    radiance_pad=make((3, padded)) if g.radiance_pad is not None else None,
                    depth_pad=make((padded,), fill=np.inf), position_precision=g.position_precision,
                    camera_scale=g.camera_scale)
    pick = (slice(None), slice(None, None, factor), slice(None, None, factor))
    small.unpadded(small.position_pad)[:] = g.unpadded(g.position_pad)[pick]
    small.unpadded(small.normal_pad)[:] = g.unpadded(g.normal_pad)[pick]
    small.unpadded(small.depth_pad[None])[:] = g.unpadded(g.depth_pad[None])[pick]
    if g.radiance_pad is not None:
        target = small.unpadded(small.radiance_pad)

        def job(span):
            target[:, span[0]:span[1]] = _block_radiance(g, factor, span, width)

        rows = max(1, _BAND_ROWS // factor)
        run_threaded([(lo, min(height, lo + rows)) for lo in range(0, height, rows)], job, workers)
    return small


def _block_radiance(g: GBuffer, factor: int, span: tuple, width: int) -> np.ndarray:
    """(3, rows, w) mean radiance of each block's pixels that lie on the traced pixel's surface,
    for the traced rows span[0]..span[1] - 1."""
    top, bottom = span[0] * factor, min(g.height, span[1] * factor)
    height = span[1] - span[0]
    pad_h, pad_w = height * factor - (bottom - top), width * factor - g.width

    def blocks(planes, fill):
        planes = np.pad(planes[:, top:bottom], ((0, 0), (0, pad_h), (0, pad_w)), constant_values=fill)
        return planes.reshape(planes.shape[0], height, factor, width, factor)

    radiance = blocks(g.unpadded(g.radiance_pad), 0.0)
    normal = blocks(g.unpadded(g.normal_pad), 0.0)
    depth = blocks(g.unpadded(g.depth_pad[None]), np.inf)[0]
    centre_n = normal[:, :, :1, :, :1]
    centre_z = depth[:, :1, :, :1]
    with np.errstate(invalid="ignore"):
        # written out, not einsum (3x as long over these 5-D views), the same products and sums
        dot = normal[0] * centre_n[0] + normal[1] * centre_n[1] + normal[2] * centre_n[2]
        alike = (dot > 0.9) & (np.abs(depth - centre_z) <= PLANE_TOLERANCE * 5 * centre_z) & np.isfinite(depth)
    weight = alike.astype(np.float32)
    total = weight.sum(axis=(1, 3))
    summed = block_sums(radiance, weight, factor)
    return np.where(total > 0, summed / np.maximum(total, 1), radiance[:, :, 0, :, 0]).astype(np.float32)


def block_sums(values: np.ndarray, weight: np.ndarray, factor: int) -> np.ndarray:
    """(C, h, w) sums of values x weight over each factor x factor block, values (C, h, factor, w,
    factor), weight (h, factor, w, factor): numpy's own (values * weight).sum(axis=(2, 4)), bit
    for bit, in a fifth of its time. Its order is each block row left to right, then the rows
    top to bottom (numpy 1.26 and 2.x alike); a grid one column wide it sums as one run of
    factor^2 values, and there it is left to do so."""
    if values.shape[3] == 1:
        return (values * weight[None]).sum(axis=(2, 4))
    summed = None
    for a in range(factor):
        part = values[:, :, a] * weight[None, :, a]                     # (C, rows, w, factor)
        row = part[..., 0] + part[..., 1]
        for b in range(2, factor):
            row += part[..., b]
        if summed is None:
            summed = row
        else:
            summed += row
    return summed


def upsample(layers: np.ndarray, small: GBuffer, full: GBuffer, factor: int, workers: int = 1, ao_row: bool = True):
    """(C, H, W) layers at full resolution from (C, h, w) traced ones, and the (H, W) bool mask of
    geometry pixels with no alike traced neighbour (their values are 0: trace them).

    Full pixel (k i + a, k j + b) lies between traced pixels i, i + 1 (weights 1 - a/k, a/k) and
    j, j + 1 (1 - b/k, b/k). The full rows of one phase a read the traced rows as plain shifted
    slices, and their whole rows at once (every b: the traced columns gathered per full column),
    so that every array a job reads or writes is contiguous along rows.
    Background pixels keep AO 1 (row 0, when ao_row: the layers start with AO) and 0 elsewhere,
    as the kernel leaves them."""
    channels = layers.shape[0]
    height, width = full.height, full.width
    # every job sets its own rows first (memory.py: their pages are first written on the threads)
    out = np.empty((channels, height, width), np.float32)
    unresolved = np.empty((height, width), bool)
    grow = lambda a, fill: np.pad(a, [(0, 0)] * (a.ndim - 2) + [(0, 1), (0, 1)], constant_values=fill)
    s_nrm = grow(small.unpadded(small.normal_pad), 0.0)
    s_pos = grow(small.unpadded(small.position_pad), 0.0)
    s_layers = grow(layers, 0.0)
    f_pos, f_nrm, f_depth = full.unpadded(full.position_pad), full.unpadded(full.normal_pad), full.scene_depth()
    # Per full column: its left traced column j and the weight of j + dj at its phase b; per row
    # phase a, the float32 weight w_row(a) x w_col(b) of each neighbour (di, dj).
    phase_b = np.arange(width) % factor
    left = np.arange(width) // factor
    neighbour_cols = (left, left + 1)
    fraction = np.arange(factor) / factor
    row_weights, col_weights = (1 - fraction, fraction), (1 - fraction[phase_b], fraction[phase_b])
    pair_weights = [[[(row_weights[di][a] * col_weights[dj]).astype(np.float32) for dj in (0, 1)]
                     for di in (0, 1)] for a in range(factor)]

    def job(span):
        lo, hi = span                        # traced rows lo..hi, and the full rows between them
        # only the columns from the first traced column at or left of the band's geometry to its
        # last geometry pixel: outside them is background (sky, or outside a render border)
        columns = np.flatnonzero(full.valid[factor * lo:factor * hi].any(axis=0))
        out[:, factor * lo:factor * hi] = 0.0                # background; geometry is written below
        unresolved[factor * lo:factor * hi] = False
        if ao_row:
            out[0, factor * lo:factor * hi] = 1.0
        if not columns.size:
            return
        first, stop = columns[0] // factor * factor, columns[-1] + 1
        span_cols = slice(first, stop)
        # the neighbours' arrays for these rows, gathered once per full column (dj = 0, 1)
        q_rows = slice(lo, min(hi + 1, small.height + 1))
        gathered = [(s_nrm[:, q_rows].take(cols, axis=2), s_pos[:, q_rows].take(cols, axis=2),
                     s_layers[:, q_rows].take(cols, axis=2))
                    for cols in (cols[span_cols] for cols in neighbour_cols)]
        for a in range(factor):
            rows = slice(factor * lo + a, min(height, factor * hi + a), factor)
            valid = full.valid[rows, span_cols]
            count_r = valid.shape[0]
            if count_r == 0:
                continue
            p, n, z = f_pos[:, rows, span_cols], f_nrm[:, rows, span_cols], f_depth[rows, span_cols]
            # finite for any depth: a tiny one must not turn 0 x inf into NaN below
            inv_tol = np.where(valid, 1.0 / np.maximum(PLANE_TOLERANCE * np.where(valid, z, 1), 1e-30), 0)
            inv_tol = np.minimum(inv_tol, 1e30).astype(np.float32)
            acc, total = _alike_neighbours(p, n, inv_tol, gathered, [row_weights[di][a] for di in (0, 1)],
                                           pair_weights[a], span_cols, count_r, channels)
            resolved = valid & (total >= MIN_WEIGHT)
            band = np.divide(acc, total, out=np.zeros_like(acc), where=resolved)
            lost = valid & ~resolved
            if a == 0:   # the traced pixels themselves: their own values
                traced = first // factor
                band[:, :, ::factor] = s_layers[:, lo:lo + count_r, traced:traced + band[:, :, ::factor].shape[2]]
                lost[:, ::factor] = False
            if ao_row:
                band[0][~valid] = 1.0
            out[:, rows, span_cols] = band
            unresolved[rows, span_cols] = lost

    band_rows = max(1, _BAND_ROWS // factor)
    run_threaded([(lo, min(small.height, lo + band_rows)) for lo in range(0, small.height, band_rows)], job, workers)
    return out, unresolved


def _alike_neighbours(p, n, inv_tol, gathered, row_weights, pair_weights, span_cols, count_r, channels):
    """The (C, R, W) sum of the four traced neighbours' layers, each weighted by its bilinear
    weight x (normal alike: dot^NORMAL_POWER) x (on the pixel's tangent plane), and (R, W) the sum
    of those weights, for one row phase of a band (upsample)."""
    acc = np.zeros((channels,) + p.shape[1:], np.float32)
    total = np.zeros(p.shape[1:], np.float32)
    for di in (0, 1):
        if row_weights[di] == 0:
            continue
        q = slice(di, di + count_r)
        for dj in (0, 1):
            g_nrm, g_pos, g_layers = gathered[dj]
            q_n, q_p = g_nrm[:, q], g_pos[:, q]
            dot = n[0] * q_n[0] + n[1] * q_n[1] + n[2] * q_n[2]
            np.maximum(dot, 0, out=dot)
            for _ in range(NORMAL_POWER.bit_length() - 1):
                dot *= dot
            off_plane = n[0] * (q_p[0] - p[0]) + n[1] * (q_p[1] - p[1]) + n[2] * (q_p[2] - p[2])
            closeness = np.maximum(1 - np.abs(off_plane) * inv_tol, 0)
            # a neighbour of weight 0 (dj = 1 at phase b = 0) adds exactly 0: finite terms;
            # so does a background one, whose normal is 0 (GBuffer), its dot product too
            weight = pair_weights[di][dj][span_cols] * dot
            weight *= closeness
            total += weight
            acc += g_layers[:, q] * weight
    return acc, total
