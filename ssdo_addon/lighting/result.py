"""What compute_ssdo returns: the layers and what was computed and skipped (the SKIP_* reasons
the summary line names)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Work a frame does not need, as the summary line names it after "skipped:" (stats["skipped"]).
SKIP_AO = "AO not asked"


SKIP_NO_LIGHT = "tracing (no world light to add and no light to bounce)"


SKIP_NO_GEOMETRY = "tracing (no geometry in the frame)"


SKIP_REUSED = "lighting (passes, camera, settings and world as the previous frame's: its layers reused)"


@dataclass
class SSDOResult:
    """Layers shaped (H, W, 3) / (H, W), float32, row 0 at the top, always finite.

    direct, indirect: light before albedo (multiply by Diffuse Color, as Blender's passes);
    ao: cosine-weighted visibility in [0, 1] (1 on background).
    stats: what was computed and skipped, and seconds per stage.
    """

    direct: np.ndarray
    indirect: np.ndarray
    ao: np.ndarray
    stats: dict = field(default_factory=dict)
