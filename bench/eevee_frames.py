"""Eevee users' finished frames against Eevee's own, scored like bench.frame_quality.

    python -m bench.eevee_frames --out DIR          # 4 scenes at 320x240 (Eevee on software GL here: slow)

Contenders, each against bench.frame_quality's cached converged whole frame (Cycles, the scenes'
own bounces): Eevee's own frame at 16 samples; Apply on Render on that same Eevee render (the
render's image with SSDO's bounce added: Eevee writes no Diffuse Indirect pass, and its Diffuse
Light keeps its world probe's light); Render SSDO with Eevee passes (World Light Auto: Eevee renders
the lamps with a black world, Cycles the world's light alone beside them, the filtered frame render
by Eevee too, Auto Context: a 25 % context view where surfaces run on past the frame's border), with
World Light Screen Space (the world black in Eevee's passes, SSDO's screen-space world light in its
place), Cycles with no diffuse bounce (no GI), and (without --quick) without the context view or
with one bounce. Eevee's render times here are software GL's, not a GPU's.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from . import frame_quality
from .frame_quality import FULL, SCENES, open_scene, reference, regions, scores

EEVEE_SAMPLES = 16


def _eevee(scene, blender) -> None:
    scene.render.engine = blender.addon().compat.eevee_engine_id()
    scene.eevee.taa_render_samples = EEVEE_SAMPLES


def apply_on_render_frame(blender, name, config, folder) -> dict:
    """One Eevee F12 with Apply on Render: Eevee's own image (its Combined, as captured) and the
    finished frame, from the EXR the add-on writes for the frame."""
    import bpy

    scene = open_scene(blender, name, config.width, config.height)
    _eevee(scene, blender)
    scene.ssdo.apply_on_render = True
    scene.ssdo.exr_passes = True          # the frame's EXR then holds Eevee's own Combined beside SSDO's
    scene.ssdo.output_path = os.path.join(folder, f"{name}_apply_")
    scene.render.filepath = os.path.join(folder, f"{name}_own_")
    scene.render.image_settings.file_format = "PNG"
    scene.frame_start = scene.frame_end = scene.frame_current
    bpy.ops.render.render(animation=True)
    package = blender.addon()
    path = package.pipeline.writeback.frame_output_path(scene.ssdo.output_path, scene.frame_current, True)
    exr = importlib.import_module("ssdo_addon.files.exr_io").open_exr(path)
    try:
        layer = next(n for n in exr.channels if ".SSDO " in n).split(".SSDO ")[0]
        read = lambda stem: importlib.import_module("ssdo_addon.files.exr_io").read_pass(exr, [f"{layer}.{stem}.{c}" for c in "RGB"])
        own, finished = read("Combined"), read("SSDO Combined")
    finally:
        exr.close()
    passes = importlib.import_module("ssdo_addon.files.passes").load_passes(path)
    return {"own": own, "finished": finished, "mask": passes.mask}


def render_ssdo_frame(blender, name, config, **settings) -> np.ndarray:
    """Render SSDO on Eevee passes, the scene's SSDO settings with `settings` changed."""
    scene = open_scene(blender, name, config.width, config.height)
    _eevee(scene, blender)
    scene.ssdo.pass_engine = "EEVEE"
    for setting, value in settings.items():
        setattr(scene.ssdo, setting, value)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    run.run()
    return np.asarray(run.result.combined, np.float32)[..., :3]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.eevee_frames")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--quick", action="store_true", help="the world-light rows alone (own, Apply on Render, "
                                                               "the default, screen space, no GI)")
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(f"eevee_frames: {message}", file=sys.stderr, flush=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="ssdo_eevee_frames_") as folder:
        for name in args.scenes:
            ref = reference(blender, name, FULL, folder, log)["final"][..., :3]
            applied = apply_on_render_frame(blender, name, FULL, folder)
            masks = regions(applied["mask"])
            rows = {"Eevee's own frame": applied["own"], "Apply on Render (Eevee's image + SSDO's bounce)":
                    applied["finished"],
                    "Render SSDO, Eevee passes (the default: the world's light traced by Cycles beside Eevee's "
                    "lamps, 4 bounces, Auto Context)": render_ssdo_frame(blender, name, FULL),
                    "... World Light Screen Space (the default before: SSDO brings the world in screen space)":
                        render_ssdo_frame(blender, name, FULL, world_light="SCREEN"),
                    "no GI (Cycles 16 spp, 0 diffuse bounces, denoised)":
                        frame_quality.cycles_frame(blender, name, FULL, folder, diffuse_bounces=0)[0][..., :3]}
            if not args.quick:
                rows.update({
                    "... Auto Context off (no context view)": render_ssdo_frame(blender, name, FULL, auto_context=False),
                    "... one diffuse bounce, no context view": render_ssdo_frame(blender, name, FULL, auto_context=False,
                                                                               diffuse_bounces=1),
                    "... one diffuse bounce, 25 % context view": render_ssdo_frame(blender, name, FULL,
                                                                                 diffuse_bounces=1, context_view=25.0)})
            results[name] = {label: scores(image, ref, masks) for label, image in rows.items()}
            log(f"{name}: " + "; ".join(f"{label}: {r['rmse_whole']:.3f}" for label, r in results[name].items()))
    lines = ["# Eevee users' finished frames", "",
             f"320x240, Eevee {EEVEE_SAMPLES} samples, against bench.frame_quality's converged Cycles whole frame "
             "(the scenes' own 4 diffuse bounces). Relative RMSE, whole frame / silhouette band / interior.", "",
             "| contender | " + " | ".join(results) + " |", "| --- |" + " --- |" * len(results)]
    for label in next(iter(results.values())):
        cells = [" / ".join(frame_quality._fmt(results[s][label][f"rmse_{r}"]) for r in ("whole", "band", "interior"))
                 for s in results]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    (args.out / "eevee_frames.md").write_text("\n".join(lines) + "\n")
    (args.out / "eevee_frames.json").write_text(json.dumps(frame_quality._jsonable(results), indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
