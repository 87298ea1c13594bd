"""Using both cores: forked workers writing into shared memory.

Threads do not pay for the kernel. Its numpy calls are short (tens of microseconds, to stay in
cache), and on these machines handing the GIL between two threads costs about as much as one
call: measured, two threads ran the kernel no faster than one. Forked processes share nothing
but the output arrays, so they scale. Jobs write disjoint parts of arrays made by
`shared_array` before the fork; each job's arithmetic is the same wherever it runs, so the
result is bit-identical for any worker count.

The stages over bands of whole rows (the G-buffer, the traced grid's radiance, the upsampler,
file casts and previews) make long calls and run on threads (run_threaded, over_row_bands),
writing plain arrays: there a fork's few milliseconds cost more than they save.

Where fork is unavailable (Windows, macOS here) or unwise (a worker count of 1), jobs run in this
process. The compiled march (compiled_march.py) is the exception to the first paragraph: its tiles
spend most of their time in compiled loops that release the GIL, so they run on threads
(run_threaded), on every platform: as fast as forks on Linux (1080p default: 0.98-1.08 s
against 0.94-1.25 s), and both cores where there is no fork.

Why fork, in a process that may have threads (Blender's): Python's multiprocessing guidance is that
a child forked from a threaded process may deadlock on a lock another thread held at the fork, and
that spawn or forkserver are the safe start methods. Those start a fresh interpreter, which shares
no anonymous memory and would need every job's context pickled to it: the kernel's tiles read
whole-frame arrays, so a fresh worker would copy the frame (and lose the measured scaling). The
workers here touch only numpy on arrays that exist before the fork (no BLAS: the kernel calls
einsum, whose loops start no threads, no I/O, no logging), so the locks that deadlock forked
children are not taken. In case one is anyway, the parent never waits without a limit: a worker
that finishes no job for STALL_SECONDS is killed and the run fails with a RuntimeError that says
to set threads to 1, rather than hanging Blender's UI or a farm task. The arithmetic of a job does
not depend on the process that runs it, so every worker count gives the same bits.

Ctrl-C and SIGTERM: a worker dies of either at once and silently; the parent (which gets Ctrl-C too,
as the terminal signals the whole process group) kills and reaps every worker still running and
raises KeyboardInterrupt, so the caller prints the one line. Nothing outlives `run_jobs`.
"""

from __future__ import annotations

import mmap
import os
import select
import signal
import sys
import time
import traceback
import warnings

import numpy as np

# Linux's MAP_NORESERVE (Python 3.11's mmap module has no name for it; 0x4000 on x86 and ARM):
# pages are committed as they are written, not when the mapping is made.
_MAP_NORESERVE = getattr(mmap, "MAP_NORESERVE", 0x4000 if sys.platform.startswith("linux") and os.uname().machine
                         in ("x86_64", "aarch64", "arm64", "i686") else 0)


def shared_array(shape, dtype=np.float32, fill=0, reserve: bool = True) -> np.ndarray:
    """An array in anonymous shared memory: writes by forked workers are seen by the parent.
    reserve False: for a bound far above what is written (Linux; only written pages count)."""
    dtype = np.dtype(dtype)
    nbytes = max(1, int(np.prod(shape)) * dtype.itemsize)
    flags = {} if reserve or not _MAP_NORESERVE else {"flags": mmap.MAP_SHARED | _MAP_NORESERVE}
    array = np.frombuffer(mmap.mmap(-1, nbytes, **flags), dtype=dtype, count=int(np.prod(shape))).reshape(shape)
    if fill != 0:
        array.fill(fill)
    return array


def can_fork() -> bool:
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def available_cores() -> int:
    """The cores this process may run on (a container's or a farm slot's share, where
    os.cpu_count() counts the whole machine's)."""
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    return max(1, len(cores) if cores else (os.cpu_count() or 1))


# Threads for whole-frame array work (casts, copies, per-pixel maps of the file I/O and previews):
# one numpy call over a band of a few hundred rows runs long enough, with the GIL released, for
# threads to pay, unlike the kernel's short calls (module doc). The result is the same elementwise.
BAND_THREADS = min(4, available_cores())


def run_threaded(jobs, run, workers: int, progress=None) -> None:
    """run(job) for every job on `workers` threads, progress(fraction) from this thread as jobs
    finish: for stages over bands of whole rows (the G-buffer, the traced grid, the upsampler),
    whose numpy calls run long enough with the GIL released that threads pay, without a fork's
    cost (a few ms each) or shared memory; and for the compiled march's tiles (compiled_march.py),
    whose loops release the GIL, so that they use every core on any platform (no fork on Windows
    and macOS). Each job's arithmetic is its own, so any thread count gives the same bits. The
    first error to happen is raised here; on it, and on Ctrl-C, the jobs not started are dropped
    and the running ones finish."""
    jobs = list(jobs)
    workers = max(1, min(workers, len(jobs)))
    if workers == 1:
        for done, job in enumerate(jobs, 1):
            run(job)
            if progress:
                progress(done / len(jobs))
        return
    from concurrent.futures import ThreadPoolExecutor, as_completed

    pool = ThreadPoolExecutor(workers)
    try:
        futures = [pool.submit(run, job) for job in jobs]
        for done, future in enumerate(as_completed(futures), 1):
            future.result()
            if progress:
                progress(done / len(jobs))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# Rows per block of the whole-frame maps (over_row_bands): a block's temporaries stay in cache and
# their memory is reused, where a band per thread (half a 1080p frame, tens of MB) was fresh pages
# every time (the EXR's half-float cast 0.078 -> 0.044 s at 1080p).
BAND_ROWS = 64


def over_row_bands(height: int, work, threads: int = BAND_THREADS, rows: int = BAND_ROWS) -> None:
    """work(rows) for blocks of `rows` rows covering range(height), on up to `threads` threads."""
    threads = max(1, min(threads, height // 64))
    run_threaded([slice(first, min(height, first + rows)) for first in range(0, height, rows)], work, threads)


# A worker that finishes no job for this long is taken for stuck (see the module docstring) and the
# run fails with an error instead of hanging its caller, Blender's UI included. One job is a tile of
# at most a few thousand pixels: well under a second even at 256 samples on these machines.
STALL_SECONDS = 120.0
# How often a waiting parent looks for a worker that died without a word (its exit wakes it anyway
# once the last worker is gone).
_REAP_SECONDS = 0.5
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
# A worker's exit status when it was interrupted before its Ctrl-C handler was reset.
_EXIT_INTERRUPTED = 130
# Jobs are claimed in at most this many groups: each claim is 4 bytes read from a pipe filled
# before the fork, and a pipe holds 64 KB.
_MAX_CLAIMS = 4096


def run_jobs(jobs, run, workers: int, progress=None, stall_seconds: float = STALL_SECONDS) -> None:
    """Call run(job) for every job, over `workers` processes; progress(fraction) in this one.

    Every process claims the next group of jobs when it is free, so none waits for another's fixed
    share (tiles differ in cost: a split fixed in advance left the parent 0.04-0.18 s idle per stage
    at 1080p); a finished group wakes the parent through a pipe, so the last one costs no polling.

    Raises what this process's share raised (KeyboardInterrupt on Ctrl-C or SIGTERM, after every
    worker is gone), KeyboardInterrupt when a worker was stopped by either signal, and RuntimeError
    when a worker failed (its traceback printed), died, or made no progress for stall_seconds."""
    jobs = list(jobs)
    workers = max(1, min(workers, len(jobs)))
    if workers == 1 or not can_fork():
        for done, job in enumerate(jobs, 1):
            run(job)
            if progress:
                progress(done / len(jobs))
        return

    per_claim = -(-len(jobs) // _MAX_CLAIMS)
    groups = [jobs[first:first + per_claim] for first in range(0, len(jobs), per_claim)]
    done_counts = shared_array((workers,), np.int64)
    claims = _claims_pipe(len(groups))
    wake_read, wake_write = os.pipe()
    children = _LiveWorkers()
    try:
        for worker in range(1, workers):
            children[_fork_worker(groups, claims, wake_write, run, done_counts, worker)] = worker
        os.close(wake_write)
        wake_write = None
        for group in _claimed(groups, claims):
            for job in group:
                run(job)
                done_counts[0] += 1
            if progress:
                progress(min(1.0, int(done_counts.sum()) / len(jobs)))
        _wait_for(children, done_counts, len(jobs), progress, wake_read, stall_seconds)
    finally:
        for pid in list(children):    # interrupted or failed: no worker outlives the call
            _stop(pid)
            del children[pid]
        for fd in (claims, wake_read, wake_write):
            if fd is not None:
                os.close(fd)
    if progress:
        progress(1.0)


def _claims_pipe(count: int) -> int:
    """The read end of a pipe holding the group numbers 0..count-1, its write end closed: a read
    of 4 bytes claims the next group (a pipe read that small is never split), an empty read says
    none is left."""
    read, write = os.pipe()
    try:
        os.write(write, np.arange(count, dtype="<u4").tobytes())
    finally:
        os.close(write)
    return read


def _claimed(groups, claims: int):
    while len(claim := os.read(claims, 4)) == 4:
        yield groups[int.from_bytes(claim, "little")]


def _fork_worker(groups, claims, wake, run, done_counts, worker: int) -> int:
    """Fork one worker claiming groups of jobs; it counts each finished job in done_counts[worker]
    and writes a byte to `wake` after each group."""
    # Ctrl-C and SIGTERM stay blocked across the fork, so that a worker never runs the caller's
    # handler (which raises KeyboardInterrupt and would print a traceback from the worker).
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        with warnings.catch_warnings():
            # Python 3.12+ warns about fork in a threaded process (Blender has threads); the
            # child runs numpy only and exits without returning into the caller's code.
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:
            _worker(groups, claims, wake, run, done_counts, worker, blocked)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
    return pid


def _worker(groups, claims, wake, run, done_counts, worker: int, mask) -> None:
    """The child: run the groups it claims and leave by os._exit, never returning into the
    caller's code. Ctrl-C and SIGTERM end it at once and silently (the parent says what happened,
    once)."""
    status = 0
    try:
        for signum in _STOP_SIGNALS:
            signal.signal(signum, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for group in _claimed(groups, claims):
            for job in group:
                run(job)
                done_counts[worker] += 1
            os.write(wake, b".")
    except KeyboardInterrupt:
        status = _EXIT_INTERRUPTED
    except BaseException:
        traceback.print_exc()
        status = 1
    finally:
        os._exit(status)


def _wait_for(children: dict, done_counts, total: int, progress, wake: int, stall_seconds: float) -> None:
    """Reap every worker in `children` (pid -> worker index), removing each as it is reaped. A
    byte on `wake` is a finished group; an empty read, every worker gone."""
    last_counts, last_change = done_counts.copy(), time.monotonic()
    failed, interrupted, open_ = [], False, True
    while children:
        for pid in list(children):
            reaped, status = os.waitpid(pid, 0 if not open_ else os.WNOHANG)
            if reaped == 0:
                continue
            del children[pid]
            if os.WIFSIGNALED(status) and os.WTERMSIG(status) in _STOP_SIGNALS \
                    or os.WIFEXITED(status) and os.WEXITSTATUS(status) == _EXIT_INTERRUPTED:
                interrupted = True
            elif os.WIFSIGNALED(status):
                failed.append(f"worker {pid} was killed by signal {os.WTERMSIG(status)}")
            elif os.WEXITSTATUS(status) != 0:
                failed.append(f"worker {pid} failed (see the messages above)")
        if not children:
            break
        if not np.array_equal(done_counts, last_counts):
            last_counts, last_change = done_counts.copy(), time.monotonic()
            if progress:
                progress(min(1.0, int(done_counts.sum()) / total))
        elif time.monotonic() - last_change > stall_seconds:
            stuck = ", ".join(str(pid) for pid in children)
            raise RuntimeError(f"SSDO worker process(es) {stuck} finished no job in {stall_seconds:g} s and "
                               "were stopped (a process forked from a threaded one can deadlock); "
                               "set threads to 1 to light in this process")
        if open_ and select.select([wake], [], [], _REAP_SECONDS)[0]:
            open_ = bool(os.read(wake, 4096))     # empty: every worker has closed it, by exiting
    if interrupted:
        raise KeyboardInterrupt
    if failed:
        raise RuntimeError(f"SSDO worker process(es) failed: {'; '.join(failed)}")


class _LiveWorkers(dict):
    """pid -> worker index of one run_jobs call's workers, each listed in _LIVE while it runs."""

    def __setitem__(self, pid, worker):
        _LIVE.add(pid)
        super().__setitem__(pid, worker)

    def __delitem__(self, pid):
        _LIVE.discard(pid)
        super().__delitem__(pid)


_LIVE: set = set()   # every worker of this process not yet reaped


def stop_workers() -> None:
    """Kill and reap every worker of this process now: for a process about to leave at once (a
    farm's kill during the kernel), whose run_jobs will never reach its own clean-up."""
    for pid in list(_LIVE):
        _stop(pid)
        _LIVE.discard(pid)


def _stop(pid: int) -> None:
    """Kill a worker that is still running and reap it (it writes only shared memory)."""
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    while True:
        try:
            os.waitpid(pid, 0)
            return
        except InterruptedError:
            continue
        except ChildProcessError:
            return
        except KeyboardInterrupt:   # a second Ctrl-C while reaping: still reap, then stop
            continue
