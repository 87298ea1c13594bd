"""Geometry-aware blur over the interleaved sample pattern (the paper's noise removal).

A separable filter whose taps give each of the pattern_size^2 sample sets the same total weight
(for P = 4: taps 1/2, 1, 1, 1, 1/2), so the structured noise of interleaved sampling cancels.
Each tap is weighted by how alike the two surfaces are, so light does not bleed across edges:

    w(p, q) = tap * max(0, n_p . n_q)^NORMAL_POWER * max(0, 1 - |z_p - z_q| / (DEPTH_TOLERANCE z_p))

Background pixels have zero normals, so their weight is zero and they are never mixed in.
Rows are filtered in bands, over both cores (see parallel.py); bands write disjoint rows.
"""

from __future__ import annotations

import numpy as np

from .parallel import run_jobs, shared_array

NORMAL_POWER = 8
DEPTH_TOLERANCE = 0.05
_BAND_ROWS = 64


def pattern_taps(pattern_size: int) -> list[tuple[int, float]]:
    """(offset, weight) pairs under which every sample set weighs the same."""
    if pattern_size <= 1:
        return [(0, 1.0)]
    half = pattern_size // 2
    if pattern_size % 2:
        return [(k, 1.0) for k in range(-half, half + 1)]
    return [(k, 0.5 if abs(k) == half else 1.0) for k in range(-half, half + 1)]


def _similarity(n_p, z_p, inv_tol_p, n_q, z_q):
    dot = n_p[0] * n_q[0]
    dot += n_p[1] * n_q[1]
    dot += n_p[2] * n_q[2]
    np.maximum(dot, 0, out=dot)
    for _ in range(NORMAL_POWER.bit_length() - 1):
        np.multiply(dot, dot, out=dot)
    closeness = np.abs(z_p - z_q)
    closeness *= inv_tol_p
    np.subtract(1.0, closeness, out=closeness)
    np.maximum(closeness, 0, out=closeness)
    dot *= closeness
    return dot


def _pass(values, normals, depth, inv_tol, taps, axis):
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
    acc = np.zeros((values.shape[0],) + z_p.shape, np.float32)
    total = np.zeros(z_p.shape, np.float32)
    for k, tap in taps:
        q = shifted(k)
        weight = _similarity(n_p, z_p, inv_p, normals[(slice(None),) + q], depth[q])
        weight *= np.float32(tap)
        total += weight
        acc += values[(slice(None),) + q] * weight
    np.maximum(total, 1e-20, out=total)
    acc /= total
    return acc


def geometry_aware_blur(channels: np.ndarray, normals: np.ndarray, depth: np.ndarray,
                        valid: np.ndarray, pattern_size: int, workers: int = 1) -> np.ndarray:
    """Blur (C, H, W) float32 channels over the sample pattern, edges kept.

    normals (3, H, W) unit (0 on background); depth (H, W) view depth; valid (H, W).
    Background pixels keep their input values. Memory beyond the output is one band's worth.
    """
    taps = pattern_taps(pattern_size)
    if len(taps) == 1:
        return channels.copy()
    pad = max(abs(k) for k, _ in taps)
    channel_count, height, width = channels.shape
    out = shared_array(channels.shape) if workers > 1 else np.empty(channels.shape, np.float32)

    def band(rows):
        lo, hi = rows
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
        inv_l = np.zeros(local_shape, np.float32)
        np.divide(1.0, DEPTH_TOLERANCE * depth_l, out=inv_l, where=depth_l > 0)
        horizontal = _pass(values_l, normals_l, depth_l, inv_l, taps, axis=1)
        columns = slice(pad, pad + width)
        blurred = _pass(horizontal, normals_l[:, :, columns], depth_l[:, columns], inv_l[:, columns],
                        taps, axis=0)
        out[:, lo:hi] = np.where(valid[lo:hi], blurred, channels[:, lo:hi])

    run_jobs([(lo, min(height, lo + _BAND_ROWS)) for lo in range(0, height, _BAND_ROWS)], band, workers)
    return out
