"""Eevee users' finished frames against Eevee's own, scored like bench.frame_quality.

    python -m bench.eevee_frames --out DIR          # every scene at 320x240 (Eevee on software GL here: slow)

Contenders, each against bench.frame_quality's cached converged whole frame (Cycles, the scenes'
own bounces), each with its wall time: Eevee's own frame at 16 samples, with ray tracing on, and
with an irradiance volume baked around what the camera sees; Apply on Render on an Eevee F12 (the
world hidden from Eevee's surfaces for the job and traced by Cycles after the frame:
pipeline/world_apart.py); Render SSDO with Eevee passes at the defaults (World Light Auto: Eevee
renders the lamps with a black world, Cycles the world's light alone beside them, Auto Context);
Cycles with no diffuse bounce (no GI); and (without --quick) SSDO's screen-space world light,
no context view, one bounce. Eevee's times here are software GL's, not a GPU's.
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


def eevee_own_frame(blender, name, config, folder, raytracing=False, volume_from=None) -> tuple:
    """Eevee's own frame as the file sets it, at EEVEE_SAMPLES: (RGB, wall seconds). raytracing:
    Eevee's ray tracing on; volume_from: world positions (N, 3) the camera sees, around which an
    irradiance volume is placed and baked first (the bake's time counted), as Eevee users light
    interiors."""
    scene = open_scene(blender, name, config.width, config.height)
    _eevee(scene, blender)
    scene.view_layers[0].use_pass_position = True     # blender_runs reads the view layer that has one
    if raytracing:
        scene.eevee.use_raytracing = True
    seconds = 0.0
    if volume_from is not None:
        seconds = _baked_volume(scene, volume_from)
    passes, render_seconds = blender._render_to_exr(scene, folder, f"eevee_{name}")
    return passes["combined"][..., :3], seconds + render_seconds


def _baked_volume(scene, points) -> float:
    """An irradiance volume over the 2nd-98th percentile box of `points` (what the camera sees,
    not a ground plane running to the horizon), 8 probes a side, baked; returns the bake's seconds."""
    import time

    import bpy

    low, high = np.percentile(points, 2, axis=0), np.percentile(points, 98, axis=0)
    probe = bpy.data.lightprobes.new("bench volume", "VOLUME")
    probe.resolution_x = probe.resolution_y = probe.resolution_z = 8
    volume = bpy.data.objects.new("bench volume", probe)
    scene.collection.objects.link(volume)
    volume.location = tuple((low + high) / 2)
    volume.scale = tuple(np.maximum((high - low) / 2, 0.05))
    start = time.perf_counter()
    with bpy.context.temp_override(scene=scene, active_object=volume, object=volume, selected_objects=[volume]):
        bpy.ops.object.lightprobe_cache_bake(subset="ALL")
    return time.perf_counter() - start


def apply_on_render_frame(blender, name, config, folder) -> dict:
    """One Eevee F12 with Apply on Render: the finished frame from the EXR the add-on writes for
    the frame, the pixels it lit and the points they see, and the job's wall seconds."""
    import time

    import bpy

    scene = open_scene(blender, name, config.width, config.height)
    _eevee(scene, blender)
    scene.ssdo.apply_on_render = True
    scene.ssdo.exr_passes = True          # the frame's EXR then holds the passes: which pixels it lit, and where
    scene.ssdo.output_path = os.path.join(folder, f"{name}_apply_")
    scene.render.filepath = os.path.join(folder, f"{name}_own_")
    scene.render.image_settings.file_format = "PNG"
    scene.frame_start = scene.frame_end = scene.frame_current
    start = time.perf_counter()
    bpy.ops.render.render(animation=True)
    seconds = time.perf_counter() - start
    package = blender.addon()
    path = package.pipeline.writeback.frame_output_path(scene.ssdo.output_path, scene.frame_current, True)
    exr_io = importlib.import_module("ssdo_addon.files.exr_io")
    exr = exr_io.open_exr(path)
    try:
        layer = next(n for n in exr.channels if ".SSDO " in n).split(".SSDO ")[0]
        finished = exr_io.read_pass(exr, [f"{layer}.SSDO Combined.{c}" for c in "RGB"])
    finally:
        exr.close()
    passes = importlib.import_module("ssdo_addon.files.passes").load_passes(path)
    return {"finished": finished, "mask": passes.mask, "points": passes.position[passes.mask], "seconds": seconds}


def render_ssdo_frame(blender, name, config, **settings) -> tuple:
    """Render SSDO on Eevee passes, the scene's SSDO settings with `settings` changed: (RGB, wall seconds)."""
    import time

    scene = open_scene(blender, name, config.width, config.height)
    _eevee(scene, blender)
    scene.ssdo.pass_engine = "EEVEE"
    for setting, value in settings.items():
        setattr(scene.ssdo, setting, value)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    start = time.perf_counter()
    run.run()
    return np.asarray(run.result.combined, np.float32)[..., :3], time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.eevee_frames")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    parser.add_argument("--quick", action="store_true", help="Eevee's own frames, Apply on Render, the default "
                                                               "and no GI alone")
    parser.add_argument("--apply-only", action="store_true", help="Apply on Render beside Render SSDO and no GI "
                                                                    "alone (no Eevee frames of its own, no bake)")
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
            rows = {}
            if not args.apply_only:
                rows["Eevee's own frame"] = eevee_own_frame(blender, name, FULL, folder)
                rows["Eevee, ray tracing on"] = eevee_own_frame(blender, name, FULL, folder, raytracing=True)
                rows["Eevee, irradiance volume baked (time with the bake)"] = \
                    eevee_own_frame(blender, name, FULL, folder, volume_from=applied["points"])
            rows["Apply on Render (F12: Eevee's lamps; the world traced and Auto Context's view rendered by "
                 "Cycles after the frame)"] = (applied["finished"], applied["seconds"])
            rows["Render SSDO, Eevee passes (the default: the world's light traced by Cycles beside Eevee's "
                 "lamps, 4 bounces, Auto Context)"] = render_ssdo_frame(blender, name, FULL)
            rows["no GI (Cycles 16 spp, 0 diffuse bounces, denoised)"] = \
                frame_quality.cycles_frame(blender, name, FULL, folder, diffuse_bounces=0)
            if not (args.quick or args.apply_only):
                rows.update({
                    "... World Light Screen Space (SSDO brings the world in screen space)":
                        render_ssdo_frame(blender, name, FULL, world_light="SCREEN"),
                    "... Auto Context off (no context view)": render_ssdo_frame(blender, name, FULL, auto_context=False),
                    "... one diffuse bounce, no context view": render_ssdo_frame(blender, name, FULL, auto_context=False,
                                                                               diffuse_bounces=1)})
            seconds = {label: row[1] for label, row in rows.items()}
            results[name] = {label: dict(scores(image[..., :3], ref, masks), seconds=seconds[label])
                             for label, (image, _) in rows.items()}
            log(f"{name}: " + "; ".join(f"{label}: {r['rmse_whole']:.3f}" for label, r in results[name].items()))
    lines = ["# Eevee users' finished frames", "",
             f"320x240, Eevee {EEVEE_SAMPLES} samples, against bench.frame_quality's converged Cycles whole frame "
             "(the scenes' own 4 diffuse bounces). Relative RMSE, whole frame / silhouette band / interior, and "
             "the wall seconds (software GL here for Eevee, not a GPU).", "",
             "| contender | " + " | ".join(results) + " |", "| --- |" + " --- |" * len(results)]
    for label in next(iter(results.values())):
        cells = [" / ".join(frame_quality._fmt(results[s][label][f"rmse_{r}"]) for r in ("whole", "band", "interior"))
                 + f", {results[s][label]['seconds']:.0f} s" for s in results]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    (args.out / "eevee_frames.md").write_text("\n".join(lines) + "\n")
    (args.out / "eevee_frames.json").write_text(json.dumps(frame_quality._jsonable(results), indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
