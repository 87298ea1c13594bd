"""Kernel wall time at a given resolution and sample count, on an analytic scene (no Blender).

    python bench/kernel_time.py                       # 1920x1080, the default settings, 1 and all workers
    python bench/kernel_time.py --mode classic --samples 16
    python bench/kernel_time.py --width 3840 --height 2160 --memory

Times are the median of --repeat runs of the lighting recipe (`recipe.light_passes` on passes whose
Diffuse Direct holds the world, as Blender's normal render: G-buffer preparation, estimator and
denoiser; no file I/O). Compare numbers only within one run: these machines are noisy.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssdo_addon import SSDOSettings  # noqa: E402
from ssdo_addon.recipe import NORMAL_RENDER, light_passes  # noqa: E402
from ssdo_addon.settings import MODES  # noqa: E402
from ssdo_addon.synthetic import room_scene  # noqa: E402


def peak_rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM"):
                return int(line.split()[1]) / 1024
    return float("nan")


def time_kernel(width, height, settings) -> float:
    """Seconds of one kernel run over the analytic room at this size (the benchmark's scaling table)."""
    camera, scene = room_scene(width, height)
    start = time.perf_counter()
    light_passes(scene.as_render_passes(), camera, settings, NORMAL_RENDER)
    return time.perf_counter() - start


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

    camera, scene = room_scene(args.width, args.height)
    passes = scene.as_render_passes()
    del scene
    print(f"{args.width}x{args.height}, N={args.samples}, {args.mode} mode"
          f"{f', {args.steps} steps' if args.mode != 'classic' else ''}, {os.cpu_count()} CPUs")
    for workers in ([] if args.memory else sorted({1, os.cpu_count() or 1})):
        for denoise in (False, True):
            settings = SSDOSettings(samples=args.samples, threads=workers, denoise=denoise,
                                    mode=args.mode, steps=args.steps, **extra)
            runs = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                result = light_passes(passes, camera, settings, NORMAL_RENDER)
                runs.append(time.perf_counter() - start)
            stages = ", ".join(f"{k} {v:.2f}" for k, v in result.stats["seconds"].items())
            print(f"  workers={workers} denoise={str(denoise):5s}  median {statistics.median(runs):.2f} s  ({stages})")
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
