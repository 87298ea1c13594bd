"""Geometry-aware blur over the interleaved sample pattern (the paper's noise removal), and an
edge-aware a-trous filter after it.

A separable filter whose taps give each of the pattern_size^2 sample sets the same total weight
(for P = 4: taps 1/2, 1, 1, 1, 1/2), so the structured noise of interleaved sampling cancels.
Each tap is weighted by how alike the two surfaces are, so light does not bleed across edges:

    w(p, q) = tap * max(0, n_p . n_q)^NORMAL_POWER * max(0, 1 - |z_p - z_q| / (DEPTH_TOLERANCE z_p))

Background pixels have zero normals, so their weight is zero and they are never mixed in.
Rows are filtered in bands, over both cores (see parallel.py); bands write disjoint rows. A small
grid (the traced grid at quarter resolution) filters its bands on threads: forked workers cost
more than they save there, and one process left the second core idle (0.08 s at 1080p).

The pattern blur removes the 4x4 tile but leaves the noise of one slice per pixel, in blotches of
the tile's size. `atrous` then smooths over a footprint that doubles with each level (Dammertz et
al. 2010: taps 1/16, 1/4, 3/8, 1/4, 1/16 spaced 1, 2, 4, ... pixels apart, each level separable),
stopped at geometric edges by the normal and by the distance of a neighbour from the pixel's
tangent plane, so slanted floors are smoothed along their length where a depth difference would
stop the filter. Its weights hold no light term: noise cannot steer it, and every sample set
keeps its share.
"""

from __future__ import annotations

import numpy as np

from ..base.parallel import run_jobs, run_threaded, shared_array

NORMAL_POWER = 8
DEPTH_TOLERANCE = 0.05
# A-trous: a neighbour this far from the pixel's tangent plane (fraction of its depth) weighs 0.
PLANE_TOLERANCE = 0.02
# Measured on the benchmark (half resolution, 2 slices): power 4 lowered the seed-to-seed noise on
# the faceted torus (4.1% -> 3.4%) but blurred its light across facets (error 0.0378 -> 0.0387);
# a third slice lowered it to 2.4% at no cost in error.
ATROUS_NORMAL_POWER = 8
ATROUS_TAPS = ((-2, 1 / 16), (-1, 1 / 4), (0, 3 / 8), (1, 1 / 4), (2, 1 / 16))
_BAND_ROWS = 64


def pattern_taps(pattern_size: int) -> list[tuple[int, float]]:
    """(offset, weight) pairs under which every sample set weighs the same."""
    if pattern_size <= 1:
        return [(0, 1.0)]
    half = pattern_size // 2
    if pattern_size % 2:
        return [(k, 1.0) for k in range(-half, half + 1)]
    return [(k, 0.5 if abs(k) == half else 1.0) for k in range(-half, half + 1)]


def _similarity(n_p, z_p, inv_tol_p, n_q, z_q, x_p=None, x_q=None):
    """Normal term x closeness: in depth, or (given positions x) off the tangent plane of p."""
    power = NORMAL_POWER if x_p is None else ATROUS_NORMAL_POWER
    dot = n_p[0] * n_q[0]
    dot += n_p[1] * n_q[1]
    dot += n_p[2] * n_q[2]
    np.maximum(dot, 0, out=dot)
    for _ in range(power.bit_length() - 1):
        np.multiply(dot, dot, out=dot)
    if x_p is None:
        closeness = np.abs(z_p - z_q)
    else:
        closeness = n_p[0] * (x_q[0] - x_p[0])
        closeness += n_p[1] * (x_q[1] - x_p[1])
        closeness += n_p[2] * (x_q[2] - x_p[2])
        np.abs(closeness, out=closeness)
    closeness *= inv_tol_p
    np.subtract(1.0, closeness, out=closeness)
    np.maximum(closeness, 0, out=closeness)
    dot *= closeness
    return dot


def _pass(values, normals, depth, inv_tol, taps, axis, positions=None):
    """One 1-D pass along image axis `axis` (0 rows, 1 columns) of arrays padded by the tap
    reach along that axis; the result is that much smaller on both sides."""
    pad = max(abs(k) for k, _ in taps)
    extent = depth.shape[axis] - 2 * pad

    def shifted(k):
        index = [slice(None), slice(None)]
        index[axis] = slice(pad + k, pad + k + extent)
        return tuple(index)

    centre = shifted(0)
    n_p, z_p, inv_p = normals[(slice(None),) + centre], depth[centre], inv_tol[centre]
    x_p = positions[(slice(None),) + centre] if positions is not None else None
    acc = np.zeros((values.shape[0],) + z_p.shape, np.float32)
    total = np.zeros(z_p.shape, np.float32)
    for k, tap in taps:
        q = shifted(k)
        x_q = positions[(slice(None),) + q] if positions is not None else None
        weight = _similarity(n_p, z_p, inv_p, normals[(slice(None),) + q], depth[q], x_p, x_q)
        weight *= np.float32(tap)
        total += weight
        acc += values[(slice(None),) + q] * weight
    np.maximum(total, 1e-20, out=total)
    acc /= total
    return acc


def geometry_aware_blur(channels: np.ndarray, normals: np.ndarray, depth: np.ndarray,
                        valid: np.ndarray, pattern_size: int, workers: int = 1, on_threads: bool = False) -> np.ndarray:
    """Blur (C, H, W) float32 channels over the sample pattern, edges kept.

    normals (3, H, W) unit (0 on background); depth (H, W) view depth; valid (H, W).
    Background pixels keep their input values. Memory beyond the output is one band's worth per
    worker. on_threads: the bands run on `workers` threads, one band each, not on processes (a
    small grid: module doc).
    """
    taps = pattern_taps(pattern_size)
    if len(taps) == 1:
        return channels.copy()
    return _separable(channels, normals, depth, None, valid, taps, DEPTH_TOLERANCE, workers, on_threads)


def atrous(channels: np.ndarray, normals: np.ndarray, positions: np.ndarray, depth: np.ndarray,
           valid: np.ndarray, levels: int, workers: int = 1, on_threads: bool = False) -> np.ndarray:
    """`levels` edge-aware a-trous levels over (C, H, W) channels (spacing 1, 2, 4, ... pixels).

    positions (3, H, W) camera-relative, in the same units as depth. Background keeps its input."""
    for level in range(levels):
        spacing = 1 << level
        taps = [(k * spacing, weight) for k, weight in ATROUS_TAPS]
        channels = _separable(channels, normals, depth, positions, valid, taps, PLANE_TOLERANCE, workers,
                              on_threads)
    return channels


def _separable(channels, normals, depth, positions, valid, taps, tolerance, workers, on_threads=False):
    """Rows, then columns, with `taps`; similarity in depth (positions None) or off the plane."""
    pad = max(abs(k) for k, _ in taps)
    channel_count, height, width = channels.shape
    forked = workers > 1 and not on_threads
    out = shared_array(channels.shape) if forked else np.empty(channels.shape, np.float32)

    def band(rows):
        lo, hi = rows
        if not valid[lo:hi].any():           # background alone keeps its input
            out[:, lo:hi] = channels[:, lo:hi]
            return
        top, bottom = max(0, lo - pad), min(height, hi + pad)
        local_rows = slice(top - lo + pad, bottom - lo + pad)
        local_shape = (hi - lo + 2 * pad, width + 2 * pad)
        inner = (local_rows, slice(pad, pad + width))
        keep = valid[top:bottom]
        values_l = np.zeros((channel_count,) + local_shape, np.float32)
        values_l[(slice(None),) + inner] = channels[:, top:bottom]
        normals_l = np.zeros((3,) + local_shape, np.float32)
        normals_l[(slice(None),) + inner] = np.where(keep, normals[:, top:bottom], 0)
        depth_l = np.zeros(local_shape, np.float32)
        depth_l[inner] = np.where(keep, depth[top:bottom], 0)
        positions_l = None
        if positions is not None:
            positions_l = np.zeros((3,) + local_shape, np.float32)
            positions_l[(slice(None),) + inner] = np.where(keep, positions[:, top:bottom], 0)
        inv_l = np.zeros(local_shape, np.float32)
        np.divide(1.0, tolerance * depth_l, out=inv_l, where=depth_l > 0)
        horizontal = _pass(values_l, normals_l, depth_l, inv_l, taps, axis=1, positions=positions_l)
        columns = slice(pad, pad + width)
        blurred = _pass(horizontal, normals_l[:, :, columns], depth_l[:, columns], inv_l[:, columns],
                        taps, axis=0, positions=positions_l[:, :, columns] if positions_l is not None else None)
        out[:, lo:hi] = np.where(valid[lo:hi], blurred, channels[:, lo:hi])

    # on threads, one band each: shorter bands' numpy calls hold the GIL too often for two threads
    # to pay (the 1080p default's grid: 0.070 s on one, 0.054 s on two at 64 rows, 0.040 s so)
    band_rows = max(_BAND_ROWS, 2 * pad, -(-height // workers) if on_threads and workers > 1 else 0)
    bands = [(lo, min(height, lo + band_rows)) for lo in range(0, height, band_rows)]
    (run_jobs if forked else run_threaded)(bands, band, workers)
    return out
