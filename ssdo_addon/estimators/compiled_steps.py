"""When the Bitmask march runs compiled (compiled_march.py): whether numba is there and works, set up
on a thread ahead of the first march, and whether compiling pays for a march of a given length.
The same bits either way; only the time differs."""

from __future__ import annotations

import importlib.util
import os
import threading

# SSDO_COMPILED=0 in the environment: the NumPy steps even where numba is installed (compiled_march.py)
COMPILED_SWITCH = "SSDO_COMPILED"


# Half-slice steps from which a march is compiled in a process where numba is not set up yet:
# setting it up costs about 0.7 s of CPU (importing numba, its compiler's registries, loading the
# march from its cache), and a compiled step saves about 15 ns (26 -> 11 ns on the 2-core
# machine), so it pays from ~47 M steps; twice that, so that it pays where a frame is lit once
# (a 4K default traces about 115 M, a 1080p one 29 M: compiled where the process was set up
# beforehand, as the add-on does beside its pass render). The first time on a machine, numba
# compiles the march instead of loading it (about 8 s, once; kept in numba's cache).
COMPILED_PAYS_FROM = 100_000_000


# CPU seconds a compiled half-slice step saves (26 -> 11 ns, above): a march waits for numba's
# set-up, begun on a thread (load_compiled_steps_early), at most as long as compiling it saves.
COMPILED_STEP_SAVES = 15e-9


_early_load: threading.Thread | None = None


_numba_missing = False           # found not installed by load_compiled_steps_early: not looked for again


_early_load_lock = threading.Lock()


_numba_set_up = False


# Why numba could not be used in this process (a broken install: llvmlite's library not loading,
# a numpy it was not built for, a compile that failed), or None; the march then runs in NumPy.
numba_failure: str | None = None


# Marches this process has run compiled: a lighting that ran one says so (api's stats["compiled_march"]).
compiled_marches = 0


def count_march(compiled: bool) -> None:
    """One more march built, compiled or not (compiled_marches counts the compiled ones)."""
    global compiled_marches
    compiled_marches += bool(compiled)


def load_compiled_steps_early(settings=None, wait: bool = False) -> None:
    """Start importing numba and setting its compiler up on a thread, for a caller with other work
    to do first (the add-on's pass render): about 0.5-0.7 s of imports, once per process (the
    first time on a machine, about 8 s to compile the march), that would otherwise come before
    the first march, and after which every march the compiled steps can run is compiled whatever
    its size. Nothing for settings (SSDOSettings) of another mode than Bitmask, where numba is
    not installed or is switched off, or once started. wait: return once it is set up (a
    benchmark timing marches in a process that set numba up first).
    The thread imports only numba and compiled_march; the forked workers import nothing."""
    global _early_load, _numba_missing
    other_mode = settings is not None and settings.mode != "bitmask"
    if other_mode or _numba_missing or (_early_load is not None and not wait):
        return                       # (not installed, or started already: what the panel's redraws find)
    with _early_load_lock:           # the render thread (Apply on Render) and the main thread
        if _early_load is None and not _switched_off():
            _numba_missing = importlib.util.find_spec("numba") is None
            if not _numba_missing:
                # not a daemon: the interpreter's exit waits for it (Blender's quit too, up to a first
                # compile's 8 s) instead of stopping it inside an import. Published once started: a
                # march that finds it joins a running thread.
                loader = threading.Thread(target=_set_up_numba, name="ssdo-load-numba")
                loader.start()
                _early_load = loader
        started = _early_load
    if wait and started is not None:
        started.join()


def _switched_off() -> bool:
    return os.environ.get(COMPILED_SWITCH, "1") == "0"


def _set_up_numba() -> bool:
    """Import numba and compile (or load) the march once; False, with numba_failure said, where
    numba is broken. Any exception: a broken numba must not stop a render that NumPy can light."""
    global _numba_set_up, numba_failure
    if _numba_set_up or numba_failure is not None:
        return _numba_set_up
    try:
        from . import compiled_march
        if compiled_march.numba is None:      # not installed (nothing to say), or broken
            numba_failure = compiled_march.numba_failure
            return False
        compiled_march.set_up()
    except Exception as error:
        numba_failure = f"{type(error).__name__}: {error}"
        return False
    _numba_set_up = True
    return True


def compiled_march_usable(ctx, receivers: int, workers: int) -> bool:
    """numba is installed, works (and is not switched off), the context (a bitmask.BitmaskContext) takes only branches the
    compiled steps have, and setting numba up pays: it is set up already in this process, or the
    march of `receivers` pixels is long enough to repay it (COMPILED_PAYS_FROM; the thin surfaces
    of a coarse trace, marched again at full resolution, are a few). Set up here, in the parent
    before any fork, so that the workers share the compiled code instead of each loading it.

    Where a thread is setting numba up (load_compiled_steps_early), the march waits for it at most
    as long as compiling saves it (COMPILED_STEP_SAVES on `workers` cores), then takes the NumPy
    steps (the same bits) and leaves the thread to finish for the next march: numba's first
    compile on a machine takes about 8 s, which the first frame after an install need not wait
    for. Forking beside that thread is safe: the workers run numpy on arrays made before the fork
    and import nothing, and the thread's locks are numba's and its imports'."""
    if _switched_off() or numba_failure is not None:
        return False
    half_slice_steps = receivers * 2 * ctx.slices.samples * (ctx.steps + ctx.context_steps)
    if not _numba_set_up and _early_load is None and half_slice_steps < COMPILED_PAYS_FROM:
        return False
    if _early_load is not None:
        _early_load.join(timeout=half_slice_steps * COMPILED_STEP_SAVES / max(1, workers))
        if _early_load.is_alive():
            return False
    if not _set_up_numba():
        return False
    from . import compiled_march
    return compiled_march.usable(ctx)
