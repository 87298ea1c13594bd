"""Colour bleeding: the hue of the bounce on faces turned to coloured walls, against the truth.

    python -m bench.colour_bleeding --out DIR [--scenes cornell_box moving_crate]

Render SSDO lights the scene at its defaults as bench.frame_quality sizes it (its converged
reference, with Cycles' Diffuse Indirect, from that benchmark's cache). SSDO's Indirect and the
reference's are averaged over the interior pixels of each face orientation (the normal within 37
degrees of an axis), and each mean colour's saturation ((max - min) / sum of its channels) is
printed beside SSDO's level against the reference's: a face opposite a green wall that comes out
green where the truth is pale shows as a saturation above the reference's. Twice, from the same
passes: the senders sending their diffuse light alone (as before) and with their glossy side
(Diffuse Direct x Glossy Color, the default), whose white sheen the truth's bounce holds; both
without a context view (Auto Context renders none in the Cornell box).
bleeding_<scene>.png: the bounce as the image shows it (Indirect x Diffuse Color), diffuse senders,
glossy senders, reference, at one exposure.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from .check_images import _display
from .frame_quality import FULL, open_scene, reference

AXES = (("+x", 0, 1), ("-x", 0, -1), ("+y", 1, 1), ("-y", 1, -1), ("+z", 2, 1), ("-z", 2, -1))
FACING = 0.8          # cos 37 degrees
MIN_PIXELS = 30


def saturation(colour) -> float:
    colour = np.asarray(colour, np.float64)
    return float((colour.max() - colour.min()) / max(colour.sum(), 1e-12))


def bounces(blender, name, config) -> dict:
    """Render SSDO's passes at the defaults, lit twice through the one recipe (no context view):
    {"diffuse senders": Indirect, "glossy senders": Indirect}, and the passes."""
    from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes

    scene = open_scene(blender, name, config.width, config.height)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    scene.ssdo.filtered_frame = False                  # the pass render's pixels, the reference's
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    run.run()
    cached = package.pipeline.run.STATE.cache[run.key]       # the passes as rendered
    passes = cached.passes
    settings = scene.ssdo.kernel_settings()
    out = {}
    for label, lit_passes in (("diffuse senders", replace(passes, glossy_color=None)), ("glossy senders", passes)):
        # no context view for either: its senders' light already holds their glossy side
        out[label] = light_passes(lit_passes, cached.camera, settings, NORMAL_RENDER).indirect
    return {"indirect": out, "passes": passes}


def by_orientation(indirect, ref_indirect, normal, interior) -> dict:
    rows = {}
    for label, axis, sign in AXES:
        faces = interior & (sign * normal[..., axis] > FACING)
        if faces.sum() < MIN_PIXELS:
            continue
        ours, truth = indirect[faces].mean(axis=0), ref_indirect[faces].mean(axis=0)
        rows[label] = {"pixels": int(faces.sum()), "saturation": saturation(ours), "reference": saturation(truth),
                       "level": float(ours.mean() / max(truth.mean(), 1e-12))}
    return rows


def write_strip(path: Path, images) -> None:
    import OpenImageIO as oiio

    scale = 0.5 / max(float(np.percentile(images[-1], 99)), 1e-6)     # the reference's bright end at mid-grey
    pieces = [_display(np.asarray(image, np.float32) * scale) for image in images]
    gap = np.full((pieces[0].shape[0], 8, 3), 255, np.uint8)
    strip = np.concatenate([part for piece in pieces for part in (piece, gap)][:-1], axis=1)
    oiio.ImageBuf(np.ascontiguousarray(strip)).write(str(path))


def table(results) -> list[str]:
    lines = ["| scene | faces | pixels | saturation, diffuse senders | glossy senders (default) | reference "
             "| level, diffuse / glossy |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, ways in results.items():
        for face, row in ways["glossy senders"].items():
            before = ways["diffuse senders"][face]
            lines.append(f"| {name} | {face} | {row['pixels']} | {before['saturation']:.3f} | {row['saturation']:.3f} "
                         f"| {row['reference']:.3f} | {before['level']:.2f} / {row['level']:.2f} |")
    return lines


def main(argv=None) -> int:
    from ssdo_addon.base.metrics import interior_mask

    parser = argparse.ArgumentParser(prog="python -m bench.colour_bleeding", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", nargs="+", default=["cornell_box", "moving_crate"])
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(f"colour_bleeding: {message}", file=sys.stderr, flush=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="ssdo_bleeding_") as folder:
        for name in args.scenes:
            ref = reference(blender, name, FULL, folder, log)
            lit = bounces(blender, name, FULL)
            passes = lit["passes"]
            interior = interior_mask(np.asarray(passes.mask, bool))
            results[name] = {label: by_orientation(indirect, ref["indirect"], passes.normal, interior)
                             for label, indirect in lit["indirect"].items()}
            albedo = np.asarray(passes.diffuse_color, np.float32)
            write_strip(args.out / f"bleeding_{name}.png",
                        [indirect * albedo for indirect in lit["indirect"].values()] + [ref["indirect"] * albedo])
    lines = ["# Colour bleeding: the bounce's hue on faces turned to each side", "",
             f"{FULL.width}x{FULL.height}, Render SSDO at the defaults, interior pixels, against bench.frame_quality's "
             "converged reference (Cycles' Diffuse Indirect). Saturation of the mean bounce colour per face "
             "orientation ((max - min) / sum), and the bounce's level against the reference's.", ""] + table(results)
    (args.out / "colour_bleeding.md").write_text("\n".join(lines) + "\n")
    (args.out / "colour_bleeding.json").write_text(json.dumps(results, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
