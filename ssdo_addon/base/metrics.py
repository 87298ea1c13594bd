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


def interior_mask(geometry) -> np.ndarray:
    """Geometry pixels whose four neighbours are geometry too.

    `geometry` is an (H, W) bool mask, or an (H, W, 3) normal pass (zero off geometry). A
    silhouette pixel against the world mixes surface and sky: its reference colour is partly
    the background, which no diffuse-lighting method is asked to produce (measured on the
    benchmark's outdoor scene: these few pixels alone gave 0.12 relative RMSE to a
    reconstruction from the reference's own passes, 0.014 without them)."""
    geometry = np.asarray(geometry)
    if geometry.ndim == 3:
        geometry = np.any(geometry != 0, axis=-1)
    geometry = geometry.astype(bool)
    interior = geometry.copy()
    interior[1:] &= geometry[:-1]
    interior[:-1] &= geometry[1:]
    interior[:, 1:] &= geometry[:, :-1]
    interior[:, :-1] &= geometry[:, 1:]
    return interior
