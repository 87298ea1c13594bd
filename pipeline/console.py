"""What the engine prints while the add-on renders: shown in the UI and with `--verbose`, kept off
the terminal of batch commands, where Cycles' per-tile `Fra:` lines and its `Saved:` line for a
temporary file would drown the add-on's own progress (and read like the output)."""

from __future__ import annotations

import contextlib
import sys

from ssdo_addon.files import exr_io

_engine_output_shown = True   # off within batch_output(False): the batch command without --verbose
INTERRUPTED = False         # set by the batch command's SIGINT/SIGTERM handler


def on_interrupt(signum, frame):
    """Ctrl-C or a farm's kill: only sets the flag. Raised inside Blender (a render, an engine's
    set-up), a KeyboardInterrupt is printed and swallowed there, so the job stops at the next
    safe point instead (raise_if_interrupted: after each render, between stages and frames)."""
    global INTERRUPTED
    INTERRUPTED = True


def raise_if_interrupted() -> None:
    if INTERRUPTED:
        raise KeyboardInterrupt


@contextlib.contextmanager
def batch_output(verbose: bool):
    """Within: the engine's output shown only when `verbose` (the batch command's --verbose)."""
    global _engine_output_shown
    kept, _engine_output_shown = _engine_output_shown, verbose
    try:
        yield
    finally:
        _engine_output_shown = kept


@contextlib.contextmanager
def engine_output():
    """Run a render with Blender's stdout shown or, within batch_output(False), discarded.

    Blender writes from C, so the file descriptor itself is redirected, not sys.stdout."""
    sys.stdout.flush()
    with contextlib.nullcontext() if _engine_output_shown else exr_io.silenced(1):
        yield
        sys.stdout.flush()
    raise_if_interrupted()


def remove_blender_session_folder() -> None:
    """Blender makes a blender_* folder in the temp directory when bpy is imported and removes it
    in exit handlers that headless scripts skip or never reach (they can hang); remove it here."""
    import os
    import shutil

    bpy = sys.modules.get("bpy")
    folder = getattr(getattr(bpy, "app", None), "tempdir", "") if bpy is not None else ""
    if folder and os.path.basename(os.path.normpath(folder)).startswith("blender_"):
        shutil.rmtree(folder, ignore_errors=True)
