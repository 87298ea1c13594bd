"""Frames that hold still: SSDO over a shot against Cycles, on the points consecutive frames share.

    python -m bench.shot --out DIR           # 3 shots of 8 frames at 320x180 (about 30 minutes on 2 cores)
    python -m bench.shot --out DIR --smoke   # one shot of 3 frames at 64x36 (CI)
    python -m bench.shot --blend-cost 1920x1080   # the finish's seconds per neighbour (no Blender)

The shots are the sample scenes room_pan (a pan and dolly that takes a red wall out of a closed
room's frame), street_dolly (a dolly down a sunlit street at eye height) and moving_crate (a crate
sliding past a green wall while the camera turns), as their files set them but for the size and
specular off (blender_runs.open_scene). For a static scene the diffuse light at a world point does
not depend on the camera, so on the points two consecutive frames both see (reprojected with
the frames' cameras: the same surface within two pixel footprints, normals within 18 degrees,
shot/surfaces.landing; interior pixels of the SSDO pass render, light before albedo = the frame
over its Diffuse Color) the light should not change. Measured per pair and averaged:

- regional popping: RMS over 16x16-pixel tiles (at least 64 shared points) of the change of the
  tile's mean, relative to the frame's mean;
- global shift: the mean signed change over all shared points, relative (mean of |.|, and worst);
- per-pixel change: the mean |change| over the shared points, relative;
- accuracy: each frame's relative RMSE against the converged render, whole frame.

Contenders: Cycles at 16 samples with OpenImageDenoise and the scene's bounces (its own frame), the
converged render's own halves (its noise), and SSDO's finished frame through `render --frames`:
traced once (--stage trace, every frame's pass render and light), then finished with Shot Window
0 (each frame alone: today's single-frame path) and with 1 to 4. The reference: Cycles at the
scene's bounces with `reference_samples` in two halves, no denoiser or adaptive sampling, cached.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ssdo_addon.base.metrics import interior_mask, relative_rmse  # noqa: E402

CACHE = Path(__file__).resolve().parent / "cache"
RESULTS = Path(__file__).resolve().parent / "results"
VERSION = 1
TILE = 16
MIN_TILE_POINTS = 64
WINDOWS = (0, 1, 2, 3, 4)


@dataclass(frozen=True)
class ShotConfig:
    width: int
    height: int
    scenes: tuple
    frames: int
    reference_samples: int
    cycles_samples: int = 16
    windows: tuple = WINDOWS


FULL = ShotConfig(width=320, height=180, scenes=("room_pan", "street_dolly", "moving_crate"), frames=8,
                  reference_samples=512)
SMOKE = ShotConfig(width=64, height=36, scenes=("moving_crate",), frames=3, reference_samples=8, windows=(0, 1))


# -- the measures ------------------------------------------------------------------------------------

def shared_points(geometry_a, geometry_b):
    """shot/surfaces.landing of frame A's interior pixels in frame B: (rows, cols, seen)."""
    from ssdo_addon.shot.surfaces import SurfaceView, landing

    def view(g):
        zeros = np.zeros(g["position"].shape, np.float32)
        return SurfaceView(camera=g["camera"], position=g["position"], normal=g["normal"], mask=g["interior"],
                           direct=zeros, indirect=zeros, engine_light=zeros[..., 0], lights_key="")
    land = landing(view(geometry_a), view(geometry_b))
    return land.rows, land.cols, land.seen


def pair_change(light_a, light_b, rows, cols, seen) -> dict:
    """How the light before albedo changes on the shared points from frame A to frame B."""
    mine = light_a.mean(axis=-1)
    theirs = light_b.mean(axis=-1)[rows, cols]
    mean = float(mine[seen].mean())
    tiles = []
    height, width = seen.shape
    for top in range(0, height, TILE):
        for left in range(0, width, TILE):
            tile = seen[top:top + TILE, left:left + TILE]
            if tile.sum() >= MIN_TILE_POINTS:
                a, b = mine[top:top + TILE, left:left + TILE][tile], theirs[top:top + TILE, left:left + TILE][tile]
                tiles.append((b.mean() - a.mean()) / mean)
    return dict(popping=float(np.sqrt(np.mean(np.square(tiles)))) if tiles else math.nan,
                shift=float((theirs[seen].mean() - mine[seen].mean()) / mean),
                pixel=float(np.abs(theirs[seen] - mine[seen]).mean() / mean), shared=float(seen.mean()))


def temporal_scores(lights, geometries, references, images) -> dict:
    """The popping, shift and per-pixel change over consecutive pairs, and each frame's accuracy."""
    pairs = [pair_change(lights[i], lights[i + 1], *shared_points(geometries[i], geometries[i + 1]))
             for i in range(len(lights) - 1)]
    shifts = [abs(p["shift"]) for p in pairs]
    return dict(popping=float(np.nanmean([p["popping"] for p in pairs])), shift=float(np.mean(shifts)),
                worst_shift=float(np.max(shifts)), pixel=float(np.mean([p["pixel"] for p in pairs])),
                accuracy=float(np.mean([relative_rmse(image, ref) for image, ref in zip(images, references)])),
                pairs=pairs)


def light_before_albedo(image, albedo):
    """The frame's light on diffuse surfaces: its image over its Diffuse Color (specular is off)."""
    return np.asarray(image, np.float64)[..., :3] / np.maximum(albedo, 1e-3)


# -- the renders ---------------------------------------------------------------------------------------

def _reference_key(blender, name, config) -> str:
    import bpy

    from .references import scene_key

    return scene_key(blender, name, ("shot", VERSION, bpy.app.version_string, config.width, config.height,
                                     config.frames, config.reference_samples))


def reference(blender, name, config, folder, log) -> dict:
    """Each frame converged in two halves (a, b), with the scene's bounces; cached on disk."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"shot_{name}_{_reference_key(blender, name, config)}.npz"
    if path.is_file():
        log(f"{name}: reference from cache {path.name}")
        return dict(np.load(path))
    scene = blender.open_scene(name, config.width, config.height)
    cycles = scene.cycles
    cycles.samples = max(1, config.reference_samples // 2)
    cycles.use_adaptive_sampling = cycles.use_denoising = cycles.use_animated_seed = False
    scene.view_layers[0].use_pass_position = True
    halves, seconds = {"a": [], "b": []}, 0.0
    for frame in range(1, config.frames + 1):
        scene.frame_set(frame)
        for half, seed in (("a", 101), ("b", 102)):
            cycles.seed = seed
            passes, took = blender._render_to_exr(scene, folder, f"shot_ref_{frame}_{half}")
            halves[half].append(passes["combined"])
            seconds += took
    data = {"a": np.stack(halves["a"]), "b": np.stack(halves["b"]), "seconds": np.float64(seconds)}
    np.savez_compressed(path, **data)
    log(f"{name}: reference took {seconds:.0f} s")
    return data


def cycles_frames(blender, name, config, folder) -> tuple:
    """Cycles' own frames at config.cycles_samples with OpenImageDenoise, the file's bounces."""
    scene = blender.open_scene(name, config.width, config.height)
    scene.cycles.samples = config.cycles_samples
    scene.cycles.use_denoising = True
    scene.view_layers[0].use_pass_position = True
    images, seconds = [], 0.0
    for frame in range(1, config.frames + 1):
        scene.frame_set(frame)
        passes, took = blender._render_to_exr(scene, folder, f"shot_cycles_{frame}")
        images.append(passes["combined"])
        seconds += took
    return images, seconds / config.frames


def ssdo_frames(blender, name, config, folder, log) -> dict:
    """SSDO through `render --frames`: traced once, then finished with each Shot Window. Returns
    {window: (images, geometries, seconds per frame)} and the trace's seconds per frame."""
    import bpy

    from ssdo_addon.files import exr_io
    from ssdo_addon.files.passes import load_passes

    package = blender.addon()
    scene_name = blender.open_scene(name, config.width, config.height).name
    blend = os.path.join(folder, f"{name}_shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    batch = importlib.import_module("ssdo_blender.commands.batch")
    frames = list(range(1, config.frames + 1))
    records = os.path.join(folder, f"{name}_records")
    quiet = lambda message: None
    start = time.perf_counter()
    batch.render_frames(blend, os.path.join(folder, "trace"), frames, {"exr_passes": True}, log=quiet, stage="trace",
                        records=records)
    trace_seconds = (time.perf_counter() - start) / len(frames)
    out = {}
    for window in config.windows:
        target = os.path.join(folder, f"{name}_window_{window}")
        start = time.perf_counter()
        batch.render_frames(blend, target, frames, {"exr_passes": True, "shot_window": window}, log=quiet,
                            stage="finish", records=records)
        seconds = (time.perf_counter() - start) / len(frames)
        images, geometries = [], []
        for frame in frames:
            path = batch.frame_outputs(target, scene_name, frame)[0]
            passes = load_passes(path, frame=False)
            exr = exr_io.open_exr(path)
            try:
                images.append(exr_io.read_pass(exr, [f"{passes.layer}.SSDO Combined.{c}" for c in "RGB"]))
            finally:
                exr.close()
            geometries.append(dict(position=passes.position, normal=passes.normal, camera=passes.camera,
                                   interior=interior_mask(passes.mask), albedo=passes.diffuse_color))
        out[window] = (images, geometries, seconds)
        log(f"{name}: shot window {window}: finished in {seconds:.2f} s a frame")
    package.pipeline.run.clear_cache()
    record_bytes = sum(f.stat().st_size for f in Path(records).iterdir()) / len(frames)
    return out, trace_seconds, record_bytes


def measure_shot(blender, name, config, folder, log) -> dict:
    ref = reference(blender, name, config, folder, log)
    references = list(0.5 * (ref["a"] + ref["b"]))
    ssdo, trace_seconds, record_bytes = ssdo_frames(blender, name, config, folder, log)
    geometries = ssdo[0][1]
    lights = lambda images: [light_before_albedo(image, g["albedo"]) for image, g in zip(images, geometries)]
    rows = {}
    for window, (images, _, seconds) in ssdo.items():
        rows[f"SSDO, shot window {window}"] = dict(temporal_scores(lights(images), geometries, references, images),
                                                   seconds=trace_seconds + seconds, finish_seconds=seconds)
    cycles, cycles_seconds = cycles_frames(blender, name, config, folder)
    rows[f"Cycles {config.cycles_samples} spp + OIDN"] = dict(
        temporal_scores(lights(cycles), geometries, references, cycles), seconds=cycles_seconds)
    half = list(ref["a"])
    rows["converged render, one half"] = dict(temporal_scores(lights(half), geometries, references, half),
                                             seconds=float(ref["seconds"]) / (2 * config.frames))
    rows["converged render"] = dict(temporal_scores(lights(references), geometries, references, references),
                                    seconds=float(ref["seconds"]) / config.frames)
    return dict(scene=name, rows=rows, record_bytes=record_bytes, strip=_strip(ssdo, lights, geometries))


# The strip's change rows: the relative change of light from the frame before, red brighter and
# blue darker, full colour at CHANGE_SCALE.
CHANGE_SCALE = 0.1


def _strip(ssdo, lights, geometries) -> dict:
    """The README's strip: SSDO's frames lit alone and over the shot, each with its change of
    light from the frame before on the points both see."""
    default = max(w for w in ssdo if w <= 3)
    strip = {"window": default}
    for key, window in (("alone", 0), ("shot", default)):
        images = ssdo[window][0]
        light = lights(images)
        changes = [np.zeros(images[0].shape[:2] + (3,), np.float32)]
        for before, after, g_before, g_after in zip(light, light[1:], geometries, geometries[1:]):
            rows, cols, seen = shared_points(g_after, g_before)
            now, then = after.mean(axis=-1), before.mean(axis=-1)[rows, cols]
            change = np.where(seen, (now - then) / max(float(now[seen].mean()), 1e-12), 0) / CHANGE_SCALE
            changes.append(np.stack([np.clip(change, 0, 1), np.zeros_like(change), np.clip(-change, 0, 1)],
                                    -1).astype(np.float32))
        strip[key], strip[key + " change"] = np.stack(images), np.stack(changes)
    return strip


# -- the report ----------------------------------------------------------------------------------------

def tables(data) -> list[str]:
    config = data["config"]
    lines = ["# Frames that hold still (bench/shot.py)", "",
             f"{len(config['scenes'])} shots of {config['frames']} frames at {config['width']}x{config['height']}, "
             f"Blender {data['blender']}, {data['cpus']} CPUs; reference {config['reference_samples']} spp with the "
             f"scenes' bounces. `python -m bench.shot --out DIR` ({data['seconds'] / 60:.0f} min). Measures on the "
             "points consecutive frames share, relative to the frame's mean (module docstring).", ""]
    for shot in data["shots"]:
        lines += [f"## {shot['scene']}", "",
                  "| contender | regional popping | global shift, mean (worst) | per-pixel change | accuracy "
                  "(rel. RMSE) | s / frame |", "| --- | --- | --- | --- | --- | --- |"]
        for name, row in shot["rows"].items():
            lines.append(f"| {name} | {row['popping']:.4f} | {row['shift']:.4f} ({row['worst_shift']:.4f}) | "
                         f"{row['pixel']:.4f} | {row['accuracy']:.4f} | {row['seconds']:.2f} |")
        lines += ["", f"A frame's record (what waits between the two steps): {shot['record_bytes'] / 1e6:.1f} MB; "
                      "the finish holds two records at a time, whatever the window.", ""]
    return lines


STRIP_FRAMES = 4


def write_strip(shots, path, view) -> None:
    """Rows: SSDO alone, its change from the frame before, SSDO over the shot, its change;
    columns: STRIP_FRAMES consecutive frames from the middle of the first shot. The frames through
    the scene's view transform, the change maps as they are (red brighter, blue darker)."""
    import OpenImageIO as oiio

    from ssdo_addon.files.display import display_codes

    strip = shots[0]["strip"]
    first = max(1, (len(strip["alone"]) - STRIP_FRAMES) // 2)
    rows = []
    for key in ("alone", "alone change", "shot", "shot change"):
        frames = np.concatenate(list(strip[key][first:first + STRIP_FRAMES]), axis=1)[..., :3]
        if key.endswith("change"):
            rows.append(np.round(np.clip(frames, 0, 1) * 255).astype(np.uint8))
        else:
            rows.append(display_codes(np.ascontiguousarray(frames, np.float32), view)[..., :3])
    image = np.ascontiguousarray(np.concatenate(rows, axis=0))
    out = oiio.ImageBuf(oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.UINT8))
    out.set_pixels(oiio.ROI(), image)
    if not out.write(path):
        raise RuntimeError(f"cannot write {path}: {out.geterror()}")


def run(blender, config, folder, log) -> dict:
    import bpy

    start = time.perf_counter()
    shots = [measure_shot(blender, name, config, folder, log) for name in config.scenes]
    return dict(config=asdict(config), shots=shots, blender=bpy.app.version_string, cpus=os.cpu_count(),
                seconds=time.perf_counter() - start)


def blend_cost(width: int, height: int, neighbours: int = 2) -> dict:
    """Seconds of the finish's parts for one neighbour at a size, on analytic boxes seen by a
    moving camera (scene/synthetic.py): its landing, its blend, and reading its record."""
    import pickle

    from ssdo_addon.scene.synthetic import Box, look_at_camera, render_boxes
    from ssdo_addon.shot.blend import blended_light
    from ssdo_addon.shot.surfaces import SurfaceView, landing

    boxes = [Box((-6, -6, -1), (6, 6, 0), (0.5, 0.5, 0.5)), Box((-6, 2, 0), (6, 2.5, 3), (0.5, 0.5, 0.5)),
             Box((-6.5, -6, 0), (-6, 2, 3), (0.8, 0.1, 0.1))]
    rng = np.random.default_rng(1)
    views = []
    for frame in range(neighbours + 1):
        camera = look_at_camera((2.0 + 0.2 * frame, -5.0, 2.0), (-2.0 + 0.3 * frame, 0.5, 0.8), width, height)
        surfaces = render_boxes(camera, boxes)
        light = rng.random((height, width, 3), dtype=np.float32)
        views.append(SurfaceView(camera=camera, position=surfaces.position, normal=surfaces.normal,
                                 mask=surfaces.mask, direct=light, indirect=light, engine_light=light[..., 0],
                                 lights_key="", colour=surfaces.radiance))
    start = time.perf_counter()
    landing(views[0], views[1])
    landed = time.perf_counter() - start
    start = time.perf_counter()
    blended_light(views[0], [(offset, view) for offset, view in enumerate(views[1:], 1)])
    blended = (time.perf_counter() - start) / neighbours
    start = time.perf_counter()
    pickle.loads(pickle.dumps(views[1], protocol=pickle.HIGHEST_PROTOCOL))
    return dict(landing=landed, blend_per_neighbour=blended, record_round_trip=time.perf_counter() - start)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path)
    parser.add_argument("--smoke", action="store_true")
    parser.add_argument("--blend-cost", metavar="WxH")
    args = parser.parse_args(argv)
    if args.blend_cost:
        width, height = (int(v) for v in args.blend_cost.split("x"))
        print(json.dumps({k: round(v, 3) for k, v in blend_cost(width, height).items()}))
        return 0
    if args.out is None:
        parser.error("--out is required")
    from . import blender_runs as blender

    config = SMOKE if args.smoke else FULL
    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(message, file=sys.stderr, flush=True)
    folder = tempfile.mkdtemp(prefix="ssdo_shot_")
    try:
        data = run(blender, config, folder, log)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    view = blender.addon().pipeline.writeback.view_settings(__import__("bpy").context.scene)
    write_strip(data["shots"], str(args.out / "shot_strip.png"), view)
    for shot in data["shots"]:
        shot.pop("strip")
    (args.out / "shot.json").write_text(json.dumps(data, indent=1))
    (args.out / "shot.md").write_text("\n".join(tables(data)) + "\n")
    print("\n".join(tables(data)))
    return 0


if __name__ == "__main__":
    from .blender_runs import run_as_script

    run_as_script(main)
