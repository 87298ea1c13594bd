"""What the engine prints while the add-on renders: shown in the UI and with `--verbose`, kept off
the terminal of batch commands, where Cycles' per-tile `Fra:` lines and its `Saved:` line for a
temporary file would drown the add-on's own progress (and read like the output)."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sys
import threading

from ssdo_addon.base.parallel import stop_workers
from ssdo_addon.files import exr_io

_engine_output_shown = True   # off within batch_output(False): the batch command without --verbose
INTERRUPTED = False         # set by the batch command's SIGINT/SIGTERM handler


def on_interrupt(signum, frame):
    """Ctrl-C or a farm's kill: only sets the flag. Raised inside Blender (a render, an engine's
    set-up), a KeyboardInterrupt is printed and swallowed there, so the job stops at the next
    safe point instead (raise_if_interrupted: after each render, between stages and frames).
    A SIGTERM is the stop watcher's alone where there is one (stopped_at_once): both would say so."""
    global INTERRUPTED
    if signum == signal.SIGTERM and _WATCHED:
        return
    INTERRUPTED = True


_WATCHED = False     # a watcher thread ends the process on a SIGTERM (stopped_at_once)


@contextlib.contextmanager
def stopped_at_once(out_dir: str, message: str):
    """Within: a first Ctrl-C stops the job at its next safe point (on_interrupt); a second, or a
    farm's SIGTERM, ends the process at once, even in the middle of a render that may not reach a
    safe point for minutes (a huge frame). Python's signal handlers run only between Blender's
    calls, so a thread watches the bytes Python's C-level handler writes as each signal arrives;
    before leaving it removes this process's half-written files in `out_dir` (each named with its
    pid: paths.staged, the PNG's and EXR's temporaries) and Blender's session folder, and says
    `message`. The kernel's forked workers restore the default handlers and write nothing there."""
    kept = {signum: signal.signal(signum, on_interrupt) for signum in (signal.SIGINT, signal.SIGTERM)}
    if sys.platform == "win32":      # set_wakeup_fd takes a socket there: the first Ctrl-C's safe points alone
        try:
            yield
        finally:
            _restore(kept)
        return
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)
    kept_fd = signal.set_wakeup_fd(write_end, warn_on_full_buffer=False)
    terminal = os.dup(2)             # the message reaches it while a render has stderr silenced
    watcher = threading.Thread(target=_watch_for_a_stop, args=(read_end, out_dir, message, terminal), daemon=True,
                               name="ssdo-stop")
    global _WATCHED
    watcher.start()
    _WATCHED = True
    try:
        yield
    finally:
        _WATCHED = False
        signal.set_wakeup_fd(kept_fd)
        _restore(kept)
        os.close(write_end)          # the watcher reads the end of the pipe and returns
        watcher.join(5)
        os.close(read_end)
        os.close(terminal)


def _restore(handlers: dict) -> None:
    for signum, handler in handlers.items():
        if handler is not None:      # None: one installed from C, which Python cannot put back
            signal.signal(signum, handler)


def _watch_for_a_stop(read_end: int, out_dir: str, message: str, terminal: int) -> None:
    interrupts = 0
    while True:
        try:
            received = os.read(read_end, 64)
        except OSError:
            return
        if not received:
            return
        for signum in received:
            interrupts += signum == signal.SIGINT
            if signum == signal.SIGTERM or interrupts >= 2:
                _leave_now(out_dir, message, terminal)


def _leave_now(out_dir: str, message: str, terminal: int) -> None:
    """Whatever fails on the way (a closed stderr, a worker already gone), the process ends."""
    try:
        stop_workers()                   # the kernel's forked workers, if it was lighting
        ours = re.compile(rf"^\..*\.(staged|tmp)-{os.getpid()}\.[^.]+$")     # paths.staged's, the EXR's and PNG's
        # the output folder, and a shot's records in it (OUT/.ssdo-shot/<job>/)
        folders = [out_dir] + [entry.path for entry in _entries(os.path.join(out_dir, ".ssdo-shot")) if entry.is_dir()]
        for folder in folders:
            for entry in _entries(folder):
                if ours.match(entry.name) and entry.is_file():
                    with contextlib.suppress(OSError):
                        os.unlink(entry.path)
        remove_blender_session_folder()
        sys.stdout.flush()
        os.write(terminal, f"{message}\n".encode())
    finally:
        os._exit(130)


def _entries(folder: str) -> list:
    try:
        return list(os.scandir(folder))
    except OSError:
        return []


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
    """Run a render with Blender's output shown or, within batch_output(False), discarded.

    Blender writes from C, so the file descriptor itself is redirected, not sys.stdout."""
    sys.stdout.flush()
    # stderr too: Eevee's GPU set-up prints EGL errors there that are harmless and not the user's
    with contextlib.nullcontext() if _engine_output_shown else exr_io.silenced(1), \
            contextlib.nullcontext() if _engine_output_shown else exr_io.silenced(2):
        yield
        sys.stdout.flush()
    raise_if_interrupted()


def remove_blender_session_folder() -> None:
    """Blender makes a blender_* folder in the temp directory when bpy is imported and removes it
    in exit handlers that headless scripts skip or never reach (they can hang); remove it here."""
    import shutil

    bpy = sys.modules.get("bpy")
    folder = getattr(getattr(bpy, "app", None), "tempdir", "") if bpy is not None else ""
    if folder and os.path.basename(os.path.normpath(folder)).startswith("blender_"):
        shutil.rmtree(folder, ignore_errors=True)
