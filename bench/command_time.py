"""The whole `passes` command against its lighting, at 1920x1080 on the analytic room (no Blender).

    python -m bench.command_time            # two runs a case: wall seconds of the command, its lighting, the ratio

The command's own summary line gives the lighting's seconds; the rest is Python starting, reading
the pass EXR, writing the layers and the PNG. The cases: a ZIP input (as Blender writes its EXRs
by default) lit into the default ZIP output; the same into `--exr-codec none`; and an uncompressed
input (as the add-on's own pass render writes) into an uncompressed output: what the codecs cost.
Compare within one run: these machines are noisy.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ssdo_addon.files import exr_io
from ssdo_addon.scene.synthetic import room_scene

# (input codec, output codec or None for the default)
CASES = (("zip", None), ("zip", "none"), ("none", "none"))


def main(width: int = 1920, height: int = 1080, runs: int = 2) -> None:
    camera, scene = room_scene(width, height)
    albedo = np.where(scene.mask[..., None], np.float32([0.7, 0.6, 0.5]), 0).astype(np.float32)
    direct = np.where(scene.mask[..., None], np.float32([1.0, 1.0, 1.0]), 0).astype(np.float32)
    with tempfile.TemporaryDirectory(prefix="ssdo_command_time_") as folder:
        layers = {"Position": scene.position.astype(np.float32), "Normal": scene.normal.astype(np.float32),
                  "Diffuse Color": albedo, "Diffuse Direct": direct,
                  "Depth": np.where(scene.mask, 4.0, 1e10).astype(np.float32)[..., None]}
        sources = {codec: Path(folder) / f"room_{codec}.exr" for codec in {source for source, _ in CASES}}
        for codec, source in sources.items():
            exr_io.write_layers(source, layers, camera=camera, direct_has_world=True, codec=codec,
                                letters={"Position": "XYZ", "Normal": "XYZ", "Depth": "Z"})
        for run in range(runs):
            for source, output in CASES:
                start = time.perf_counter()
                done = subprocess.run([sys.executable, "-m", "ssdo_addon", "passes", str(sources[source]), "-o",
                                       str(Path(folder) / "out.exr"), "--preview", str(Path(folder) / "out.png")]
                                      + (["--exr-codec", output] if output else []),
                                      capture_output=True, text=True, check=True)
                total = time.perf_counter() - start
                lighting = float(re.search(r"geometry pixels, ([0-9.]+) s\)", done.stderr).group(1))
                print(f"{width}x{height} run {run + 1}, {source.upper()} input, {(output or 'zip').upper()} output: "
                      f"the whole command {total:.2f} s, its lighting {lighting:.2f} s, ratio {total / lighting:.2f}")


if __name__ == "__main__":
    main()
