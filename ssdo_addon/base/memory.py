"""Frame-sized arrays whose memory costs no more than it must to touch.

numpy 1.x (the numpy of Blender 4.x and of bpy on Python 3.11) makes np.zeros with calloc and
asks the kernel for transparent huge pages only for np.empty's memory: every 4 KB page of a
zeroed array then faults when it is first written. A fault costs about 2.3 us on these machines,
so a 1080p stack of six float32 layers (50 MB) took 30 ms to fill from np.zeros and 5 ms from
np.empty and a fill. numpy 2 marks both alike; there the two are the same.
"""

from __future__ import annotations

import numpy as np


def zeros(shape, dtype=np.float32) -> np.ndarray:
    """np.zeros(shape, dtype) in memory that gets huge pages (module doc); the same values."""
    out = np.empty(shape, dtype)
    out.fill(0)
    return out
