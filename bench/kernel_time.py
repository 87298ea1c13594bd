"""Kernel wall time at a given resolution and sample count, on an analytic scene (no Blender).

    python bench/kernel_time.py                       # 1920x1080, the default settings, 1 and all workers
    python bench/kernel_time.py --mode classic --samples 16
    python bench/kernel_time.py --width 3840 --height 2160 --memory
    python bench/kernel_time.py --compare --command   # one run, interleaved: the default against
                                                      # Classic N=16 (both without the AO layer,
                                                      # as the product's default), bounce 0, AO
                                                      # asked, surfaces not connected, one bounce;
                                                      # then the whole `passes` command (--command)

Times are the median of --repeat runs of the lighting recipe (`recipe.light_passes` on passes whose
Diffuse Direct holds the world, as Blender's normal render, with a Diffuse Color pass, and no AO
layer unless a row says so, as the product's default: G-buffer preparation, estimator and its
bounces, denoiser; no file I/O). Compare numbers only within one run: these machines are noisy.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssdo_addon import SSDOSettings  # noqa: E402
from ssdo_addon.config.settings import MODES  # noqa: E402
from ssdo_addon.estimators.compiled_steps import COMPILED_SWITCH, load_compiled_steps_early  # noqa: E402
from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes  # noqa: E402
from ssdo_addon.options import OPTIONS  # noqa: E402
from ssdo_addon.scene.synthetic import room_scene  # noqa: E402

AO_LAYER_DEFAULT = next(option.default for option in OPTIONS if option.name == "ao_layer")


def peak_rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) / 1024
    return float("nan")


def room_passes(width, height):
    """(camera, passes) of the analytic room as a render hands them over, with a Diffuse Color
    pass (albedo 0.7), so that the default lights its bounces past the first as it does in Blender."""
    camera, scene = room_scene(width, height)
    albedo = np.where(scene.mask[..., None], np.float32(0.7), np.float32(0)) * np.ones(3, np.float32)
    return camera, replace(scene.as_render_passes(), diffuse_color=albedo)


def time_kernel(width, height, settings) -> float:
    """Seconds of one kernel run over the analytic room at this size (the benchmark's scaling table)."""
    camera, passes = room_passes(width, height)
    start = time.perf_counter()
    light_passes(passes, camera, settings, NORMAL_RENDER, ao=AO_LAYER_DEFAULT)
    return time.perf_counter() - start


def timed(passes, camera, settings, repeat, numpy_steps=False, **keywords):
    """(median seconds of `repeat` lightings, median seconds per stage) for one configuration;
    numpy_steps: the Bitmask march in NumPy even where numba is installed (compiled_march.py)."""
    runs, stages = [], {}
    for _ in range(repeat):
        switch = os.environ.pop(COMPILED_SWITCH, None)
        if numpy_steps:
            os.environ[COMPILED_SWITCH] = "0"
        try:
            start = time.perf_counter()
            result = light_passes(passes, camera, settings, NORMAL_RENDER, **keywords)
            runs.append(time.perf_counter() - start)
        finally:
            os.environ.pop(COMPILED_SWITCH, None)
            if switch is not None:
                os.environ[COMPILED_SWITCH] = switch
        for stage, seconds in result.stats["seconds"].items():
            stages.setdefault(stage, []).append(seconds)
    return statistics.median(runs), {stage: statistics.median(v) for stage, v in stages.items()}


def split(total, stages) -> str:
    """The stages' seconds, and the rest of the recipe (output copies, lit image, finished frame)."""
    rest = total - sum(stages.values())
    return ", ".join([f"{k} {v:.2f}" for k, v in stages.items()] + [f"finish {rest:.2f}"])


def compare(passes, camera, repeat, workers):
    """The issue's ratios, each configuration run in turn `repeat` times (interleaved, so that the
    machine's load drifts alike over all of them): medians and bests."""
    default = SSDOSettings(threads=workers)
    # numba (where installed) set up first, as the add-on does beside its pass render: a process
    # that lights one 1080p frame alone does not set it up (compiled_steps.COMPILED_PAYS_FROM)
    load_compiled_steps_early(wait=True)
    # the product's default asks for no AO layer (AO Layer off in the panel, on the command line and
    # on the farm); Classic is timed the same way
    product = {"ao": AO_LAYER_DEFAULT}
    cases = {
        "default": (default, product),
        # where numba is installed, the default's march is compiled (compiled_march.py): the same bits
        "default, NumPy steps": (default, {**product, "numpy_steps": True}),
        # the paper's estimator: one bounce, full resolution, its own blur only
        "Classic N=16": (SSDOSettings(threads=workers, mode="classic", samples=16, radius=1.0, resolution=1,
                                      smoothing=0, diffuse_bounces=1), product),
        "bounce 0, AO not asked": (default.with_(bounce=0.0), {"ao": False}),
        "bounce 0, AO asked": (default.with_(bounce=0.0), {"ao": True}),
        "AO asked": (default, {"ao": True}),
        "surfaces not connected": (default.with_(connect_surfaces=False), product),
        "one diffuse bounce": (default.with_(diffuse_bounces=1), product),
    }
    runs = {name: [] for name in cases}
    stages = {name: {} for name in cases}
    for _ in range(repeat):
        for name, (settings, keywords) in cases.items():
            total, stage = timed(passes, camera, settings, 1, **keywords)
            runs[name].append(total)
            for k, v in stage.items():
                stages[name].setdefault(k, []).append(v)
    # The median says what a run costs on this host as it was; the best of the interleaved runs
    # says what the code costs when the host's other jobs leave it alone (timeit's rule), the
    # ratio that moves least between runs on a shared machine.
    base, base_best = statistics.median(runs["default"]), min(runs["default"])
    for name in cases:
        total, best = statistics.median(runs[name]), min(runs[name])
        stage = {k: statistics.median(v) for k, v in stages[name].items()}
        print(f"  {name:24s} median {total:5.2f} s  {total / base:5.2f}x the default;  best {best:5.2f} s  "
              f"{best / base_best:5.2f}x  ({split(total, stage)})")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=int, default=1920)
    parser.add_argument("--height", type=int, default=1080)
    defaults = SSDOSettings()
    parser.add_argument("--samples", type=int, default=defaults.samples)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--mode", choices=MODES, default=defaults.mode)
    parser.add_argument("--steps", type=int, default=defaults.steps, help="march steps (marched and bitmask modes)")
    parser.add_argument("--resolution", type=int, default=None,
                        help="trace resolution divisor (0 auto, 1, 2, 4); default: the settings' (classic: 1)")
    parser.add_argument("--smoothing", type=int, default=None, help="a-trous levels (default: the settings'; classic: 0)")
    parser.add_argument("--workers", type=int, nargs="*", default=None,
                        help="worker counts to time (default: 1 and all cores)")
    parser.add_argument("--compare", action="store_true",
                        help="time, interleaved in one run, the default (no AO layer, as the product's) "
                             "against Classic N=16, the default with bounce 0, with AO asked, with surfaces "
                             "not connected and with one bounce")
    parser.add_argument("--command", action="store_true",
                        help="with --compare: then time the whole `passes` command at this size against its "
                             "lighting (bench/command_time.py), in the same run")
    parser.add_argument("--memory", action="store_true",
                        help="only report the peak resident memory of one single-process run (no timings)")
    args = parser.parse_args(argv)
    extra = {}
    if args.mode == "classic":   # the paper's estimator: full resolution, its own blur only
        extra.update(resolution=1, smoothing=0)
    if args.mode != "bitmask":   # the point estimators need a radius; Bitmask's default is the whole frame
        extra["radius"] = 1.0
    if args.resolution is not None:
        extra["resolution"] = args.resolution
    if args.smoothing is not None:
        extra["smoothing"] = args.smoothing

    camera, passes = room_passes(args.width, args.height)
    print(f"{args.width}x{args.height}, N={args.samples}, {args.mode} mode"
          f"{f', {args.steps} steps' if args.mode != 'classic' else ''}, {os.cpu_count()} CPUs")
    if args.compare:
        compare(passes, camera, args.repeat, args.workers[0] if args.workers else 0)
        if args.command:
            from bench.command_time import main as command_time

            command_time(args.width, args.height)
        return
    for workers in ([] if args.memory else args.workers or sorted({1, os.cpu_count() or 1})):
        for denoise in (False, True):
            settings = SSDOSettings(samples=args.samples, threads=workers, denoise=denoise,
                                    mode=args.mode, steps=args.steps, **extra)
            total, stages = timed(passes, camera, settings, args.repeat, ao=AO_LAYER_DEFAULT)
            print(f"  workers={workers} denoise={str(denoise):5s}  median {total:.2f} s  ({split(total, stages)})")
    if args.memory:
        if os.path.exists("/proc/self/clear_refs"):
            with open("/proc/self/clear_refs", "w") as refs:
                refs.write("5")  # reset the peak so it measures the kernel, not the scene set-up
        before = peak_rss_mb()
        light_passes(passes, camera, SSDOSettings(samples=args.samples, threads=1, mode=args.mode,
                                                  steps=args.steps, **extra), NORMAL_RENDER)
        print(f"  peak resident memory {peak_rss_mb():.0f} MB (inputs alone {before:.0f} MB)")


if __name__ == "__main__":
    main()
