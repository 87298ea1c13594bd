"""Forked workers never hang their caller and never outlive a call (parallel.run_jobs)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ssdo_addon.base import parallel

pytestmark = pytest.mark.skipif(not parallel.can_fork(), reason="workers are forked only on Linux")


def _children_of(pid: int) -> list[int]:
    children = []
    for stat in os.scandir("/proc"):
        if stat.name.isdigit():
            try:
                with open(f"/proc/{stat.name}/stat") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                children.append(int(stat.name))
    return children


def test_a_stuck_worker_is_stopped_with_an_error_instead_of_a_hang():
    parent = os.getpid()

    def run(job):
        if os.getpid() != parent:
            time.sleep(3600)          # a worker deadlocked (as a fork from a threaded process can)
        time.sleep(0.05)              # jobs are claimed as processes come free: leave the worker some

    start = time.monotonic()
    with pytest.raises(RuntimeError, match="finished no job in 1 s.*threads to 1"):
        parallel.run_jobs(range(8), run, workers=2, stall_seconds=1.0)
    assert time.monotonic() - start < 30
    assert _children_of(parent) == []


def test_a_failing_worker_is_an_error_and_the_others_are_reaped(capfd):
    parent = os.getpid()

    def run(job):
        if os.getpid() != parent:
            raise ValueError("a bug in a job")
        time.sleep(0.05)

    with pytest.raises(RuntimeError, match="failed"):
        parallel.run_jobs(range(9), run, workers=3)
    assert "ValueError: a bug in a job" in capfd.readouterr().err
    assert _children_of(parent) == []


def test_an_interrupt_in_this_process_stops_every_worker():
    parent = os.getpid()

    def run(job):
        if os.getpid() != parent:
            time.sleep(3600)
        else:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        parallel.run_jobs(range(4), run, workers=2)
    assert _children_of(parent) == []


def test_every_job_runs_once_whatever_the_worker_count():
    for workers in (1, 2, 3, 7):
        counts = parallel.shared_array((10,), np.int64)

        def run(job):
            counts[job] += 1

        progress = []
        parallel.run_jobs(range(10), run, workers=workers, progress=progress.append)
        assert counts.tolist() == [1] * 10 and progress[-1] == 1.0


def test_jobs_are_shared_by_claims_and_more_jobs_than_claims_all_run():
    """Each process takes the next group when it is free: a slow worker leaves the rest to the
    others; with more jobs than the claims pipe holds, jobs are claimed in groups."""
    parent = os.getpid()
    counts = parallel.shared_array((2,), np.int64)

    def run(job):
        counts[int(os.getpid() != parent)] += 1
        if os.getpid() != parent:
            time.sleep(0.2)

    parallel.run_jobs(range(40), run, workers=2)
    assert counts.sum() == 40 and counts[1] <= 3, counts.tolist()   # a fixed half would be 20
    many = parallel.shared_array((3 * parallel._MAX_CLAIMS + 5,), np.int64)

    def tick(job):
        many[job] += 1

    parallel.run_jobs(range(many.size), tick, workers=3)
    assert many.min() == many.max() == 1


def test_workers_and_threads_follow_the_cores_this_process_may_use():
    """A farm slot or container pinned to one core of a bigger machine: one worker and one band
    thread (os.cpu_count() counts the whole machine)."""
    import subprocess
    import sys

    script = ("import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
              "from ssdo_addon import SSDOSettings; from ssdo_addon.base.parallel import BAND_THREADS; "
              "print(SSDOSettings().worker_count, BAND_THREADS, SSDOSettings(threads=3).worker_count, os.cpu_count())")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True,
                          cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    workers, threads, asked, machine = map(int, done.stdout.split())
    assert (workers, threads, asked) == (1, 1, 3) and machine >= 1


def test_jobs_on_threads_run_once_each_report_progress_here_and_stop_at_the_first_error():
    """run_threaded (the compiled march's tiles, the banded stages): every job once, progress rising to 1 from
    the calling thread; an error is raised here and the jobs not started are dropped."""
    import threading

    caller = threading.get_ident()
    for workers in (1, 2, 3):
        counts = np.zeros(40, np.int64)

        def run(job):
            counts[job] += 1

        progress, callers = [], set()
        parallel.run_threaded(range(40), run, workers, lambda f: progress.append(f) or callers.add(
            threading.get_ident()))
        assert counts.tolist() == [1] * 40
        assert progress == sorted(progress) and progress[-1] == 1.0 and callers == {caller}

    started = []

    def failing(job):
        started.append(job)
        if job == 0:
            raise ValueError("tile 0 failed")
        time.sleep(0.01)

    with pytest.raises(ValueError, match="tile 0 failed"):
        parallel.run_threaded(range(200), failing, 2)
    assert len(started) < 200


@pytest.mark.skipif(not hasattr(os, "fork") or sys.platform == "win32", reason="forked workers, POSIX signals")
def test_a_kill_during_the_kernel_leaves_no_worker_and_only_this_processs_files_go(tmp_path):
    """The render command's immediate stop (pipeline/console.stopped_at_once) from inside run_jobs:
    its workers are killed with it, not left to finish their jobs, and of the half-written files
    in the output folder only this process's go (another task's of a similar pid stay)."""
    script = """
import os, sys, time
from ssdo_blender.pipeline import console
from ssdo_addon.base import parallel
out = sys.argv[1]
open(os.path.join(out, f".frame.staged-{os.getpid()}.exr"), "w").close()
open(os.path.join(out, f".frame.tmp-{os.getpid()}7.exr"), "w").close()
with console.stopped_at_once(out, "ssdo: stopped"):
    print("running", flush=True)
    parallel.run_jobs(range(64), lambda job: time.sleep(0.5), workers=3)
"""
    process = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "running"
    deadline = time.monotonic() + 30
    while len(_children_of(process.pid)) < 2:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    workers = _children_of(process.pid)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 130 and err.strip() == "ssdo: stopped", err
    assert sorted(p.name for p in tmp_path.iterdir()) == [f".frame.tmp-{process.pid}7.exr"]
    assert [pid for pid in workers if os.path.exists(f"/proc/{pid}")] == []
