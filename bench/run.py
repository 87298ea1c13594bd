"""Run time against error: SSDO against Cycles on the sample scenes, side by side in one run.

    python -m bench --out DIR            # full run (about an hour on 2 cores: Eevee's rows, the pipeline's)
    python -m bench --out DIR --smoke    # tiny images, few contenders, same outputs (CI)

Writes DIR/results.md (tables), DIR/error_vs_time_<scene>.png, DIR/pipeline_time.png and
DIR/results.json, and prints where SSDO is ahead of Cycles at equal time and where it is behind.
bench/pipeline.py's tables (production sizes, the heavy scene) come at the end, then
bench/frame_quality.py's (the finished frame, SSDO Combined, scored on the whole frame, its
silhouette band and its interior against a converged render; also DIR/frame_quality.md).

Reference: Cycles with exactly one diffuse bounce (max bounces 1, glossy, transmission and
specular off), rendered as two independent halves whose difference estimates its own noise.
References are cached in bench/cache/, keyed by scene file, Blender version and settings.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = Path(__file__).resolve().parent / "cache"
BENCH_VERSION = 1


@dataclass(frozen=True)
class Config:
    width: int
    height: int
    scenes: tuple
    reference_samples: int
    gbuffer_samples: int
    ssdo_samples: tuple
    cycles_samples: tuple
    oidn: bool
    fast_gi: bool
    scaling_sizes: tuple
    scaling_samples: tuple
    memory_check: bool
    marched: tuple = ()       # (samples, steps, radius, thickness) of the Marched contenders
    guard_bands: tuple = ()   # guard band percentages tried with the default settings
    classic_radius: float = 0.5   # pinned, so results do not move with the add-on's defaults
    bitmask: tuple = ()       # (slices, steps, radius, thickness) of the Bitmask contenders
    classic_radii: tuple = () # Classic at N=16 with these radii too: the paper's estimator at its best
    world_pass_samples: tuple = ()  # both world lights with the defaults at these pass samples
    production_size: tuple = (1920, 1080)   # the default against Classic N=16, in one run
    crawl_sizes: tuple = ((320, 240), (640, 480))   # bench.temporal: noise moving with the camera
    eevee: bool = False       # Eevee contenders (software GL here: about a minute a render)
    eevee_pass_samples: int = 16


FULL = Config(width=320, height=240, scenes=("cornell_box", "outdoor_sky", "object_on_ground", "street_canyon"),
              reference_samples=2048, gbuffer_samples=16, ssdo_samples=(4, 8, 16, 32, 64),
              cycles_samples=(1, 4, 16, 64), oidn=True, fast_gi=True,
              scaling_sizes=((256, 256), (640, 360), (1280, 720), (1920, 1080), (3840, 2160)),
              scaling_samples=(1, 2, 4, 8), memory_check=True,
              marched=((4, 8, 4.0, 1.0), (2, 16, 4.0, 1.0), (2, 32, 4.0, 1.0), (8, 16, 8.0, 1.0), (2, 16, 4.0, 0.5)),
              guard_bands=(10.0,),
              bitmask=((1, 16, 4.0, 0.6), (1, 24, 4.0, 0.6), (1, 48, 4.0, 0.6), (2, 36, 4.0, 0.6), (1, 36, 4.0, 0.5),
                       (1, 36, 4.0, 1.0), (1, 36, 8.0, 0.6), (1, 36, 2.0, 0.6)),
              classic_radii=(1.0, 2.0, 4.0), world_pass_samples=(4, 64), eevee=True)
SMOKE = Config(width=48, height=36, scenes=("cornell_box",), reference_samples=32, gbuffer_samples=4,
               ssdo_samples=(4, 8), cycles_samples=(1, 4), oidn=False, fast_gi=False,
               scaling_sizes=((64, 64), (128, 96)), scaling_samples=(1, 2), memory_check=False,
               marched=((4, 8, 4.0, 1.0),), guard_bands=(10.0,), bitmask=((1, 8, 4.0, 0.5),), classic_radii=(4.0,),
               world_pass_samples=(2,), production_size=(128, 96), crawl_sizes=((64, 48),))


@dataclass
class Row:
    scene: str
    contender: str
    family: str
    samples: int
    pipeline_s: float
    kernel_s: float
    rmse_final: float
    flip_final: float
    rmse_indirect: float
    rmse_direct: float
    seed_to_seed_indirect: float = math.nan   # seed 1 against seed 2, SSDO Indirect
    seed_to_seed_final: float = math.nan      # seed 1 against seed 2, the lit image


# The paper's estimator as it was published: every pixel traced, its interleaving blur alone.
# The references hold one diffuse bounce (max_bounces 1), so every contender is lit with one too;
# frame_quality scores the default's own bounces against the scenes' converged frames.
ONE_BOUNCE = dict(diffuse_bounces=1)
PAPER = dict(resolution=1, smoothing=0, **ONE_BOUNCE)
RESOLUTION_LADDER = ((1, "full"), (2, "half"), (4, "quarter"))   # (factor, settings.resolution_name)


# -- references ----------------------------------------------------------------------------------

def _reference_key(blender, scene_name, config) -> str:
    digest = hashlib.sha1()
    digest.update(blender.scene_file(scene_name).read_bytes())
    import bpy
    digest.update(repr((BENCH_VERSION, bpy.app.version_string, config.width, config.height,
                        config.reference_samples)).encode())
    return digest.hexdigest()[:16]


def reference(blender, scene_name, config, folder, log):
    """Converged one-bounce passes and the world-only direct light, cached on disk."""
    CACHE.mkdir(exist_ok=True)
    path = CACHE / f"{scene_name}_{_reference_key(blender, scene_name, config)}.npz"
    if path.is_file():
        log(f"{scene_name}: reference from cache {path.name}")
        return dict(np.load(path))
    log(f"{scene_name}: rendering the reference ({config.reference_samples} samples, one bounce)")
    half = max(1, config.reference_samples // 2)
    scene = blender.open_scene(scene_name, config.width, config.height)
    a, _ = blender.render_cycles(scene, folder, half, max_bounces=1, seed=1, tag="ref_a")
    b, _ = blender.render_cycles(scene, folder, half, max_bounces=1, seed=2, tag="ref_b")
    # Direct light from the world alone converges much faster than the bounce.
    world, _ = blender.render_cycles(scene, folder, max(1, half // 2), max_bounces=0, lamps=False, seed=3,
                                     tag="ref_world")
    final_a, final_b = a["combined"], b["combined"]
    data = {"final": 0.5 * (final_a + final_b), "final_a": final_a, "final_b": final_b,
            "indirect": 0.5 * (a["diffuse_indirect"] + b["diffuse_indirect"]),
            "world_direct": world["diffuse_direct"], "diffuse_color": a["diffuse_color"],
            "normal": a["normal"]}
    np.savez_compressed(path, **data)
    return data


# -- contenders ----------------------------------------------------------------------------------

def _score(ref, mask, final, indirect=None, direct=None):
    from .metrics import flip_error, relative_rmse

    masked = lambda image: np.where(mask[..., None], image, 0.0)
    return dict(rmse_final=relative_rmse(final, ref["final"], mask),
                flip_final=flip_error(masked(final), masked(ref["final"])),
                rmse_indirect=relative_rmse(indirect, ref["indirect"], mask) if indirect is not None else math.nan,
                rmse_direct=relative_rmse(direct, ref["world_direct"], mask) if direct is not None else math.nan)


def ssdo_rows(blender, scene_name, config, ref, mask, folder, log):
    """Every SSDO contender, lit through the add-on's one recipe from the add-on's own pass render:
    the default world light (traced: the world kept in the pass render), and the other choice."""
    scene = blender.open_scene(scene_name, config.width, config.height)
    from ssdo_addon import SSDOSettings
    from ssdo_addon.lighting.recipe import DEFAULT_WORLD_LIGHT, PassContents, light_passes

    camera, environment = blender.ssdo_inputs(scene)
    from .metrics import relative_rmse

    rendered = {}

    default_world = PassContents.for_world_light(DEFAULT_WORLD_LIGHT, "CYCLES").world_light   # these are Cycles passes

    def pass_render(world_light, samples, denoise=True):
        key = (world_light, samples, denoise)
        if key not in rendered:
            contents = PassContents.for_world_light(world_light)
            passes, seconds, _, _ = blender.ssdo_pass_render(scene, folder, samples,
                                                             keep_world=contents.direct_has_world, denoise=denoise)
            rendered[key] = (passes, seconds, contents)
        return rendered[key]

    rows = []
    images = {"reference": ref["final"]}

    def lit(name, family, settings, world_light=default_world, pass_samples=config.gbuffer_samples,
            denoise=True, seed_pair=False):
        """One SSDO contender: kernel + write-back timed, scored on the lit image; with seed_pair,
        also lit with seeds 1 and 2, whose difference is the estimator's residual noise alone."""
        passes, pass_seconds, contents = pass_render(world_light, pass_samples, denoise)
        start = time.perf_counter()
        lighting = light_passes(passes, camera, settings, contents, environment)
        kernel = time.perf_counter() - start
        write = blender.write_back_seconds(lighting, passes.diffuse_color)
        direct = lighting.direct if not contents.direct_has_world else None
        noise = {}
        if seed_pair:
            one, two = (light_passes(passes, camera, settings.with_(seed=seed), contents, environment)
                        for seed in (1, 2))
            noise = dict(seed_to_seed_indirect=relative_rmse(one.indirect, two.indirect, mask),
                         seed_to_seed_final=relative_rmse(one.lit, two.lit, mask))
        rows.append(Row(scene_name, name, family, settings.samples, pass_seconds + kernel + write, kernel,
                        **_score(ref, mask, lighting.lit, lighting.indirect, direct), **noise))
        log(f"{scene_name}: {name}: {rows[-1].pipeline_s:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")
        images[name] = lighting.lit
        return lighting

    for samples in config.ssdo_samples:
        for denoise in (False, True):
            family = "SSDO classic raw" if not denoise else "SSDO classic denoised"
            lit(f"{family} N={samples}", family, SSDOSettings(samples=samples, radius=config.classic_radius,
                                                              denoise=denoise, mode="classic", **PAPER))
    for radius in config.classic_radii:
        lit(f"SSDO classic denoised N=16 r={radius:g}", "SSDO classic, other radii",
            SSDOSettings(samples=16, radius=radius, mode="classic", **PAPER))
    for samples, steps, radius, thickness in config.marched:
        lit(f"SSDO marched N={samples} steps={steps} r={radius:g} thickness={thickness:g}", "SSDO marched",
            SSDOSettings(samples=samples, radius=radius, mode="marched", steps=steps, thickness=thickness, **PAPER))
    for slices, steps, radius, thickness in config.bitmask:
        lit(f"SSDO bitmask N={slices} steps={steps} r={radius:g} thickness={thickness:g}", "SSDO bitmask",
            SSDOSettings(samples=slices, radius=radius, mode="bitmask", steps=steps, thickness=thickness,
                         **ONE_BOUNCE))
    defaults = SSDOSettings(**ONE_BOUNCE)
    lit(f"SSDO default: {describe(defaults)}, world {default_world}", "SSDO default", defaults, seed_pair=True)
    for factor, label in RESOLUTION_LADDER:
        lit(f"SSDO default, {label} resolution", "SSDO trace resolution", defaults.with_(resolution=factor),
            seed_pair=True)
    lit("SSDO default, pattern blur only (smoothing 0)", "SSDO smoothing", defaults.with_(smoothing=0),
        seed_pair=True)
    lit("SSDO default, radius 4 (a fixed range)", "SSDO reach", defaults.with_(radius=4.0))
    lit("SSDO default, the frame's border not continued", "SSDO reach", defaults.with_(continue_past_border=False))
    lit("SSDO default, surfaces not connected (each sample's slab alone)", "SSDO surfaces",
        defaults.with_(connect_surfaces=False))
    other = next(w for w in ("traced", "screen") if w != default_world)
    lit(f"SSDO default, world {other}", "SSDO world light", defaults, world_light=other)
    for pass_samples in config.world_pass_samples:
        for world_light in ("traced", "screen"):
            lit(f"SSDO default, world {world_light}, {pass_samples} pass samples", "SSDO world light", defaults,
                world_light=world_light, pass_samples=pass_samples)
    for world_light in ("traced", "screen"):
        lit(f"SSDO default, world {world_light}, pass light not denoised", "SSDO pass light not denoised",
            defaults, world_light=world_light, denoise=False)
    for percent in config.guard_bands:
        _, _, contents = pass_render(default_world, config.gbuffer_samples)
        wide, wide_seconds, border, wide_camera = blender.ssdo_pass_render(
            scene, folder, config.gbuffer_samples, guard_band=percent, keep_world=contents.direct_has_world)
        start = time.perf_counter()
        lighting = light_passes(wide, wide_camera, defaults, contents, environment)
        kernel = time.perf_counter() - start
        final, indirect = blender.crop(lighting.lit, border), blender.crop(lighting.indirect, border)
        name = f"SSDO default + guard band {percent:g}%"
        rows.append(Row(scene_name, name, "SSDO default + guard band", defaults.samples, wide_seconds + kernel,
                        kernel, **_score(ref, mask, final, indirect)))
        log(f"{scene_name}: {name}: {rows[-1].pipeline_s:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")
    # Classic SSAO from the same samples: ambient = mean world colour x AO, no bounce, on the
    # black-world passes (the ambient term is the world light).
    samples = 16 if 16 in config.ssdo_samples else config.ssdo_samples[-1]
    passes, pass_seconds, contents = pass_render("screen", config.gbuffer_samples)
    settings = SSDOSettings(samples=samples, radius=config.classic_radius, bounce=0.0, mode="classic", **PAPER)
    start = time.perf_counter()
    lighting = light_passes(passes, camera, settings, contents, environment)
    kernel = time.perf_counter() - start
    ambient = blender.mean_world_color(environment) * lighting.ao[..., None]
    final = passes.radiance + ambient * passes.diffuse_color
    rows.append(Row(scene_name, f"SSAO N={samples}", "SSAO", samples, pass_seconds + kernel, kernel,
                    **_score(ref, mask, final, np.zeros_like(final), ambient)))
    return rows, images


def eevee_rows(blender, scene_name, config, ref, mask, folder, log):
    """Where Eevee users stand: Eevee's own image (default settings, then ray tracing on), and
    Eevee's passes lit by the add-on with either world light. Times are software GL here (not a
    GPU's): the tables give SSDO's kernel time apart, to add to a GPU's pass render."""
    from ssdo_addon import SSDOSettings
    from ssdo_addon.lighting.recipe import PassContents, light_passes

    rows = []
    for raytracing in (False, True):
        scene = blender.open_scene(scene_name, config.width, config.height)
        passes, seconds = blender.render_eevee(scene, folder, raytracing=raytracing)
        name = "Eevee, ray tracing on" if raytracing else "Eevee, default settings"
        rows.append(Row(scene_name, name, "Eevee", 0, seconds, math.nan, **_score(ref, mask, passes["combined"])))
        log(f"{scene_name}: {name}: {seconds:.2f} s (software GL), final rel. RMSE {rows[-1].rmse_final:.3f}")
    defaults = SSDOSettings(**ONE_BOUNCE)
    for world_light in ("traced", "screen"):
        scene = blender.open_scene(scene_name, config.width, config.height)
        camera, environment = blender.ssdo_inputs(scene)
        contents = PassContents.for_world_light(world_light)
        passes, pass_seconds, _, _ = blender.ssdo_pass_render(scene, folder, config.eevee_pass_samples,
                                                              keep_world=contents.direct_has_world, engine="EEVEE")
        start = time.perf_counter()
        lighting = light_passes(passes, camera, defaults, contents, environment)
        kernel = time.perf_counter() - start
        auto = PassContents.for_world_light("auto", "EEVEE") == contents
        name = (f"Eevee passes + SSDO default, world {'kept in the passes' if world_light == 'traced' else 'screen space'}"
                + (" (auto)" if auto else ""))
        direct = lighting.direct if not contents.direct_has_world else None
        rows.append(Row(scene_name, name, "Eevee + SSDO", defaults.samples, pass_seconds + kernel, kernel,
                        **_score(ref, mask, lighting.lit, lighting.indirect, direct)))
        log(f"{scene_name}: {name}: passes {pass_seconds:.2f} s (software GL) + kernel {kernel:.2f} s, "
            f"final rel. RMSE {rows[-1].rmse_final:.3f}")
    return rows


def eevee_table(rows) -> list[str]:
    lines = ["| scene | contender | final rel. RMSE | final FLIP | Eevee render (s, software GL) | SSDO kernel (s) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r.family in ("Eevee", "Eevee + SSDO"):
            render = r.pipeline_s - (r.kernel_s if not math.isnan(r.kernel_s) else 0.0)
            lines.append(f"| {r.scene} | {r.contender} | {_fmt(r.rmse_final)} | {_fmt(r.flip_final)} | "
                         f"{render:.1f} | {_fmt(r.kernel_s, 2)} |")
    for r in rows:
        if r.family == "Cycles 1 bounce" and r.samples == 16:
            lines.append(f"| {r.scene} | {r.contender} (for scale) | {_fmt(r.rmse_final)} | {_fmt(r.flip_final)} | "
                         "n/a | n/a |")
    return lines


def describe(settings) -> str:
    """A contender's name for a settings object, e.g. 'bitmask N=1 steps=32 r=4 thickness=0.5'."""
    text = f"{settings.mode} N={settings.samples}"
    if settings.mode != "classic":
        text += f" steps={settings.steps}"
    text += (f" r={settings.radius:g}" if settings.radius else " r=frame") + (f" thickness={settings.thickness:g}" if settings.mode != "classic" else "")
    from ssdo_addon.config.settings import resolution_name

    return text + f" resolution={resolution_name(settings.resolution)} smoothing={settings.smoothing}" \
        + (f" bounces={settings.diffuse_bounces}" if settings.diffuse_bounces != 1 else "")


def cycles_rows(blender, scene_name, config, ref, mask, folder, log):
    scene = blender.open_scene(scene_name, config.width, config.height)
    rows = []
    variants = [(s, False) for s in config.cycles_samples]
    if config.oidn:
        variants += [(s, True) for s in config.cycles_samples]
    for samples, denoise in variants:
        passes, seconds = blender.render_cycles(scene, folder, samples, max_bounces=1, denoise=denoise, seed=7)
        family = "Cycles 1 bounce + OIDN" if denoise else "Cycles 1 bounce"
        rows.append(Row(scene_name, f"{family} {samples} spp", family, samples, seconds, math.nan,
                        **_score(ref, mask, passes["combined"], None if denoise else passes["diffuse_indirect"])))
        log(f"{scene_name}: {rows[-1].contender}: {seconds:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")
    extra = [("Cycles 0 bounces 16 spp", "Cycles 0 bounces", dict(max_bounces=0))]
    if config.fast_gi:
        extra.append(("Cycles Fast GI 16 spp", "Cycles Fast GI", dict(max_bounces=1, fast_gi=True)))
    for name, family, options in extra:
        passes, seconds = blender.render_cycles(scene, folder, 16, seed=7, **options)
        rows.append(Row(scene_name, name, family, 16, seconds, math.nan,
                        **_score(ref, mask, passes["combined"], passes["diffuse_indirect"])))
    return rows


# -- scaling -------------------------------------------------------------------------------------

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


# -- check images --------------------------------------------------------------------------------

# Regions an artist looks at first, as fractions of the frame (top, bottom, left, right): in the
# Cornell box the ceiling (lit by the bounce alone) and the blocks' faces and bases.
CROPS = {"cornell_box": {"ceiling": (0.04, 0.22, 0.26, 0.74), "blocks": (0.42, 0.96, 0.28, 0.72)}}
CHECK_CONTENDERS = ("SSDO default", "SSDO default, pattern blur only (smoothing 0)", "reference")
CROP_ZOOM = 3


def _display(image) -> np.ndarray:
    from .metrics import tonemap

    return (tonemap(image) * 255 + 0.5).astype(np.uint8)


def write_check_image(out: Path, scene_name: str, images: dict) -> None:
    """check_<scene>.png: the default, the default with the paper's blur alone, and the reference,
    side by side at 100%; crops_<scene>.png: the CROPS regions of each, magnified CROP_ZOOM times
    (nearest neighbour, so every pixel shows as it is)."""
    import OpenImageIO as oiio

    default = next(image for name, image in images.items() if name.startswith("SSDO default:"))
    chosen = [default] + [images[name] for name in CHECK_CONTENDERS[1:]]
    frames = [_display(image) for image in chosen]
    gap = np.full((frames[0].shape[0], 4, 3), 255, np.uint8)
    strip = np.concatenate(sum(([f, gap] for f in frames), [])[:-1], axis=1)
    oiio.ImageBuf(np.ascontiguousarray(strip)).write(str(out / f"check_{scene_name}.png"))
    crops = CROPS.get(scene_name)
    if not crops:
        return
    height, width = frames[0].shape[:2]
    rows = []
    for top, bottom, left, right in crops.values():
        region = (slice(int(top * height), int(bottom * height)), slice(int(left * width), int(right * width)))
        pieces = [np.repeat(np.repeat(f[region], CROP_ZOOM, 0), CROP_ZOOM, 1) for f in frames]
        gap = np.full((pieces[0].shape[0], 8, 3), 255, np.uint8)
        rows.append(np.concatenate(sum(([p, gap] for p in pieces), [])[:-1], axis=1))
    width_max = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 8), (0, width_max - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    oiio.ImageBuf(np.ascontiguousarray(np.concatenate(rows, axis=0))).write(str(out / f"crops_{scene_name}.png"))


# -- report --------------------------------------------------------------------------------------

def _fmt(value, digits=3):
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def comparisons(rows) -> list[str]:
    """Each SSDO point against Cycles' best error at the same time (log-log interpolation)."""
    lines = []
    for scene in sorted({r.scene for r in rows}):
        cycles = sorted((r for r in rows if r.scene == scene and r.family.startswith("Cycles 1 bounce")),
                        key=lambda r: r.pipeline_s)
        if len(cycles) < 2:
            continue
        for row in (r for r in rows if r.scene == scene and r.family.startswith("SSDO")):
            times = np.log([r.pipeline_s for r in cycles])
            errors = [r.rmse_final for r in cycles]
            best_at_time = min((e for r, e in zip(cycles, errors) if r.pipeline_s <= row.pipeline_s), default=None)
            if best_at_time is None:
                best_at_time = float(np.exp(np.interp(np.log(row.pipeline_s), times, np.log(errors))))
                basis = "extrapolated"
            else:
                basis = "best Cycles finished by then"
            verdict = "ahead of" if row.rmse_final < best_at_time else "behind"
            lines.append(f"{scene}: {row.contender} ({row.pipeline_s:.2f} s, error {row.rmse_final:.3f}) is "
                         f"{verdict} Cycles at equal time ({best_at_time:.3f}, {basis})")
    return lines


def acceptance(rows) -> list[str]:
    """The defaults against Classic at the same kernel time, scene by scene (the issue's bar: at
    most half of Classic's final error). Classic at the same time = its best row whose kernel
    took no longer than the default's (its fastest row if none did); once with the pinned radius,
    once over every radius tried."""
    lines = ["| scene | default kernel (s) | default error | Classic r=0.5 at that time | ratio | "
             "Classic, best radius, at that time | ratio |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for scene in sorted({r.scene for r in rows}):
        default = next((r for r in rows if r.scene == scene and r.family == "SSDO default"), None)
        if default is None:
            continue

        def classic_at_time(families):
            pool = [r for r in rows if r.scene == scene and r.family in families]
            in_time = [r for r in pool if r.kernel_s <= default.kernel_s]
            return min(in_time, key=lambda r: r.rmse_final) if in_time else min(pool, key=lambda r: r.kernel_s)

        pinned = classic_at_time({"SSDO classic raw", "SSDO classic denoised"})
        best = classic_at_time({"SSDO classic raw", "SSDO classic denoised", "SSDO classic, other radii"})
        lines.append(f"| {scene} | {default.kernel_s:.2f} | {default.rmse_final:.3f} | {pinned.rmse_final:.3f} "
                     f"({pinned.contender}) | {default.rmse_final / pinned.rmse_final:.2f} | {best.rmse_final:.3f} "
                     f"({best.contender}) | {default.rmse_final / best.rmse_final:.2f} |")
    return lines


def against_no_gi(rows) -> list[str]:
    """The default's final error against the engine's direct light alone (Cycles with 0 bounces:
    what a render without GI shows), scene by scene: the ratio is what the add-on buys."""
    lines = ["| scene | default error | no GI (Cycles 0 bounces) | default / no GI | better by |",
             "| --- | --- | --- | --- | --- |"]
    for scene in sorted({r.scene for r in rows}):
        default = next((r for r in rows if r.scene == scene and r.family == "SSDO default"), None)
        none = next((r for r in rows if r.scene == scene and r.family == "Cycles 0 bounces"), None)
        if default is None or none is None:
            continue
        lines.append(f"| {scene} | {default.rmse_final:.3f} | {none.rmse_final:.3f} | "
                     f"{default.rmse_final / none.rmse_final:.2f} | {none.rmse_final / default.rmse_final:.1f}x |")
    return lines


def _auto_label(height: int) -> str:
    from ssdo_addon.estimators.resolution import trace_factor
    from ssdo_addon.config.settings import resolution_name

    return resolution_name(trace_factor(0, height))


def quality(rows) -> list[str]:
    lines = ["| scene | final rel. RMSE | final FLIP | seed-to-seed Indirect | seed-to-seed final | kernel (s) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r.family in ("SSDO default", "SSDO smoothing"):
            name = r.scene if r.family == "SSDO default" else f"{r.scene}, pattern blur only"
            lines.append(f"| {name} | {_fmt(r.rmse_final)} | {_fmt(r.flip_final)} | "
                         f"{_fmt(r.seed_to_seed_indirect)} | {_fmt(r.seed_to_seed_final, 4)} | {_fmt(r.kernel_s, 2)} |")
    return lines


def resolution_ladder(rows) -> list[str]:
    lines = ["| scene | resolution | final rel. RMSE | final FLIP | seed-to-seed Indirect | kernel (s) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r.family == "SSDO trace resolution":
            label = r.contender.split(", ")[-1].replace(" resolution", "")
            lines.append(f"| {r.scene} | {label} | {_fmt(r.rmse_final)} | {_fmt(r.flip_final)} | "
                         f"{_fmt(r.seed_to_seed_indirect)} | {_fmt(r.kernel_s, 2)} |")
    return lines


def write_report(out: Path, rows, references, scaling_data, config, seconds):
    import bpy
    import platform

    lines = ["# SSDO benchmark", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, {platform.python_version()}, "
             f"Blender {bpy.app.version_string}. Images {config.width}x{config.height}; reference "
             f"{config.reference_samples} spp Cycles, one diffuse bounce. Whole run {seconds:.0f} s.", "",
             "Errors are relative RMSE over geometry pixels (final = the lit diffuse image; Indirect against the "
             "reference's Diffuse Indirect; Direct against the world-only direct light) and mean FLIP of the "
             "final image. Time is the whole pipeline: pass render + kernel + write-back for SSDO, the render "
             "for Cycles.", ""]
    for scene in config.scenes:
        lines += [f"## {scene}", "", f"Reference noise (relative RMSE of the final image): "
                  f"{_fmt(references[scene], 4)}", "",
                  "| contender | time (s) | kernel (s) | final rel. RMSE | final FLIP | Indirect rel. RMSE | Direct rel. RMSE |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for r in (r for r in rows if r.scene == scene):
            lines.append(f"| {r.contender} | {_fmt(r.pipeline_s, 2)} | {_fmt(r.kernel_s, 2)} | {_fmt(r.rmse_final)} "
                         f"| {_fmt(r.flip_final)} | {_fmt(r.rmse_indirect)} | {_fmt(r.rmse_direct)} |")
        lines += ["", f"![error against time]({f'error_vs_time_{scene}.png'})",
                  f"![SSDO estimators by kernel time]({f'kernel_time_{scene}.png'})", ""]
    lines += ["## Image quality at the defaults", "",
              "Seed-to-seed: the same passes lit with seed 1 and seed 2; their relative RMSE is the estimator's "
              "residual noise alone (its bias cancels).", ""] + quality(rows) + [""]
    lines += ["## Trace resolution", "", "The default traced on every pixel, one in 2x2 and one in 4x4 (auto picks "
              f"the coarsest with at least 120 rows: at {config.width}x{config.height}, "
              f"{_auto_label(config.height)}).", ""] + resolution_ladder(rows) + [""]
    if any(r.family == "Eevee" for r in rows):
        lines += ["## Eevee users", "", "Eevee's own image at its default settings and with ray tracing on, and "
                  "Eevee's passes lit by SSDO (the same reference). Eevee runs on software GL on this machine, so "
                  "its times are not a GPU's; SSDO's kernel time is apart, to add to a GPU's pass render.", ""]
        lines += eevee_table(rows) + [""]
    lines += ["## The default against no GI", ""] + against_no_gi(rows) + [""]
    lines += ["## The defaults against Classic at the same kernel time", ""] + acceptance(rows) + [""]
    lines += ["## Where SSDO stands against Cycles at equal time", ""] + [f"- {l}" for l in comparisons(rows)]
    lines += ["", f"## Kernel scaling (analytic room scene, all cores, {scaling_data['settings']})", "",
              "| pixels | N | seconds |", "| --- | --- | --- |"]
    lines += [f"| {w}x{h} | {scaling_data['samples']} | {t:.2f} |" for w, h, t in scaling_data["by_size"]]
    w, h = scaling_data["by_samples_size"]
    lines += [f"| {w}x{h} | {n} | {t:.2f} |" for n, t in scaling_data["by_samples"]]
    production = scaling_data.get("production")
    if production:
        w, h = production["size"]
        lines += ["", f"### {w}x{h}, analytic room, one run", "",
                  "| kernel | seconds | against Classic N=16 |", "| --- | --- | --- |",
                  f"| Classic N=16 (the paper's: full resolution, its blur only) | {production['classic']:.2f} | 1.00 |",
                  f"| default ({scaling_data['settings']}) | {production['default']:.2f} | "
                  f"{production['default'] / production['classic']:.2f} |"]
        lines += [f"| default at {label} resolution | {production[label]:.2f} | "
                  f"{production[label] / production['classic']:.2f} |" for _, label in RESOLUTION_LADDER]
    if scaling_data.get("crawl"):
        from . import temporal

        lines += ["", "## Crawl: the noise when the camera moves", "",
                  f"The analytic room over {temporal.FRAMES} frames of a slow orbit ({temporal.DEGREES_PER_FRAME} "
                  "degrees a frame): the relative RMSE of SSDO Indirect on the same surface points in consecutive "
                  "frames at the defaults, against the converged estimator's own (32 slices, every pixel, no "
                  "smoothing), which is what the view change itself makes. A ratio of 1 is no crawl.", ""] + temporal.table(scaling_data["crawl"])
    if scaling_data.get("memory_4k_n32"):
        lines += ["", f"3840x2160, default settings: {scaling_data['memory_4k_n32']}."]
    (out / "results.md").write_text("\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps({"rows": [asdict(r) for r in rows], "reference_noise": references,
                                                  "scaling": scaling_data, "seconds": seconds,
                                                  "config": asdict(config)}, indent=1))


def plot(out: Path, rows, config):
    """Per scene: everything by pipeline time, and SSDO's estimators alone by kernel time (the pass
    render they share left out), where the bar "half of Classic's error at the same kernel time"
    is read."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for scene in config.scenes:
        # Eevee's times are software GL's here, not comparable on a time axis (its own table has them)
        here = [r for r in rows if r.scene == scene and not r.family.startswith("Eevee")]
        _error_plot(plt, out / f"error_vs_time_{scene}.png", here, lambda r: r.pipeline_s, "pipeline time (s)",
                    f"{scene}: error against time", connect=True)
        classic = [r.rmse_final for r in here if r.family in ("SSDO classic raw", "SSDO classic denoised")]
        _error_plot(plt, out / f"kernel_time_{scene}.png", [r for r in here if r.family.startswith("SSDO")],
                    lambda r: r.kernel_s, "kernel time (s)", f"{scene}: SSDO estimators by kernel time",
                    connect=False, half=0.5 * min(classic) if classic else None)


def _error_plot(plt, path: Path, rows, time_of, xlabel, title, connect, half=None):
    figure, axis = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    families = list(dict.fromkeys(r.family for r in rows))
    for family in families:
        xs, ys = zip(*sorted((time_of(r), r.rmse_final) for r in rows if r.family == family))
        axis.plot(xs, ys, marker="o", label=family, linestyle="-" if connect and len(xs) > 1 else "none")
    if half is not None:
        axis.axhline(half, color="grey", linestyle="--", linewidth=1, label="half of Classic's best (r=0.5)")
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xlabel(xlabel)
    axis.set_ylabel("final image relative RMSE")
    axis.set_title(title)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="folder for results.md and the plots")
    parser.add_argument("--smoke", action="store_true", help="tiny images and few contenders (CI)")
    parser.add_argument("--scenes", nargs="*", help="subset of the sample scenes")
    parser.add_argument("--skip-pipeline", action="store_true",
                        help="leave out bench.pipeline's tables (the resolution ladder, pass samples, the heavy scene)")
    parser.add_argument("--skip-frame-quality", action="store_true",
                        help="leave out bench.frame_quality's tables (the finished frame, edges included)")
    parser.add_argument("--report-only", action="store_true",
                        help="render nothing: rewrite results.md and the plots from DIR's results.json "
                             "(and pipeline.json, frame_quality.json)")
    args = parser.parse_args(argv)
    if args.report_only:
        return report_only(args.out, args.smoke)
    config = SMOKE if args.smoke else FULL
    if args.scenes:
        config = Config(**{**asdict(config), "scenes": tuple(args.scenes)})
    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(f"bench: {message}", flush=True)
    from . import blender_runs as blender

    start = time.perf_counter()
    rows, noise = [], {}
    with tempfile.TemporaryDirectory(prefix="ssdo_bench_") as folder:
        for scene_name in config.scenes:
            ref = reference(blender, scene_name, config, folder, log)
            from .metrics import interior_mask
            mask = interior_mask(ref["normal"])
            from .metrics import reference_noise
            noise[scene_name] = reference_noise(ref["final_a"], ref["final_b"], mask)
            scene_rows, images = ssdo_rows(blender, scene_name, config, ref, mask, folder, log)
            rows += scene_rows
            write_check_image(args.out, scene_name, images)
            rows += cycles_rows(blender, scene_name, config, ref, mask, folder, log)
            if config.eevee:
                rows += eevee_rows(blender, scene_name, config, ref, mask, folder, log)
        pipeline_data = None
        if not args.skip_pipeline:
            from . import pipeline

            pipeline_config = pipeline.SMOKE if args.smoke else pipeline.FULL
            pipeline_data = pipeline.run(blender, pipeline_config, config, folder, log)
        frame_data = None
        if not args.skip_frame_quality:
            from . import frame_quality

            frame_config = frame_quality.SMOKE if args.smoke else frame_quality.FULL
            frame_data = frame_quality.write(args.out, frame_quality.run(blender, frame_config, folder, log))
    scaling_data = scaling(config, log)
    from . import temporal

    scaling_data["crawl"] = temporal.crawl(config.crawl_sizes)
    log("crawl: " + "; ".join(f"{r['size'][0]}x{r['size'][1]} ratio {r['ratio']:.2f}" for r in scaling_data["crawl"]))
    if pipeline_data is not None:
        (args.out / "pipeline.json").write_text(json.dumps(pipeline_data, indent=1))
    publish(args.out, rows, noise, scaling_data, config, time.perf_counter() - start, pipeline_data, frame_data)
    log(f"wrote {args.out / 'results.md'}")
    from ssdo_blender.pipeline.console import remove_blender_session_folder

    remove_blender_session_folder()
    return 0


def publish(out: Path, rows, noise, scaling_data, config, seconds, pipeline_data=None, frame_data=None) -> None:
    """results.md, results.json and the plots from the measured data (and bench.pipeline's and
    bench.frame_quality's, if any)."""
    write_report(out, rows, noise, scaling_data, config, seconds)
    plot(out, rows, config)
    if pipeline_data is not None:
        from . import pipeline

        with open(out / "results.md", "a") as report:
            report.write("\n" + "\n".join(pipeline.tables(pipeline_data)) + "\n\n"
                         "![where the time goes](pipeline_time.png)\n")
        pipeline.plot(out, pipeline_data)
    if frame_data is not None:
        from . import frame_quality

        with open(out / "results.md", "a") as report:
            report.write("\n## The finished frame (SSDO Combined), edges included\n\n"
                         + "\n".join(frame_quality.tables(frame_data)) + "\n")
    for line in acceptance(rows) + comparisons(rows):
        print(line)


def config_from_json(kind, fields: dict):
    """A frozen config dataclass back from JSON, whose tuples (and tuples of tuples) came back as lists."""
    as_tuple = lambda v: tuple(as_tuple(x) for x in v) if isinstance(v, list) else v
    return kind(**{k: as_tuple(v) for k, v in fields.items()})


def report_only(out: Path, smoke: bool) -> int:
    """Rewrite results.md and the plots from DIR/results.json (and DIR/pipeline.json, which
    `python -m bench.pipeline --out DIR` writes): after editing a table, or to merge the two runs."""
    if not (out / "results.json").is_file():
        print(f"bench: error: {out / 'results.json'} does not exist: --report-only rewrites the tables of a "
              f"finished run (python -m bench --out {out}); bench/results holds the published one", file=sys.stderr)
        return 2
    data = json.loads((out / "results.json").read_text())
    rows = [Row(**r) for r in data["rows"]]
    seconds = data.get("seconds")
    if seconds is None:   # a results.json from before it kept the run's time: the old report has it
        import re

        found = re.search(r"Whole run (\d+) s", (out / "results.md").read_text()) if (out / "results.md").is_file() else None
        seconds = float(found.group(1)) if found else math.nan
    pipeline_path = out / "pipeline.json"
    pipeline_data = json.loads(pipeline_path.read_text()) if pipeline_path.is_file() else None
    frame_path = out / "frame_quality.json"
    frame_data = json.loads(frame_path.read_text()) if frame_path.is_file() else None
    if "config" in data:    # as measured
        config = config_from_json(Config, data["config"])
    else:                   # a results.json from before it kept its configuration
        config = Config(**{**asdict(SMOKE if smoke else FULL), "scenes": tuple(dict.fromkeys(r.scene for r in rows))})
    publish(out, rows, data["reference_noise"], data["scaling"], config, seconds, pipeline_data, frame_data)
    return 0
