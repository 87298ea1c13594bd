"""When the Bitmask march runs compiled (compiled_march.py): whether numba is there and works, set up
on a thread ahead of the first march, and whether compiling pays for a march of a given length.
The same bits either way; only the time differs.

The process has one CompiledSteps, the active one; `using` puts another in its place for a while
(with other costs, or a stand-in for numba's set-up), so a test or a benchmark gets a process's
first march without touching the process's own state."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import threading
from collections import deque
from dataclasses import dataclass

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
# The last marches' decisions a CompiledSteps keeps (for a report of why one was not compiled).
DECISIONS_KEPT = 64


@dataclass(frozen=True)
class Decision:
    """One march's choice: its receivers and slices, how long it waited for numba's set-up (None:
    no set-up was running), and whether it ran compiled."""

    receivers: int
    slices: int
    waited: float | None
    compiled: bool


def set_up_compiled_march() -> str | None:
    """Import numba and compile (or load) the march once; None where that worked, else why not
    ("" where numba is not installed: nothing to say)."""
    from . import compiled_march
    if compiled_march.numba is None:      # not installed, or broken
        return compiled_march.numba_failure or ""
    compiled_march.set_up()
    return None


class CompiledSteps:
    """numba's state in one process, and the costs that decide when compiling a march pays.

    set_up: what sets numba up (set_up_compiled_march); find_spec: how numba is looked for."""

    def __init__(self, pays_from: int = COMPILED_PAYS_FROM, step_saves: float = COMPILED_STEP_SAVES,
                 set_up=set_up_compiled_march, find_spec=importlib.util.find_spec):
        self.pays_from, self.step_saves = pays_from, step_saves
        self._set_up, self._find_spec = set_up, find_spec
        self.early_load: threading.Thread | None = None
        self.numba_missing = False      # found not installed by load_early: not looked for again
        self.set_up_done = False
        # Why numba could not be used (a broken install: llvmlite's library not loading, a numpy it
        # was not built for, a compile that failed), or None; the march then runs in NumPy.
        self.failure: str | None = None
        self.compiled_marches = 0       # a lighting that ran one says so (stats["compiled_march"])
        self.decisions: deque[Decision] = deque(maxlen=DECISIONS_KEPT)
        self._lock = threading.Lock()

    def load_early(self, settings=None, wait: bool = False) -> None:
        """Start importing numba and setting its compiler up on a thread, for a caller with other
        work to do first (the add-on's pass render): about 0.5-0.7 s of imports, once per process
        (the first time on a machine, about 8 s to compile the march), that would otherwise come
        before the first march, and after which every march the compiled steps can run is
        compiled whatever its size. Nothing for settings (SSDOSettings) of another mode than
        Bitmask, where numba is not installed or is switched off, or once started. wait: return
        once it is set up (a benchmark timing marches in a process that set numba up first).
        The thread imports only numba and compiled_march; the forked workers import nothing."""
        other_mode = settings is not None and settings.mode != "bitmask"
        if other_mode or self.numba_missing or (self.early_load is not None and not wait):
            return                   # (not installed, or started already)
        with self._lock:             # the render thread (Apply on Render) and the main thread
            if self.early_load is None and not switched_off():
                self.numba_missing = self._find_spec("numba") is None
                if not self.numba_missing:
                    # not a daemon: the interpreter's exit waits for it (Blender's quit too, up to a
                    # first compile's 8 s) instead of stopping it inside an import. Published once
                    # started: a march that finds it joins a running thread.
                    loader = threading.Thread(target=self.set_up, name="ssdo-load-numba")
                    loader.start()
                    self.early_load = loader
            started = self.early_load
        if wait and started is not None:
            started.join()

    def set_up(self) -> bool:
        """numba set up once; False, with `failure` said, where it is broken. Any exception: a
        broken numba must not stop a render that NumPy can light."""
        if self.set_up_done or self.failure is not None:
            return self.set_up_done
        try:
            failure = self._set_up()
        except Exception as error:
            failure = f"{type(error).__name__}: {error}"
        if failure is not None:
            self.failure = failure or None
            return False
        self.set_up_done = True
        return True

    def march_usable(self, ctx, receivers: int, workers: int) -> bool:
        """numba is installed, works (and is not switched off), the context (a
        bitmask.BitmaskContext) takes only branches the compiled steps have, and setting numba up
        pays: it is set up already in this process, or the march of `receivers` pixels is long
        enough to repay it (pays_from; the thin surfaces of a coarse trace, marched again at full
        resolution, are a few). Set up here, in the parent before any fork, so that the workers
        share the compiled code instead of each loading it.

        Where a thread is setting numba up (load_early), the march waits for it at most as long
        as compiling saves it (step_saves on `workers` cores), then takes the NumPy steps (the
        same bits) and leaves the thread to finish for the next march: numba's first compile on a
        machine takes about 8 s, which the first frame after an install need not wait for.
        Forking beside that thread is safe: the workers run numpy on arrays made before the fork
        and import nothing, and the thread's locks are numba's and its imports'."""
        half_slice_steps = receivers * 2 * ctx.slices.samples * (ctx.steps + ctx.context_steps)
        waited, compiled = None, False
        if not switched_off() and self.failure is None and (
                self.set_up_done or self.early_load is not None or half_slice_steps >= self.pays_from):
            if self.early_load is not None:
                waited = half_slice_steps * self.step_saves / max(1, workers)
                self.early_load.join(timeout=waited)
            if (self.early_load is None or not self.early_load.is_alive()) and self.set_up():
                from . import compiled_march
                compiled = compiled_march.usable(ctx)
        self.decisions.append(Decision(receivers, ctx.slices.samples, waited, compiled))
        self.compiled_marches += compiled
        return compiled


def switched_off() -> bool:
    return os.environ.get(COMPILED_SWITCH, "1") == "0"


_active = CompiledSteps()


def active() -> CompiledSteps:
    """The process's CompiledSteps (or the one `using` put in its place)."""
    return _active


@contextlib.contextmanager
def using(steps: CompiledSteps):
    """Within: `steps` decides and counts every march, in place of the process's own."""
    global _active
    kept, _active = _active, steps
    try:
        yield steps
    finally:
        _active = kept


def load_compiled_steps_early(settings=None, wait: bool = False) -> None:
    """The active CompiledSteps' load_early: numba set up on a thread ahead of the first march."""
    _active.load_early(settings, wait)
