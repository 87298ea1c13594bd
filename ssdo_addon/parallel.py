"""Using both cores: forked workers writing into shared memory.

Threads do not pay here. The kernel's numpy calls are short (tens of microseconds, to stay in
cache), and on these machines handing the GIL between two threads costs about as much as one
call: measured, two threads ran the kernel no faster than one. Forked processes share nothing
but the output arrays, so they scale. Jobs write disjoint parts of arrays made by
`shared_array` before the fork; each job's arithmetic is the same wherever it runs, so the
result is bit-identical for any worker count.

Where fork is unavailable (Windows) or unwise (a worker count of 1), jobs run in this process.
"""

from __future__ import annotations

import mmap
import os
import sys
import traceback
import warnings

import numpy as np


def shared_array(shape, dtype=np.float32, fill=0) -> np.ndarray:
    """An array in anonymous shared memory: writes by forked workers are seen by the parent."""
    dtype = np.dtype(dtype)
    nbytes = max(1, int(np.prod(shape)) * dtype.itemsize)
    array = np.frombuffer(mmap.mmap(-1, nbytes), dtype=dtype, count=int(np.prod(shape))).reshape(shape)
    if fill != 0:
        array.fill(fill)
    return array


def can_fork() -> bool:
    return hasattr(os, "fork") and sys.platform.startswith("linux")


def run_jobs(jobs, run, workers: int, progress=None) -> None:
    """Call run(job) for every job, over `workers` processes; progress(fraction) in this one."""
    jobs = list(jobs)
    workers = max(1, min(workers, len(jobs)))
    if workers == 1 or not can_fork():
        for done, job in enumerate(jobs, 1):
            run(job)
            if progress:
                progress(done / len(jobs))
        return

    done_counts = shared_array((workers,), np.int64)
    children = []
    for worker in range(1, workers):
        with warnings.catch_warnings():
            # Python 3.12+ warns about fork in a threaded process (Blender has threads); the
            # child runs numpy only and exits without returning into the caller's code.
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:  # child: run its share, never return into the caller's code
            status = 0
            try:
                for job in jobs[worker::workers]:
                    run(job)
                    done_counts[worker] += 1
            except BaseException:
                traceback.print_exc()
                status = 1
            finally:
                os._exit(status)
        children.append(pid)

    error = None
    try:
        for job in jobs[0::workers]:
            run(job)
            done_counts[0] += 1
            if progress:
                progress(min(1.0, int(done_counts.sum()) / len(jobs)))
    except BaseException as exc:
        error = exc
    failed = []
    for pid in children:
        _, status = os.waitpid(pid, 0)
        if status != 0:
            failed.append(pid)
    if error is not None:
        raise error
    if failed:
        raise RuntimeError(f"{len(failed)} SSDO worker process(es) failed; see the messages above")
    if progress:
        progress(1.0)
