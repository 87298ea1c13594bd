"""What a context view costs the lighting in memory and time: the default's lighting (four bounces,
one worker) at 1920x1080 on an analytic street whose facades run out of the frame, with a context
view of SHARE % around it (no Blender; Linux, for /proc/self's peak resident memory).

    python bench/context_memory.py 0 25 100 200     # each share in a process of its own

Prints, per share, the lighting's seconds and the peak resident memory it adds over what the scene's
set-up holds. Compare within one run: these machines are noisy.
"""

from __future__ import annotations

import gc
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np  # noqa: E402

from bench.kernel_time import peak_rss_mb  # noqa: E402
from ssdo_addon import SSDOSettings  # noqa: E402
from ssdo_addon.lighting.compute import compute_ssdo, trace_camera  # noqa: E402
from ssdo_addon.scene.context import ContextView, widened_camera  # noqa: E402
from ssdo_addon.scene.environment import UniformEnvironment  # noqa: E402
from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes  # noqa: E402

STREET = [Box((-50, -10, -1), (50, 200, 0), (0.5, 0.5, 0.5)), Box((-12, -10, 0), (-3, 200, 15), (0.6, 0.5, 0.4)),
          Box((3, -10, 0), (12, 200, 15), (0.4, 0.5, 0.6))]


def measure(share: float, width: int = 1920, height: int = 1080) -> str:
    camera = look_at_camera((0.0, -5.0, 1.7), (0.0, 20.0, 2.5), width, height, fov_deg=60.0).as_stored()
    frame = render_boxes(camera, STREET)
    settings = SSDOSettings(threads=1)
    context = None
    if share > 0:
        traced = trace_camera(camera, settings)
        wide = widened_camera(traced, round(share / 100 * traced.width), round(share / 100 * traced.height))
        wide = wide.as_stored()
        around = render_boxes(wide, STREET)
        context = ContextView(position=around.position, normal=around.normal, radiance=around.radiance,
                              mask=around.mask, camera=wide, albedo=np.full(around.position.shape, 0.5, np.float32))
    albedo = np.full(frame.position.shape, 0.5, np.float32)
    gc.collect()
    with open("/proc/self/clear_refs", "w") as refs:
        refs.write("5")                  # the peak from here on: the lighting's, not the set-up's
    before = peak_rss_mb()
    start = time.perf_counter()
    compute_ssdo(frame.position, frame.normal, camera, radiance=frame.radiance, mask=frame.mask,
                 environment=UniformEnvironment((0.0, 0.0, 0.0)), settings=settings, albedo=albedo, ao=False,
                 context=context)
    seconds = time.perf_counter() - start
    added = peak_rss_mb() - before
    where = f", context {context.camera.width}x{context.camera.height} cells" if context else ""
    return f"{width}x{height}, context view {share:.0f} %: {seconds:.2f} s, +{added:.0f} MB peak resident{where}"


def main(argv=None) -> None:
    shares = [float(s) for s in (argv if argv is not None else sys.argv[1:])] or [0.0, 25.0]
    if len(shares) == 1:
        print(measure(shares[0]), flush=True)
        return
    for share in shares:
        subprocess.run([sys.executable, __file__, str(share)], check=True)


if __name__ == "__main__":
    main()
