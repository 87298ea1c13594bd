"""One scene's SSDO contenders, lit through the add-on's one recipe from the add-on's own pass
render: the paper's estimators, the defaults and what each of their choices is worth, the guard
band and SSAO from the same samples. Each pass render is made once and shared by the contenders
that light it."""

from __future__ import annotations

import time

import numpy as np

from .config import ONE_BOUNCE, PAPER, RESOLUTION_LADDER
from .contenders import Row, score


class SceneContenders:
    """One scene's pass renders (by world light, samples and denoising), and the rows and lit images
    its SSDO contenders add up to (the images go to the check images)."""

    def __init__(self, blender, scene_name, config, ref, mask, folder, log):
        self.blender, self.scene_name, self.config = blender, scene_name, config
        self.ref, self.mask, self.folder, self.log = ref, mask, folder, log
        self.scene = blender.open_scene(scene_name, config.width, config.height)
        from ssdo_addon.lighting.recipe import DEFAULT_WORLD_LIGHT, PassContents

        self.camera, self.environment = blender.ssdo_inputs(self.scene)
        self.rendered = {}
        self.default_world = PassContents.for_world_light(DEFAULT_WORLD_LIGHT, "CYCLES").world_light   # these are Cycles passes
        self.rows = []
        self.images = {"reference": ref["final"]}

    def pass_render(self, world_light, samples, denoise=True):
        """(passes, seconds, PassContents) of the add-on's pass render for this world light, made once."""
        from ssdo_addon.lighting.recipe import PassContents

        key = (world_light, samples, denoise)
        if key not in self.rendered:
            contents = PassContents.for_world_light(world_light)
            passes, seconds, _, _ = self.blender.ssdo_pass_render(self.scene, self.folder, samples,
                                                                  keep_world=contents.direct_has_world, denoise=denoise)
            self.rendered[key] = (passes, seconds, contents)
        return self.rendered[key]

    def lit(self, name, family, settings, world_light=None, pass_samples=None, denoise=True, seed_pair=False):
        """One SSDO contender: kernel + write-back timed, scored on the lit image; with seed_pair,
        also lit with seeds 1 and 2, whose difference is the estimator's residual noise alone.
        (world_light: the default's unless given; pass_samples: the configuration's gbuffer_samples.)"""
        from ssdo_addon.lighting.recipe import light_passes

        from .metrics import relative_rmse

        world_light = self.default_world if world_light is None else world_light
        pass_samples = self.config.gbuffer_samples if pass_samples is None else pass_samples
        camera, environment, mask = self.camera, self.environment, self.mask
        passes, pass_seconds, contents = self.pass_render(world_light, pass_samples, denoise)
        start = time.perf_counter()
        lighting = light_passes(passes, camera, settings, contents, environment)
        kernel = time.perf_counter() - start
        write = self.blender.write_back_seconds(lighting, passes.diffuse_color)
        direct = lighting.direct if not contents.direct_has_world else None
        noise = {}
        if seed_pair:
            one, two = (light_passes(passes, camera, settings.with_(seed=seed), contents, environment)
                        for seed in (1, 2))
            noise = dict(seed_to_seed_indirect=relative_rmse(one.indirect, two.indirect, mask),
                         seed_to_seed_final=relative_rmse(one.lit, two.lit, mask))
        rows = self.rows
        rows.append(Row(self.scene_name, name, family, settings.samples, pass_seconds + kernel + write, kernel,
                        **score(self.ref, mask, lighting.lit, lighting.indirect, direct), **noise))
        self.log(f"{self.scene_name}: {name}: {rows[-1].pipeline_s:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")
        self.images[name] = lighting.lit
        return lighting


def ssdo_rows(blender, scene_name, config, ref, mask, folder, log):
    """Every SSDO contender, lit through the add-on's one recipe from the add-on's own pass render:
    the default world light (traced: the world kept in the pass render), and the other choice."""
    contenders = SceneContenders(blender, scene_name, config, ref, mask, folder, log)
    from ssdo_addon import SSDOSettings

    _estimators(contenders)
    defaults = SSDOSettings(**ONE_BOUNCE)
    _defaults_and_their_choices(contenders, defaults)
    _guard_bands(contenders, defaults)
    _ssao(contenders)
    return contenders.rows, contenders.images


def _estimators(contenders) -> None:
    """The paper's estimator (raw and denoised, over samples and radii) and Marched, both at the
    paper's full resolution and blur alone, and Bitmask at the add-on's."""
    from ssdo_addon import SSDOSettings

    config, lit = contenders.config, contenders.lit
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


def _defaults_and_their_choices(contenders, defaults) -> None:
    """The defaults, then each of their choices changed alone: trace resolution, smoothing, reach,
    connected surfaces, the world light, the pass render's samples and its denoising."""
    config, lit, default_world = contenders.config, contenders.lit, contenders.default_world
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


def _guard_bands(contenders, defaults) -> None:
    """The defaults on a pass render wider than the frame by each guard band, cropped back to it."""
    from ssdo_addon.lighting.recipe import light_passes

    c = contenders
    blender, config, rows = c.blender, c.config, c.rows
    for percent in config.guard_bands:
        _, _, contents = c.pass_render(c.default_world, config.gbuffer_samples)
        wide, wide_seconds, border, wide_camera = blender.ssdo_pass_render(
            c.scene, c.folder, config.gbuffer_samples, guard_band=percent, keep_world=contents.direct_has_world)
        start = time.perf_counter()
        lighting = light_passes(wide, wide_camera, defaults, contents, c.environment)
        kernel = time.perf_counter() - start
        final, indirect = blender.crop(lighting.lit, border), blender.crop(lighting.indirect, border)
        name = f"SSDO default + guard band {percent:g}%"
        rows.append(Row(c.scene_name, name, "SSDO default + guard band", defaults.samples, wide_seconds + kernel,
                        kernel, **score(c.ref, c.mask, final, indirect)))
        c.log(f"{c.scene_name}: {name}: {rows[-1].pipeline_s:.2f} s, final rel. RMSE {rows[-1].rmse_final:.3f}")


def _ssao(contenders) -> None:
    """Classic SSAO from the same samples: ambient = mean world colour x AO, no bounce, on the
    black-world passes (the ambient term is the world light)."""
    from ssdo_addon import SSDOSettings
    from ssdo_addon.lighting.recipe import light_passes

    c = contenders
    config = c.config
    samples = 16 if 16 in config.ssdo_samples else config.ssdo_samples[-1]
    passes, pass_seconds, contents = c.pass_render("screen", config.gbuffer_samples)
    settings = SSDOSettings(samples=samples, radius=config.classic_radius, bounce=0.0, mode="classic", **PAPER)
    start = time.perf_counter()
    lighting = light_passes(passes, c.camera, settings, contents, c.environment)
    kernel = time.perf_counter() - start
    ambient = c.blender.mean_world_color(c.environment) * lighting.ao[..., None]
    final = passes.radiance + ambient * passes.diffuse_color
    c.rows.append(Row(c.scene_name, f"SSAO N={samples}", "SSAO", samples, pass_seconds + kernel, kernel,
                      **score(c.ref, c.mask, final, np.zeros_like(final), ambient)))


def describe(settings) -> str:
    """A contender's name for a settings object, e.g. 'bitmask N=1 steps=32 r=4 thickness=0.5'."""
    text = f"{settings.mode} N={settings.samples}"
    if settings.mode != "classic":
        text += f" steps={settings.steps}"
    text += (f" r={settings.radius:g}" if settings.radius else " r=frame") + (f" thickness={settings.thickness:g}" if settings.mode != "classic" else "")
    from ssdo_addon.config.settings import resolution_name

    return text + f" resolution={resolution_name(settings.resolution)} smoothing={settings.smoothing}" \
        + (f" bounces={settings.diffuse_bounces}" if settings.diffuse_bounces != 1 else "")
