"""One scene's contenders as measured rows: the record every contender fills, how it is scored
against the reference, and the engines' own renders (Cycles', Eevee's and Eevee's passes lit by
SSDO); SSDO's own contenders are bench/ssdo_contenders.py."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .config import ONE_BOUNCE


@dataclass
class Row:
    """One contender on one scene, as results.json keeps it: its seconds and its errors."""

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


def score(ref, mask, final, indirect=None, direct=None):
    """A Row's errors, every contender scored alike: the lit image's relative RMSE and FLIP on the
    interior pixels, and Indirect and Direct where the contender has them."""
    from .metrics import flip_error, relative_rmse

    masked = lambda image: np.where(mask[..., None], image, 0.0)
    return dict(rmse_final=relative_rmse(final, ref["final"], mask),
                flip_final=flip_error(masked(final), masked(ref["final"])),
                rmse_indirect=relative_rmse(indirect, ref["indirect"], mask) if indirect is not None else math.nan,
                rmse_direct=relative_rmse(direct, ref["world_direct"], mask) if direct is not None else math.nan)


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
                        **score(ref, mask, passes["combined"], None if denoise else passes["diffuse_indirect"])))
        log(f"{scene_name}: {rows[-1].contender}: {seconds:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")
    extra = [("Cycles 0 bounces 16 spp", "Cycles 0 bounces", dict(max_bounces=0))]
    if config.fast_gi:
        extra.append(("Cycles Fast GI 16 spp", "Cycles Fast GI", dict(max_bounces=1, fast_gi=True)))
    for name, family, options in extra:
        passes, seconds = blender.render_cycles(scene, folder, 16, seed=7, **options)
        rows.append(Row(scene_name, name, family, 16, seconds, math.nan,
                        **score(ref, mask, passes["combined"], passes["diffuse_indirect"])))
    return rows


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
        rows.append(Row(scene_name, name, "Eevee", 0, seconds, math.nan, **score(ref, mask, passes["combined"])))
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
                        **score(ref, mask, lighting.lit, lighting.indirect, direct)))
        log(f"{scene_name}: {name}: passes {pass_seconds:.2f} s (software GL) + kernel {kernel:.2f} s, "
            f"final rel. RMSE {rows[-1].rmse_final:.3f}")
    return rows
