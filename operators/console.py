"""What the engine prints while the add-on renders: shown in the UI and with `--verbose`, kept off
the terminal of batch commands, where Cycles' per-tile `Fra:` lines and its `Saved:` line for a
temporary file would drown the add-on's own progress (and read like the output)."""

from __future__ import annotations

import contextlib
import os
import sys

SHOW_ENGINE_OUTPUT = True   # the batch command sets it from --verbose


@contextlib.contextmanager
def engine_output():
    """Run a render with Blender's stdout shown or, when SHOW_ENGINE_OUTPUT is off, discarded.

    Blender writes from C, so the file descriptor itself is redirected, not sys.stdout."""
    if SHOW_ENGINE_OUTPUT:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
