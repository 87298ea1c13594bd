"""Error metrics against a reference image, over geometry pixels only."""

from __future__ import annotations

import numpy as np

# relative_rmse and interior_mask live in the engine, which calibration uses too.
from ssdo_addon.base.metrics import MIN_REFERENCE_ENERGY, interior_mask, relative_rmse  # noqa: F401


def tonemap(image, exposure: float = 1.0):
    """Linear light -> display [0, 1] (clip after exposure), the LDR input FLIP expects."""
    linear = np.clip(np.nan_to_num(np.asarray(image, np.float32)) * exposure, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * np.power(linear, 1 / 2.4) - 0.055)


def flip_error(test, reference, mask=None) -> float:
    """Mean NVIDIA FLIP (LDR, sRGB after tonemap) over the mask: 0 identical, 1 worst."""
    import flip_evaluator

    ref_ldr = np.ascontiguousarray(tonemap(reference), np.float32)
    test_ldr = np.ascontiguousarray(tonemap(test), np.float32)
    error_map, _, _ = flip_evaluator.evaluate(ref_ldr, test_ldr, "LDR", inputsRGB=True, applyMagma=False)
    error_map = np.asarray(error_map, np.float64)
    if error_map.ndim == 3:
        error_map = error_map[..., 0]
    return float(error_map[mask].mean() if mask is not None else error_map.mean())


def reference_noise(half_a, half_b, mask=None) -> float:
    """Relative RMSE of the mean of two independent half-sample renders against the truth,
    estimated as ||A - B|| / 2 relative to the mean (the halves' errors are independent)."""
    a, b = np.asarray(half_a, np.float64), np.asarray(half_b, np.float64)
    mean = 0.5 * (a + b)
    if mask is not None:
        a, b, mean = a[mask], b[mask], mean[mask]
    energy = np.mean(mean ** 2)
    if energy < MIN_REFERENCE_ENERGY:
        return float("nan")
    return float(0.5 * np.sqrt(np.mean((a - b) ** 2) / energy))

