"""The Bitmask estimator's measure (bitmask.py's docstring): a slice's half-circle in 32 sectors of
equal cosine-weighted solid angle, the tables that map a sample's angle to its sector, and the
constants its march steps by. Below both the NumPy steps and the compiled ones, which read the
same tables."""

from __future__ import annotations

import math

import numpy as np

SECTORS = 32


# Table resolution: pseudo-angle a in [-2, 2] (see pseudo_angle) and gamma in [-pi/2, pi/2].
ANGLE_BINS = 512


GAMMA_BINS = 96


# Step t covers ((k + u) / steps) ** STEP_EXPONENT of the radius. Evenly spaced steps measured
# best on the benchmark (exponent 1.0: Cornell box 0.157, 1.5: 0.159, 2.0: 0.163 at 32 steps):
# the light lost between steps far out matters more than detail near the pixel.
STEP_EXPONENT = 1.0


# Steps past the frame's border into a context view, as a share of the steps within it: the
# context's cells are as coarse as the traced grid's, and what lies there is far.
CONTEXT_STEP_SHARE = 1.0 / 3.0


# Environment maps are looked up once per group of sectors (4 groups of 8).
ENV_GROUPS = 4


PLANE_TOLERANCE = np.float32(1e-5)


# Consecutive samples on one surface (one plane, or two that meet between them) cover the sectors
# between them too (connect_samples; settings.connect_surfaces). The tolerance is relative to the change
# of f (1 / depth; the depth for an orthographic camera) between the two samples; the floor
# relative to f itself (float32 positions rebuilt from depth keys).
CONNECT_TOLERANCE = np.float32(0.05)


CONNECT_FLOOR = np.float32(1e-4)


GAMMA_LIMIT = 0.5 * math.pi - 1e-3


TINY = np.float32(1e-30)


def _inner_integral(h, gamma):
    """F(h) = int_0^h cos(x - gamma) |sin x| dx (odd-symmetric pieces joined at 0)."""
    g = -np.cos(2.0 * h - gamma) / 4.0 + h * np.sin(gamma) / 2.0
    g0 = -np.cos(-gamma) / 4.0
    return np.where(h >= 0, g - g0, -(g - g0))


def _angle_of_pseudo(a):
    """Inverse of pseudo_angle for |xv| + |xe| = 1."""
    c = 1.0 - np.abs(a)                          # xv / (|xv| + |xe|)
    return np.arctan2(np.sign(a) * (1.0 - np.abs(c)), c)


def gamma_centres():
    return np.linspace(-GAMMA_LIMIT, GAMMA_LIMIT, GAMMA_BINS)


def _build_tables():
    """(sector boundary table, inverse CDF at the environment groups' centres, bit masks, popcounts)."""
    gamma = gamma_centres()[:, None]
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


def pseudo_angle(xv, xe, abs_xe, out):
    """A monotonic stand-in for atan2(xe, xv) over (-pi, pi]: sign(xe) (1 - xv / (|xv| + |xe|)),
    in [-2, 2]; 0 towards the camera, +-1 across the view, +-2 straight away from it. (0, 0)
    gives NaN: only a sample at the receiver itself, which the plane test rejects anyway.)"""
    np.abs(xv, out=out)
    out += abs_xe
    np.divide(xv, out, out=out)
    np.subtract(1.0, out, out=out)
    return np.copysign(out, xe, out=out)


def sector(xv, xe, abs_xe, table_base, scale, out):
    """The sector boundary (0..32) at the slice angle of (x . v, x . e): the table lookup every
    sample's front and back go through (abs_xe = |x . e|; out: a float32 scratch array)."""
    pseudo_angle(xv, xe, abs_xe, out=out)
    out *= scale
    out += table_base
    return BOUNDARY.take(out.astype(np.intp), mode="clip")
