"""Where a screen-space bounce loses its light: the directions it counts open, or what its senders send.

    python -m bench.visibility_gap --scenes cornell_box window_interior [--samples 64] [--out FILE.md]

Render SSDO lights the sample scene as the frame benchmark sizes it (bench.frame_quality: its
defaults, the SSDO AO layer on). Cycles then renders its AO pass over the same pixels at a
distance past the whole scene: the exact cosine-weighted share of each receiver's hemisphere that
no surface blocks, what SSDO's AO layer estimates from the screen. Printed per scene, over the
interior pixels: both open shares, the share SSDO counts open where the scene is blocked (all a
fill of hidden senders' light could cover), and SSDO's Indirect against the converged reference's
(bench.frame_quality's, from its cache). A gap in visibility much smaller than the Indirect's says
the light is lost in what the blocked directions send, not in which directions are blocked.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from . import frame_quality as fq

# Cycles' AO distance: past any sample scene (the longest, the street, is about 60 m).
SCENE_WIDE = 1.0e4


def exact_open_share(blender, name, config, folder, samples: int) -> np.ndarray:
    """(H, W) Cycles' AO pass at SCENE_WIDE: the share of each pixel's hemisphere open to the sky,
    cosine-weighted, at the pass render's pixel centres (no pixel filter)."""
    from ssdo_addon.files import exr_io

    scene = fq.open_scene(blender, name, config.width, config.height)
    cycles = scene.cycles
    cycles.samples, cycles.use_adaptive_sampling, cycles.use_denoising = samples, False, False
    cycles.filter_width = 0.01
    layer = scene.view_layers[0]
    layer.use_pass_ambient_occlusion = layer.use_pass_position = True
    scene.world.light_settings.distance = SCENE_WIDE

    def read(path):
        exr = exr_io.open_exr(path)
        try:
            view_layer = exr_io.view_layers(exr)[0]
            return exr_io.read_pass(exr, [f"{view_layer}.AO.{c}" for c in "RGB"])[..., 0]
        finally:
            exr.close()

    share, _ = blender._render_to_exr(scene, folder, f"ao_{name}", read=read)
    return share


def measure(blender, name, config, folder, samples: int) -> dict:
    from ssdo_addon.base.metrics import interior_mask

    reference = fq.reference(blender, name, config, folder, print)
    run = fq.ssdo_frame(blender, name, config, filtered=False, ao=True)     # the pass render's pixels
    lighting, passes = run["lighting"], run["passes"]
    exact = exact_open_share(blender, name, config, folder, samples)
    interior = interior_mask(np.asarray(passes.mask, bool))
    ssdo_open = np.asarray(lighting.ao, np.float64)[interior]
    exact = exact[interior].astype(np.float64)
    luminance = np.array([0.2126, 0.7152, 0.0722])
    ssdo_indirect = float(np.mean(lighting.indirect[interior] @ luminance))
    reference_indirect = float(np.mean(reference["indirect"][interior] @ luminance))
    return dict(scene=name, ssdo_open=float(ssdo_open.mean()), exact_open=float(exact.mean()),
                open_but_blocked=float(np.clip(ssdo_open - exact, 0, 1).mean()),
                blocked_but_open=float(np.clip(exact - ssdo_open, 0, 1).mean()),
                indirect_ratio=ssdo_indirect / max(reference_indirect, 1e-12))


def table(rows, samples: int) -> list[str]:
    lines = [f"Interior pixels, {fq.FULL.width}x{fq.FULL.height}, Cycles' AO pass at {samples} samples, "
             f"distance {SCENE_WIDE:g}:", "",
             "| scene | SSDO open share | exact open share | SSDO open, scene blocked | SSDO blocked, scene open "
             "| SSDO Indirect / reference |", "|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['scene']} | {row['ssdo_open']:.3f} | {row['exact_open']:.3f} | "
                     f"{row['open_but_blocked']:.3f} | {row['blocked_but_open']:.3f} | {row['indirect_ratio']:.2f} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.visibility_gap", description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["cornell_box", "window_interior"])
    parser.add_argument("--samples", type=int, default=64, help="Cycles' samples for the AO pass")
    parser.add_argument("--out", help="also write the table to this Markdown file")
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    with tempfile.TemporaryDirectory() as folder:
        rows = [measure(blender, name, fq.FULL, folder, args.samples) for name in args.scenes]
    lines = table(rows, args.samples)
    print("\n".join(lines))
    if args.out:
        with open(args.out, "w", encoding="utf-8") as out:
            out.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
