"""The README's first image: the Cornell box with no diffuse bounce (left) and Render SSDO's finished
frame (right), both saved through the scene's view transform as Blender saves a render.

    .venv/bin/python docs/before_after.py          # writes docs/before_after.png (about a minute)

Both sides are 320x240 at 64 samples: the left is Cycles with 0 diffuse bounces, the right
`SSDO Combined` from `bpy.ops.ssdo.render()` at the scene's (default) SSDO settings.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

SIZE, SAMPLES, GAP = (320, 240), 64, 8


def main() -> int:
    import bpy
    import numpy as np
    import OpenImageIO as oiio

    from bench import blender_runs as blender
    from bench.frame_quality import open_scene

    with tempfile.TemporaryDirectory(prefix="ssdo_before_after_") as folder:
        scene = open_scene(blender, "cornell_box", *SIZE)
        scene.cycles.samples = SAMPLES
        scene.ssdo.pass_samples = SAMPLES
        bounces = scene.cycles.diffuse_bounces
        scene.cycles.diffuse_bounces = 0
        bpy.ops.render.render()
        left = os.path.join(folder, "left.png")
        bpy.data.images["Render Result"].save_render(left, scene=scene)
        scene.cycles.diffuse_bounces = bounces
        assert bpy.ops.ssdo.render() == {"FINISHED"}, scene.ssdo.last_report
        right = os.path.join(folder, "right.png")
        bpy.data.images["SSDO Combined"].save_render(right, scene=scene)
        sides = [oiio.ImageBuf(path).get_pixels(oiio.UINT8)[..., :3] for path in (left, right)]
        gap = np.full((SIZE[1], GAP, 3), 255, np.uint8)
        both = np.concatenate([sides[0], gap, sides[1]], axis=1)
        out = oiio.ImageOutput.create(str(ROOT / "docs" / "before_after.png"))
        out.open(str(ROOT / "docs" / "before_after.png"), oiio.ImageSpec(both.shape[1], both.shape[0], 3, oiio.UINT8))
        out.write_image(both)
        out.close()
    print(f"wrote {ROOT / 'docs' / 'before_after.png'}")
    return 0


if __name__ == "__main__":
    from bench import blender_runs

    blender_runs.run_as_script(main)
