"""The finished frame (SSDO Combined) against a converged render of the whole frame, edges included.

    python -m bench.frame_quality --out DIR            # 4 scenes at 320x240 (about 20 minutes on 2 cores)
    python -m bench.frame_quality --out DIR --smoke    # one scene at 64x48 (CI)

The scenes are rendered as their files set them (materials, world, pixel filter, bounces, denoiser,
view layer), only the size, the samples and the CPU device changed. Contenders:

- Cycles at 16 samples with the scene's own bounces, and with 0 diffuse bounces (no GI), denoised
  and adaptive as the scene sets it: Cycles' own frame, timed (the render's wall time);
- Render SSDO's finished frame (`pipeline.run.SSDORun`, what `bpy.ops.ssdo.render()` runs)
  with Filtered Frame on (the default: a second render of the frame with the scene's pixel filter,
  no diffuse bounce, Cycles-denoised) and off (the pass render's own, narrow-filter Combined), timed
  per stage, the filtered frame render apart.

Reference: Cycles at the scene's own settings and bounces with `reference_samples` samples (two
independent halves, whose difference estimates its own noise), adaptive sampling and the denoiser
off; cached in bench/cache/ keyed by scene file, Blender version, size and samples.

Scored with relative RMSE (ssdo_addon.base.metrics) and mean FLIP (bench.metrics, LDR: clip + sRGB, the
map computed on the whole frame) on three pixel sets, all from the SSDO pass render's geometry mask
(RenderPasses.mask: a non-zero Normal in the narrow-filter pass render, which is also where SSDO
Diffuse Color is non-zero):

- whole frame: every pixel, background included;
- silhouette band: geometry pixels with a non-geometry pixel in their 3x3 neighbourhood, and those
  non-geometry neighbours (the frame's own border is no edge);
- interior: ssdo_addon.base.metrics.interior_mask (geometry pixels whose 4 neighbours are geometry: the
  pixels bench/run.py scores).

Two more rows take the finished frame apart (not contenders: they use the reference): the filtered
frame render, and the pass render's frame, each with the reference's own diffuse bounce (its
Diffuse Indirect x that render's Diffuse Color) in place of SSDO's: the error left is the frame's own
(aliasing, noise, the missing glossy bounce), the rest of the finished frame's is SSDO's bounce.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .references import scene_key

CACHE = Path(__file__).resolve().parent / "cache"
VERSION = 1
SCENES = ("cornell_box", "outdoor_sky", "object_on_ground", "street_canyon", "street_eye_level", "window_interior")
REGIONS = ("whole", "band", "interior")
REGION_TITLES = {"whole": "whole frame (every pixel)", "band": "silhouette band", "interior": "interior"}


@dataclass(frozen=True)
class FrameConfig:
    width: int
    height: int
    scenes: tuple
    reference_samples: int   # both halves together
    samples: int             # Cycles' own frames; SSDO's pass samples come from the scene's settings
    repeats: int = 1         # each timed contender run this often, its fastest run kept (a shared machine)


FULL = FrameConfig(width=320, height=240, scenes=SCENES, reference_samples=1024, samples=16, repeats=2)
SMOKE = FrameConfig(width=64, height=48, scenes=("object_on_ground",), reference_samples=16, samples=4)

CYCLES_OWN = "Cycles, scene's bounces"
CYCLES_NO_GI = "Cycles, 0 diffuse bounces (no GI)"
SSDO_FILTERED = "SSDO Combined, filtered frame on (default)"
SSDO_ALIASED = "SSDO Combined, filtered frame off"
ORACLE_FILTERED = "filtered frame render + reference's bounce"
ORACLE_ALIASED = "pass render's frame + reference's bounce"
CONTENDERS = (CYCLES_OWN, CYCLES_NO_GI, SSDO_FILTERED, SSDO_ALIASED)
DIAGNOSTICS = (ORACLE_FILTERED, ORACLE_ALIASED)


# -- scenes and renders ----------------------------------------------------------------------------

def open_scene(blender, name: str, width: int, height: int):
    """A sample scene as its file sets it (unlike blender_runs.open_scene, specular stays: the
    whole frame is scored), at the benchmark's size on the CPU."""
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blender.scene_file(name)))
    blender.addon()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.cycles.device = "CPU"
    return scene


def scene_settings(scene) -> dict:
    """What the reference and Cycles' frames keep from the file (for the table)."""
    c = scene.cycles
    return dict(engine=scene.render.engine, max_bounces=c.max_bounces, diffuse_bounces=c.diffuse_bounces,
                glossy_bounces=c.glossy_bounces, transmission_bounces=c.transmission_bounces,
                filter_width=round(c.filter_width, 3), denoise=bool(c.use_denoising),
                denoiser=str(getattr(c, "denoiser", "")), adaptive=bool(c.use_adaptive_sampling),
                view_transform=scene.view_settings.view_transform,
                pass_samples=scene.ssdo.pass_samples, world_light=scene.ssdo.world_light)


def _reference_key(blender, name, config) -> str:
    import bpy

    return scene_key(blender, name, ("frame_quality", VERSION, bpy.app.version_string, config.width, config.height,
                                     config.reference_samples))


def reference(blender, name, config, folder, log) -> dict:
    """The converged whole frame (and its Diffuse Indirect and Color), cached on disk."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"frame_{name}_{_reference_key(blender, name, config)}.npz"
    if path.is_file():
        log(f"{name}: frame reference from cache {path.name}")
        data = dict(np.load(path))
        data["settings"] = json.loads(str(data["settings"]))
        data["cached"] = True
        return data
    scene = open_scene(blender, name, config.width, config.height)
    settings = scene_settings(scene)
    half = max(1, config.reference_samples // 2)
    log(f"{name}: rendering the frame reference ({config.reference_samples} samples in two halves, "
        f"{settings['diffuse_bounces']} diffuse bounces)")
    cycles = scene.cycles
    cycles.samples = half
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.use_animated_seed = False
    layer = scene.view_layers[0]
    # (Position: blender_runs reads the view layer that has one)
    layer.use_pass_diffuse_indirect = layer.use_pass_diffuse_color = layer.use_pass_position = True
    halves, seconds = [], 0.0
    for seed in (101, 102):
        cycles.seed = seed
        passes, took = blender._render_to_exr(scene, folder, f"frame_ref_{seed}")
        halves.append(passes)
        seconds += took
    a, b = halves
    data = {"final": 0.5 * (a["combined"] + b["combined"]), "final_a": a["combined"], "final_b": b["combined"],
            "indirect": 0.5 * (a["diffuse_indirect"] + b["diffuse_indirect"]),
            "diffuse_color": 0.5 * (a["diffuse_color"] + b["diffuse_color"]),
            "seconds": np.float64(seconds), "settings": json.dumps(settings)}
    np.savez_compressed(path, **data)
    data["settings"], data["cached"] = settings, False
    log(f"{name}: reference took {seconds:.0f} s")
    return data


def cycles_frame(blender, name, config, folder, diffuse_bounces=None) -> tuple:
    """Cycles' own frame at config.samples, everything else as the file sets it (its denoiser, its
    adaptive sampling), optionally with another diffuse bounce count. (RGB, wall seconds)."""
    scene = open_scene(blender, name, config.width, config.height)
    scene.cycles.samples = config.samples
    if diffuse_bounces is not None:
        scene.cycles.diffuse_bounces = diffuse_bounces
    scene.view_layers[0].use_pass_position = True     # blender_runs reads the view layer that has one
    passes, seconds = blender._render_to_exr(scene, folder, f"cycles_{diffuse_bounces}")
    return passes["combined"], seconds


def _image_rgba(name, height, width) -> np.ndarray:
    import bpy

    image = bpy.data.images[name]
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(height, width, 4)[::-1]


def ssdo_frame(blender, name, config, filtered: bool, ao: bool = False) -> dict:
    """Render SSDO on a fresh copy of the scene (its own SSDO settings; ao: the AO layer too), as
    the panel's button runs it; the finished frame read back from the `SSDO Combined` image, and
    the run's layers and passes (`lighting`, `passes`)."""
    scene = open_scene(blender, name, config.width, config.height)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    forget = getattr(importlib.import_module("ssdo_addon.lighting.compute"), "forget_previous_frame", None)
    if forget is not None:        # a still's layers are kept for the next run: each contender lit cold
        forget()
    scene.ssdo.filtered_frame = filtered
    if ao:
        scene.ssdo.ao_layer = True
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    run.run()
    combined = _image_rgba("SSDO Combined", config.height, config.width)
    albedo = _image_rgba("SSDO Diffuse Color", config.height, config.width)[..., :3]
    timings = dict(run.timings)
    # the pipeline times the filtered frame render apart from the pass render
    frame_seconds, pass_seconds = timings.get("frame render", 0.0), timings.get("render", 0.0)
    split = {"pass render": pass_seconds, "filtered frame render": frame_seconds,
             "kernel + finish": timings.get("kernel", 0.0), "write": timings.get("write", 0.0),
             "check + world": timings.get("check", 0.0) + timings.get("world", 0.0)}
    mask = np.asarray(run.passes.mask, bool)
    return dict(rgb=combined[..., :3], seconds=sum(timings.values()), split=split, mask=mask,
                lighting=run.result, passes=run.passes,
                frame=run.frame, note=run.result.frame_note, report=scene.ssdo.last_report,
                image_matches_result=float(np.abs(combined - run.result.combined).max()),
                albedo_mask_disagreement=int(np.count_nonzero((albedo.max(axis=-1) > 0) != mask)))


# -- pixel sets and scores -------------------------------------------------------------------------

def _grow(mask) -> np.ndarray:
    """3x3 dilation; the frame's border is continued (edge-replicated), so it makes no edge."""
    height, width = mask.shape
    padded = np.pad(mask, 1, mode="edge")
    out = np.zeros_like(mask)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out |= padded[dy:dy + height, dx:dx + width]
    return out


def regions(geometry) -> dict:
    """whole / band / interior pixel masks from the geometry mask (see the module's docstring)."""
    from ssdo_addon.base.metrics import interior_mask

    geometry = np.asarray(geometry, bool)
    shrunk = ~_grow(~geometry)          # geometry whose 3x3 neighbourhood is all geometry
    band = _grow(geometry) & ~shrunk    # edge geometry and the background pixels next to it
    return {"whole": np.ones_like(geometry), "band": band, "interior": interior_mask(geometry)}


def has_flip() -> bool:
    import importlib.util

    return importlib.util.find_spec("flip_evaluator") is not None


def scores(image, ref, masks) -> dict:
    """Relative RMSE and (where flip_evaluator is installed) mean FLIP on each pixel set."""
    from .metrics import flip_error, relative_rmse

    flip = has_flip()
    out = {}
    for region, mask in masks.items():
        empty = not mask.any()
        out[f"rmse_{region}"] = math.nan if empty else relative_rmse(image, ref, mask)
        out[f"brightness_{region}"] = math.nan if empty else float(np.mean(image[mask]) / np.mean(ref[mask]))
        out[f"flip_{region}"] = (math.nan if empty or not flip
                                 else flip_error(image, ref, None if region == "whole" else mask))
    return out


def measure_scene(blender, name, config, folder, log) -> dict:
    from .metrics import reference_noise

    ref = reference(blender, name, config, folder, log)
    rows = []
    for label, bounces in ((CYCLES_OWN, None), (CYCLES_NO_GI, 0)):
        tries = [cycles_frame(blender, name, config, folder, bounces) for _ in range(config.repeats)]
        image, seconds = min(tries, key=lambda t: t[1])
        rows.append(dict(contender=label, seconds=seconds, image=image))
        log(f"{name}: {label}: {seconds:.2f} s")
    runs = {}
    for label, filtered in ((SSDO_FILTERED, True), (SSDO_ALIASED, False)):
        run = min((ssdo_frame(blender, name, config, filtered) for _ in range(config.repeats)),
                  key=lambda r: r["seconds"])
        runs[filtered] = run
        rows.append(dict(contender=label, seconds=run["seconds"], split=run["split"], image=run["rgb"],
                         note=run["note"], image_matches_result=run["image_matches_result"]))
        log(f"{name}: {label}: {run['seconds']:.2f} s (" + ", ".join(f"{k} {v:.2f}" for k, v in run["split"].items())
            + ")")
    geometry = runs[False]["mask"]
    masks = regions(geometry)
    for label, filtered in ((ORACLE_FILTERED, True), (ORACLE_ALIASED, False)):
        frame = runs[filtered]["frame"]
        if frame is None or not frame.world_in_image:
            continue          # (a screen-space world: SSDO Direct is in the frame too; not taken apart)
        albedo = np.asarray(frame.diffuse_color, np.float32)[..., :3]
        image = np.asarray(frame.image, np.float32)[..., :3] + ref["indirect"] * albedo
        if frame.diffuse_indirect is not None:
            image = image - np.asarray(frame.diffuse_indirect, np.float32)[..., :3] * albedo
        rows.append(dict(contender=label, seconds=math.nan, image=image, diagnostic=True))
    for row in rows:
        row.update(scores(row.pop("image"), ref["final"], masks))
        log(f"{name}: {row['contender']}: " + ", ".join(f"{r} {row['rmse_' + r]:.3f}" for r in REGIONS))
    noise = {region: (reference_noise(ref["final_a"], ref["final_b"], mask) if mask.any() else math.nan)
             for region, mask in masks.items()}
    return dict(scene=name, reference_settings=ref["settings"], reference_seconds=float(ref["seconds"]),
                reference_cached=ref["cached"],
                reference_noise=noise, pixels={region: int(mask.sum()) for region, mask in masks.items()},
                geometry_pixels=int(geometry.sum()),
                albedo_mask_disagreement=runs[False]["albedo_mask_disagreement"],
                ssdo_report=runs[True]["report"], rows=rows)


def warm_up(blender, name, folder) -> None:
    """One tiny Cycles frame and one tiny Render SSDO, untimed: the first render in a process loads
    Cycles' kernels and OpenImageDenoise, which no contender should pay for."""
    tiny = FrameConfig(width=32, height=24, scenes=(name,), reference_samples=1, samples=1)
    cycles_frame(blender, name, tiny, folder)
    ssdo_frame(blender, name, tiny, True)


def source_state() -> dict:
    """The commit measured, and the add-on's files that differed from it (a tree being edited)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                                timeout=20).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--", "ssdo_addon", "operators", "panels", "__init__.py", "properties.py"], cwd=root,
                                 capture_output=True, text=True, timeout=20).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        return {}
    return dict(commit=commit, changed=sorted(line[3:] for line in changed if line.strip()))


def run(blender, config, folder, log) -> dict:
    import bpy

    start = time.perf_counter()
    source = source_state()
    warm_up(blender, config.scenes[0], folder)
    scenes = [measure_scene(blender, name, config, folder, log) for name in config.scenes]
    return dict(config=asdict(config), blender=bpy.app.version_string, flip=has_flip(), source=source, scenes=scenes,
                seconds=time.perf_counter() - start)


# -- report ----------------------------------------------------------------------------------------

def _num(value) -> float:
    return math.nan if value is None else float(value)


def _fmt(value, digits=3) -> str:
    value = _num(value)
    return "n/a" if math.isnan(value) else f"{value:.{digits}f}"


def _ratio(a, b) -> float:
    a, b = _num(a), _num(b)
    return a / b if b and not math.isnan(b) else math.nan


def _row(scene, contender):
    return next((r for r in scene["rows"] if r["contender"] == contender), None)


def _label(contender, scene0, config) -> str:
    s = scene0["reference_settings"]
    denoised = ", denoised" if s["denoise"] else ""
    if contender == CYCLES_OWN:
        return f"Cycles {config['samples']} spp, scene's bounces ({s['diffuse_bounces']} diffuse){denoised}"
    if contender == CYCLES_NO_GI:
        return f"Cycles {config['samples']} spp, 0 diffuse bounces (no GI){denoised}"
    if contender in (SSDO_FILTERED, SSDO_ALIASED):
        return f"{contender}, {s['pass_samples']} pass samples"
    return contender


def tables(data) -> list[str]:
    """frame_quality.md (and the end of results.md), from what `run` measured: how it was measured,
    the pixel sets, then each table."""
    return (_introduction(data) + _pixel_sets(data) + _notes(data) + _error_tables(data) + _brightness_table(data)
            + _time_table(data) + _band_table(data))


def _scene_columns(scenes) -> list[str]:
    """A table's head and rule with a column per scene."""
    names = [s["scene"] for s in scenes]
    return ["| contender | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]


def _introduction(data) -> list[str]:
    """The reference, the contenders' settings, the source measured and the pixel sets, in words."""
    config = data["config"]
    scenes = data["scenes"]
    s0 = scenes[0]["reference_settings"]
    return [f"Blender {data['blender']}, {config['width']}x{config['height']}. Reference: Cycles "
            f"{config['reference_samples']} spp (two halves of {config['reference_samples'] // 2}), adaptive "
            f"sampling and denoising off, the scenes' own settings: max {s0['max_bounces']} bounces, "
            f"{s0['diffuse_bounces']} diffuse, {s0['glossy_bounces']} glossy, {s0['transmission_bounces']} "
            f"transmission, pixel filter {s0['filter_width']} px, materials as saved (specular on). "
            f"Cycles' own frames: {config['samples']} spp, the scene's denoiser ({s0['denoiser'] if s0['denoise'] else 'off'}) "
            f"and adaptive sampling ({'on' if s0['adaptive'] else 'off'}). SSDO: Render SSDO at the scene's SSDO "
            f"settings (pass samples {s0['pass_samples']}, world light {s0['world_light']}"
            f"{' (traced, with Cycles passes)' if s0['world_light'] == 'AUTO' else ''}). Whole run "
            f"{data['seconds']:.0f} s" + (" (references from bench/cache/)" if all(s.get("reference_cached") for s in scenes)
                                          else "") + ".", "",
            *([f"Source: commit {data['source']['commit']}"
               + (f", with uncommitted changes in {', '.join(data['source']['changed'])}" if data['source'].get('changed')
                  else "") + ".", ""] if data.get("source") else []),
            "Pixel sets, from the SSDO pass render's geometry mask (a non-zero Normal at the narrow-filter pass "
            "render, where SSDO Diffuse Color is non-zero): **whole** every pixel, background included; **band** "
            "geometry pixels with a non-geometry 3x3 neighbour, plus those neighbours; **interior** geometry "
            "pixels whose 4 neighbours are geometry (ssdo_addon.base.metrics.interior_mask, what bench/run.py "
            "scores). FLIP is mean LDR FLIP (clip + sRGB, no view transform), its map computed on the whole "
            "frame and averaged over the set. Cells: error (seconds).", ""]


def _pixel_sets(data) -> list[str]:
    """Each scene's pixel counts per set, its reference's render time and its reference's own noise."""
    scenes = data["scenes"]
    names = [s["scene"] for s in scenes]
    lines = ["| pixels | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]
    for region in REGIONS:
        lines.append(f"| {region} | " + " | ".join(str(s["pixels"][region]) for s in scenes) + " |")
    lines.append("| reference render (s; cached runs reuse it) | "
                 + " | ".join(f"{_num(s['reference_seconds']):.0f}" for s in scenes) + " |")
    lines.append("| reference noise, rel. RMSE whole / band / interior | " + " | ".join(
        " / ".join(_fmt(s["reference_noise"][r], 4) for r in REGIONS) for s in scenes) + " |")
    return lines


def _notes(data) -> list[str]:
    """What the error tables leave out: FLIP where flip_evaluator is missing, a band black in the reference."""
    lines = []
    if not data.get("flip", True):
        lines += ["", "(No FLIP tables: flip_evaluator is not installed in this Python.)"]
    for s in data["scenes"]:
        own = _row(s, CYCLES_OWN)
        if s["pixels"]["band"] and own is not None and math.isnan(_num(own["rmse_band"])):
            lines += ["", f"{s['scene']}: its {s['pixels']['band']} band pixels are black in the reference (relative "
                      "RMSE undefined: n/a; FLIP 0 for every contender)."]
    return lines


def _error_tables(data) -> list[str]:
    """A table per metric and pixel set: each contender's error (and seconds) on each scene."""
    config = data["config"]
    scenes = data["scenes"]
    metrics = (("rmse", "relative RMSE"), ("flip", "FLIP")) if data.get("flip", True) else (("rmse", "relative RMSE"),)
    lines = []
    for metric, title in metrics:
        for region in REGIONS:
            lines += ["", f"## Finished frame, {title}: {REGION_TITLES[region]}", "", *_scene_columns(scenes)]
            for contender in CONTENDERS + DIAGNOSTICS:
                cells = []
                for s in scenes:
                    r = _row(s, contender)
                    if r is None:
                        cells.append("")
                    elif r.get("diagnostic"):
                        cells.append(_fmt(r[f"{metric}_{region}"]))
                    else:
                        cells.append(f"{_fmt(r[f'{metric}_{region}'])} ({r['seconds']:.1f} s)")
                if any(cells):
                    lines.append(f"| {_label(contender, scenes[0], config)} | " + " | ".join(cells) + " |")
    return lines


def _brightness_table(data) -> list[str]:
    """Each contender's interior as bright as the reference's or not (light missing), and what the
    two diagnostic rows are."""
    config = data["config"]
    scenes = data["scenes"]
    lines = ["", "## Finished frame: brightness against the reference, interior", "",
             "Mean of the frame over the interior pixels divided by the reference's (1: as bright; below 1: "
             "light missing, e.g. bounces beyond the first).", "", *_scene_columns(scenes)]
    for contender in CONTENDERS + DIAGNOSTICS:
        cells = [_fmt(_row(s, contender).get("brightness_interior"), 2) if _row(s, contender) else "" for s in scenes]
        lines.append(f"| {_label(contender, scenes[0], config)} | " + " | ".join(cells) + " |")
    lines += ["", "The last two rows are not contenders: each is a frame SSDO's finish starts from with the "
              "reference's own diffuse bounce (its Diffuse Indirect x that frame's Diffuse Color) in place of "
              "SSDO's. What they score is the frame's own error (edges, noise, missing glossy bounces); the rest "
              "of the finished frame's error is SSDO's bounce.", ""]
    return lines


def _time_table(data) -> list[str]:
    """Render SSDO's seconds by stage, filtered frame on and off, beside Cycles' own frame."""
    lines = ["## Finished frame: where Render SSDO's time goes", "",
             "| scene | filtered frame | pass render (s) | filtered frame render (s) | kernel + finish (s) | "
             "write (s) | total (s) | filtered frame / pass render | Cycles own frame (s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in data["scenes"]:
        own = _row(s, CYCLES_OWN)
        for contender, on in ((SSDO_FILTERED, "on"), (SSDO_ALIASED, "off")):
            r = _row(s, contender)
            sp = r["split"]
            ratio = _ratio(sp["filtered frame render"], sp["pass render"]) if on == "on" else math.nan
            lines.append(f"| {s['scene']} | {on} | {sp['pass render']:.2f} | {sp['filtered frame render']:.2f} | "
                         f"{sp['kernel + finish']:.2f} | {sp['write']:.2f} | {r['seconds']:.2f} | {_fmt(ratio, 2)} | "
                         f"{own['seconds']:.2f} |")
    return lines


def _band_table(data) -> list[str]:
    """The silhouette band's error against Cycles' own frame, and how much of it is SSDO's bounce."""
    lines = ["", "## Finished frame: the silhouette band against Cycles' own frame", "",
             "| scene | band: finished frame / Cycles own | filtered frame off / Cycles own | "
             "filtered frame + reference's bounce / Cycles own | share of the finished frame's band error "
             "(squared) that is SSDO's bounce |", "| --- | --- | --- | --- | --- |"]
    for s in data["scenes"]:
        own, fin, off, oracle = (_row(s, c) for c in (CYCLES_OWN, SSDO_FILTERED, SSDO_ALIASED, ORACLE_FILTERED))
        o = own["rmse_band"]
        share = 1.0 - _ratio(oracle["rmse_band"], fin["rmse_band"]) ** 2 if oracle else math.nan
        lines.append(f"| {s['scene']} | {_fmt(_ratio(fin['rmse_band'], o), 2)} | {_fmt(_ratio(off['rmse_band'], o), 2)} | "
                     f"{_fmt(_ratio(oracle['rmse_band'], o), 2) if oracle else 'n/a'} | {_fmt(share, 2)} |")
    lines += ["", "Share: 1 - (band error with the reference's bounce / band error with SSDO's)^2, the part of "
              "the squared band error that goes when SSDO's bounce is swapped for the reference's (errors treated "
              "as independent).", ""]
    return lines


def _jsonable(data):
    if isinstance(data, dict):
        return {k: _jsonable(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_jsonable(v) for v in data]
    if isinstance(data, float) and math.isnan(data):
        return None
    if isinstance(data, (np.floating, np.integer)):
        return _jsonable(data.item())
    return data


def write(out: Path, data) -> dict:
    """DIR/frame_quality.md and .json; returns the data as the JSON holds it (what a report reads)."""
    data = json.loads(json.dumps(_jsonable(data)))
    out.mkdir(parents=True, exist_ok=True)
    (out / "frame_quality.md").write_text("\n".join(["# The finished frame against a converged render", ""]
                                                    + tables(data)) + "\n")
    (out / "frame_quality.json").write_text(json.dumps(data, indent=1))
    return data


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="folder for frame_quality.md and .json")
    parser.add_argument("--smoke", action="store_true", help="one scene at 64x48 (CI)")
    parser.add_argument("--scenes", nargs="*", help="subset of the sample scenes")
    parser.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), help="frame size (default 320 240)")
    parser.add_argument("--reference-samples", type=int, help="the reference's samples (default 1024)")
    parser.add_argument("--report-only", action="store_true", help="rewrite frame_quality.md from DIR's json")
    args = parser.parse_args(argv)
    if args.report_only:
        write(args.out, json.loads((args.out / "frame_quality.json").read_text()))
        return 0
    config = SMOKE if args.smoke else FULL
    changes = {}
    if args.scenes:
        changes["scenes"] = tuple(args.scenes)
    if args.size:
        changes["width"], changes["height"] = args.size
    if args.reference_samples:
        changes["reference_samples"] = args.reference_samples
    config = FrameConfig(**{**asdict(config), **changes})
    log = lambda message: print(f"bench: {message}", flush=True)
    from . import blender_runs as blender

    with tempfile.TemporaryDirectory(prefix="ssdo_frame_") as folder:
        data = run(blender, config, folder, log)
    write(args.out, data)
    log(f"wrote {args.out / 'frame_quality.md'}")
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
