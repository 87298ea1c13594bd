"""Frame-sized arrays whose memory costs no more than it must to touch, and whether a frame fits.

numpy 1.x (the numpy of Blender 4.x and of bpy on Python 3.11) makes np.zeros with calloc and
asks the kernel for transparent huge pages only for np.empty's memory: every 4 KB page of a
zeroed array then faults when it is first written. A fault costs about 2.3 us on these machines,
so a 1080p stack of six float32 layers (50 MB) took 30 ms to fill from np.zeros and 5 ms from
np.empty and a fill. numpy 2 marks both alike; there the two are the same.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import SSDOInputError


def zeros(shape, dtype=np.float32) -> np.ndarray:
    """np.zeros(shape, dtype) in memory that gets huge pages (module doc); the same values."""
    out = np.empty(shape, dtype)
    out.fill(0)
    return out


# Peak memory the lighting takes per frame pixel at the defaults (3840x2160 in one process:
# 1.36 GB resident, docs/benchmark.md), and per context-view cell (1920x1080 with Auto Context's
# 25 %, 720x406 cells: 150 MB more). A frame is refused when its lighting alone could not fit.
LIGHTING_BYTES_PER_PIXEL = 164
CONTEXT_BYTES_PER_CELL = 513


def available_memory() -> int | None:
    """Bytes this machine can give a process now without swapping (MemAvailable on Linux, the free
    physical pages elsewhere on POSIX), or None where that is not known."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def lighting_memory(width: int, height: int, context_cells: int = 0) -> int:
    """About the peak bytes lighting a width x height frame takes (with a context view's cells)."""
    return int(width) * int(height) * LIGHTING_BYTES_PER_PIXEL + int(context_cells) * CONTEXT_BYTES_PER_CELL


def check_frame_fits(width: int, height: int, context_cells: int = 0, what: str = "the frame",
                     available: int | None = None) -> None:
    """An SSDOInputError, before any render, where lighting the frame could not fit in the memory
    this machine has free: a resolution percentage typed one zero too many must not fill the disk
    and swap for minutes before failing."""
    available = available_memory() if available is None else available
    needed = lighting_memory(width, height, context_cells)
    if available is not None and needed > available:
        raise SSDOInputError(f"{what} is {width}x{height}: lighting it takes about {_size(needed)} of memory and "
                             f"this machine has {_size(available)} free; lower the resolution (or its %)")


def _size(count: int) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count / 1e3:.0f} kB"
