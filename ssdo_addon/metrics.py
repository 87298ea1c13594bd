"""Error of an image against a reference, over geometry pixels (shared by calibration and bench)."""

from __future__ import annotations

import numpy as np

# Below this reference energy a relative error means nothing (e.g. the Direct layer of a scene
# whose world is black): the metric is reported as not applicable (NaN).
MIN_REFERENCE_ENERGY = 1e-8


def relative_rmse(test, reference, mask=None) -> float:
    """sqrt(mean |test - ref|^2) / sqrt(mean |ref|^2) over the mask; NaN if the reference is ~0."""
    test, reference = np.asarray(test, np.float64), np.asarray(reference, np.float64)
    if test.shape != reference.shape:
        raise ValueError(f"shapes differ: {test.shape} vs {reference.shape}")
    if mask is not None:
        test, reference = test[mask], reference[mask]
    energy = np.mean(reference ** 2) if reference.size else 0.0
    if energy < MIN_REFERENCE_ENERGY:
        return float("nan")
    return float(np.sqrt(np.mean((test - reference) ** 2) / energy))
