"""The interleaved sample pattern: pattern_size^2 sets of N hemisphere directions and step lengths.

Pixel (row, col) uses set `(row % P) * P + (col % P)`. Neighbouring pixels therefore see
different directions, and the geometry-aware blur over a P x P block averages P^2 * N
directions per pixel for the price of N (interleaved sampling, Keller and Heidrich 2001, as the
SSDO paper uses). Within a set, directions are stratified (a rotated Fibonacci lattice over the
hemisphere, uniform in solid angle so that dw = 2 pi / N) and step lengths are stratified too.
Everything comes from one seeded generator: the same seed gives the same pattern.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GOLDEN_FRACTION = 0.6180339887498949


@dataclass(frozen=True)
class SamplePattern:
    """Local-frame sample offsets, each array shaped (pattern_size^2, samples), float64.

    local_x, local_y, local_z: unit direction in the pixel's tangent frame (z along the normal,
        so local_z is cos(theta) and is always > 0).
    step: lambda / r_max, in (0, 1].
    """

    pattern_size: int
    local_x: np.ndarray
    local_y: np.ndarray
    local_z: np.ndarray
    step: np.ndarray
    cosine_weighted: bool = False

    @property
    def samples(self) -> int:
        return self.local_x.shape[1]

    def cos_sum(self) -> np.ndarray:
        """Sum of cos(theta) over each set's samples: the weight of a fully open hemisphere."""
        return self.local_z.sum(axis=1)


def make_pattern(samples: int, pattern_size: int, seed: int, cosine_weighted: bool = False) -> SamplePattern:
    """The sample sets; uniform in solid angle (the paper's dw = 2 pi / N), or cosine-weighted
    (density cos(theta) / pi, Malley's method) for the Marched estimator."""
    rng = np.random.default_rng([seed, samples, pattern_size])
    sets = pattern_size ** 2
    index = np.arange(samples, dtype=np.float64)
    rotation = rng.random((sets, 2))
    # Rank-1 (Fibonacci) lattice in [0,1)^2, Cranley-Patterson rotated per set.
    u = np.mod(index[None, :] / samples + rotation[:, :1], 1.0)
    v = np.mod(index[None, :] * GOLDEN_FRACTION + rotation[:, 1:], 1.0)
    if cosine_weighted:
        cos_theta = np.sqrt(np.maximum(1.0 - u, 1e-12))   # cos^2 uniform: density cos / pi
    else:
        cos_theta = 1.0 - u                  # uniform in solid angle; in (0, 1], never 0
    sin_theta = np.sqrt(np.maximum(0.0, 1.0 - cos_theta ** 2))
    phi = 2.0 * np.pi * v
    # Stratified step lengths: one per stratum of (0, 1], in a random order per set.
    strata = np.argsort(rng.random((sets, samples)), axis=1)
    step = (strata + 1.0 - rng.random((sets, samples))) / samples
    step = np.clip(step, 1e-3 / samples, 1.0)
    return SamplePattern(pattern_size=pattern_size,
                         local_x=sin_theta * np.cos(phi), local_y=sin_theta * np.sin(phi),
                         local_z=cos_theta, step=step, cosine_weighted=cosine_weighted)


def pattern_set_index(height: int, width: int, pattern_size: int) -> np.ndarray:
    """(H, W) int array: which sample set each pixel uses."""
    rows = np.arange(height) % pattern_size
    cols = np.arange(width) % pattern_size
    return (rows[:, None] * pattern_size + cols[None, :]).astype(np.int32)


@dataclass(frozen=True)
class SlicePattern:
    """Per-set slice directions for the bitmask estimator, each array (pattern_size^2, samples).

    angles: screen-space slice directions in [0, pi) (a slice covers both +d and -d).
    jitter: offset of the march steps along the slice, in (0, 1).
    Over a P x P block the P^2 sets' angles interleave evenly: set s rotates its N slices by
    (stratum(s) + u) / P^2 of the spacing pi / N, so the blur sees P^2 N distinct directions.
    """

    pattern_size: int
    angles: np.ndarray
    jitter: np.ndarray


def make_slices(samples: int, pattern_size: int, seed: int) -> SlicePattern:
    rng = np.random.default_rng([seed, samples, pattern_size, 2])
    sets = pattern_size ** 2
    rotation = (rng.permutation(sets) + rng.random(sets)) / sets
    angles = np.pi * (np.arange(samples)[None, :] + rotation[:, None]) / samples
    base = (rng.permutation(sets) + rng.random(sets)) / sets
    jitter = np.mod(base[:, None] + np.arange(samples)[None, :] * GOLDEN_FRACTION, 1.0)
    return SlicePattern(pattern_size=pattern_size, angles=angles, jitter=np.clip(jitter, 1e-3, 1.0 - 1e-3))
