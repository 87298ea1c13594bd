"""The interleaved sample pattern: pattern_size^2 sets of N hemisphere directions and step lengths.

Pixel (row, col) uses set `(row % P) * P + (col % P)`. Neighbouring pixels therefore see
different directions, and the geometry-aware blur over a P x P block averages P^2 * N
directions per pixel for the price of N (interleaved sampling, Keller and Heidrich 2001, as the
SSDO paper uses). Within a set, directions are stratified (a rotated Fibonacci lattice over the
hemisphere, uniform in solid angle so that dw = 2 pi / N) and step lengths are stratified too.
Everything comes from one seeded generator: the same seed gives the same pattern.
The bitmask estimator's slices vary per pixel instead (`SlicePattern`).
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
    """Per-pixel slice directions and step jitter for the bitmask estimator.

    Pixel (col, row) turns its N slices, evenly spaced over [0, pi), by u of their spacing and
    jitters its march steps by v (plus the golden ratio per slice). u is interleaved gradient
    noise (Jimenez 2014) and v the same noise with rows and columns swapped, each shifted by a
    seeded offset. Along any row or column the noise steps by a near-golden fraction per pixel,
    so even a surface two pixels wide (a pillar, a window frame) sees its directions spread
    evenly over [0, 1) along its length, and the pattern never repeats a small tile: the
    denoiser's footprint averages many distinct directions. With one 4x4 tile of direction sets
    repeated over the frame, every tile carried the same error, which no blur removes and which
    moved wholesale with the seed (12-17% seed-to-seed in SSDO Indirect at the old defaults).
    """

    samples: int
    offset_u: float
    offset_v: float

    def at(self, cols: np.ndarray, rows: np.ndarray):
        """(angles (N, T) in [0, pi + pi/N), jitter (N, T) in (0, 1)) for pixels (cols, rows)."""
        cols, rows = cols.astype(np.float64), rows.astype(np.float64)
        u = np.mod(interleaved_gradient_noise(cols, rows) + self.offset_u, 1.0)
        v = np.mod(interleaved_gradient_noise(rows, cols) + self.offset_v, 1.0)
        index = np.arange(self.samples, dtype=np.float64)[:, None]
        angles = np.pi * (index + u[None, :]) / self.samples
        jitter = np.mod(v[None, :] + index * GOLDEN_FRACTION, 1.0)
        return angles, np.clip(jitter, 1e-3, 1.0 - 1e-3)


def interleaved_gradient_noise(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Jimenez (2014), "Next Generation Post Processing in Call of Duty: Advanced Warfare"."""
    return np.mod(52.9829189 * np.mod(0.06711056 * x + 0.00583715 * y, 1.0), 1.0)


def make_slices(samples: int, seed: int) -> SlicePattern:
    offset_u, offset_v = np.random.default_rng([seed, samples, 2]).random(2)
    return SlicePattern(samples=samples, offset_u=float(offset_u), offset_v=float(offset_v))
