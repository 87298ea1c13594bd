"""The kernel alone on the analytic room, up the sizes and the samples and at a production size
against the paper's estimator: what the add-on costs with no Blender render around it."""

from __future__ import annotations

import sys
from pathlib import Path

from .config import PAPER, RESOLUTION_LADDER
from .ssdo_contenders import describe

ROOT = Path(__file__).resolve().parents[1]


def scaling(config, log) -> dict:
    sys.path.insert(0, str(ROOT))
    from ssdo_addon import SSDOSettings

    from .kernel_time import time_kernel

    defaults = SSDOSettings()

    def timed(width, height, samples):
        return time_kernel(width, height, defaults.with_(samples=samples))

    out = {"by_size": [], "by_samples": [], "settings": describe(defaults),
           "samples": defaults.samples}
    for width, height in config.scaling_sizes:
        out["by_size"].append((width, height, timed(width, height, defaults.samples)))
        log(f"scaling: {width}x{height} N={defaults.samples}: {out['by_size'][-1][2]:.2f} s")
    base = config.scaling_sizes[min(2, len(config.scaling_sizes) - 1)]
    for samples in config.scaling_samples:
        out["by_samples"].append((samples, timed(base[0], base[1], samples)))
    out["by_samples_size"] = base
    width, height = config.production_size
    paper = SSDOSettings(samples=16, radius=1.0, mode="classic", **PAPER)
    production = {"size": (width, height), "classic": time_kernel(width, height, paper),
                  "default": time_kernel(width, height, defaults)}
    for factor, label in RESOLUTION_LADDER:
        production[label] = time_kernel(width, height, defaults.with_(resolution=factor))
    out["production"] = production
    log(f"scaling: {width}x{height}: default {production['default']:.2f} s, Classic N=16 {production['classic']:.2f} s")
    if config.memory_check:
        import subprocess
        completed = subprocess.run([sys.executable, str(ROOT / "bench" / "kernel_time.py"), "--width", "3840",
                                    "--height", "2160", "--repeat", "1", "--memory"],
                                   capture_output=True, text=True)
        line = next((l for l in completed.stdout.splitlines() if "peak resident" in l), "")
        out["memory_4k_n32"] = line.strip()
        log(f"scaling: {line.strip()}")
    return out
