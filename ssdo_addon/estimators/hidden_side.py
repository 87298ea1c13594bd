"""What a sender seen from behind sends (bitmask.py's docstring): its visible side's light scaled by
the frame's own first-order dependence of light on orientation, fitted over the frame. Shared by
the Bitmask march and the bounce transport, which reweights recorded claims with it."""

from __future__ import annotations

import numpy as np

from .sectors import TINY

HIDDEN_SIDES = ("fitted", "black", "visible")


# Geometry pixels the orientation fit reads, at most (evenly strided beyond that).
FIT_PIXELS = 1 << 16


def lighting_fit(g, radiance_pad=None, basis=None) -> np.ndarray:
    """(4,) float32 least-squares fit (solved in float64) of the senders' luminance as c0 + c . n over the frame's
    geometry pixels (at most FIT_PIXELS, evenly strided): the first-order (linear spherical-
    harmonic) dependence of the frame's light on orientation. Albedo varies from pixel to pixel
    too; only the ratio of the fit at two normals is used (add_senders). radiance_pad: what the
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
    towards /= np.maximum(np.sqrt(length), TINY)[:, None]
    return towards


def fitted_ratio(fit, visible_normal, towards) -> np.ndarray:
    """(K,) float32: fit(towards) / fit(visible normal), clipped to [0, 1] (hidden_side_factor)."""
    c0, c = fit[0], fit[1:]
    seen = c0 + (visible_normal[:, 0] * c[0] + visible_normal[:, 1] * c[1] + visible_normal[:, 2] * c[2])
    hidden = c0 + (towards[:, 0] * c[0] + towards[:, 1] * c[1] + towards[:, 2] * c[2])
    return np.clip(hidden / np.maximum(seen, TINY), 0.0, 1.0).astype(np.float32)
