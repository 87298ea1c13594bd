"""Where the add-on's time goes at production sizes, and what it adds to a studio's own render.

    python -m bench.pipeline --out DIR            # about 25 minutes on 2 cores; part of `python -m bench`
    python -m bench.pipeline --out DIR --smoke    # tiny sizes, same tables (CI)

Three tables, written to DIR/pipeline.md (and into results.md by `python -m bench`), with plots:

- **Resolution ladder**: the add-on's own pipeline (pass render, kernel, file I/O) against Cycles
  one bounce (16 spp, and 4 spp with OpenImageDenoise) from 320x240 up. Frames are 4:3 like the
  benchmark's 320x240 reference, so each is box-filtered down to the reference's pixels to be
  scored: no new reference is rendered (the top size, 1920x1440, has 1.33x the pixels of 1080p).
- **Pass samples at the top size**: how many samples the pass render's direct light needs.
- **Added to a real render**: city_block.blend (2,300 textured buildings, a statue of a million
  triangles) at 1920x1080 and a production sample count, Cycles with 0 and 1 diffuse bounces and
  0 bounces + SSDO on that render's own passes (Apply on Render's case), alone and with the
  add-on's context view around the frame at HEAVY_CONTEXT_SHARES, scored against a converged
  one-bounce reference at 480x270 (frames box-filtered down 4x).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import config as bench_config
from .config import ONE_BOUNCE, config_from_json
from .references import reference


@dataclass(frozen=True)
class PipelineConfig:
    ladder_scenes: tuple
    ladder_sizes: tuple          # (width, height), each a whole multiple of the reference's
    pass_variants: tuple         # (pass samples, pass light denoised) tried at the top size besides the default
    heavy_scene: str
    heavy_size: tuple
    heavy_samples: int
    heavy_reference_size: tuple
    heavy_reference_samples: int


FULL = PipelineConfig(ladder_scenes=("cornell_box", "outdoor_sky"),
                      ladder_sizes=((320, 240), (640, 480), (1280, 960), (1920, 1440)),
                      pass_variants=((1, True), (4, True), (4, False), (16, False)), heavy_scene="city_block", heavy_size=(1920, 1080),
                      heavy_samples=128, heavy_reference_size=(480, 270), heavy_reference_samples=1024)
SMOKE = PipelineConfig(ladder_scenes=("cornell_box",), ladder_sizes=((48, 36), (96, 72)), pass_variants=((1, True),),
                       heavy_scene="city_block", heavy_size=(96, 54), heavy_samples=4,
                       heavy_reference_size=(48, 27), heavy_reference_samples=16)


def box_down(image, shape) -> np.ndarray:
    """Mean over blocks: a frame at a whole multiple of the reference's size, on the reference's pixels."""
    h, w = shape
    factor = image.shape[0] // h
    if image.shape[0] != factor * h or image.shape[1] != factor * w:
        raise ValueError(f"a {image.shape[1]}x{image.shape[0]} frame is not a multiple of the {w}x{h} reference")
    if factor == 1:
        return image
    return image.reshape(h, factor, w, factor, -1).mean(axis=(1, 3))


def _score(ref, mask, image):
    from .metrics import flip_error, relative_rmse

    small = box_down(image, mask.shape)
    masked = lambda a: np.where(mask[..., None], a, 0.0)
    return relative_rmse(small, ref["final"], mask), flip_error(masked(small), masked(ref["final"]))


def ssdo_pipeline(blender, scene, folder, pass_samples, denoise=True):
    """The add-on's pipeline on `scene` as the panel runs it, with its time split: (lit image,
    {pass render, pass read, kernel, write}). Write is the Blender images and the multilayer EXR."""
    from ssdo_addon import SSDOSettings
    from ssdo_addon.lighting.recipe import DEFAULT_WORLD_LIGHT, PassContents, light_passes

    contents = PassContents.for_world_light(DEFAULT_WORLD_LIGHT, "CYCLES")
    camera, environment = blender.ssdo_inputs(scene)
    timing = {}
    passes, seconds, _, pass_camera = blender.ssdo_pass_render(scene, folder, pass_samples, denoise=denoise,
                                                               keep_world=contents.direct_has_world, timing=timing)
    start = time.perf_counter()
    lighting = light_passes(passes, pass_camera, SSDOSettings(**ONE_BOUNCE), contents,
                            None if contents.direct_has_world else environment)
    kernel = time.perf_counter() - start
    write = blender.write_back_seconds(lighting, passes.diffuse_color)
    write += blender.write_exr_seconds(os.path.join(folder, "ssdo_out.exr"), passes, lighting, contents, pass_camera)
    split = {"pass render": seconds - timing["read"], "pass read": timing["read"], "kernel": kernel, "write": write}
    return lighting.lit, split


def ladder(blender, config, main_config, folder, log) -> list[dict]:
    """One row per scene, size and contender: seconds (split for SSDO), error on the reference's pixels."""
    from .metrics import interior_mask

    rows = []
    for name in config.ladder_scenes:
        ref = reference(blender, name, main_config, folder, log)
        mask = interior_mask(ref["normal"])
        for width, height in config.ladder_sizes:
            scene = blender.open_scene(name, width, height)
            variants = [(main_config.gbuffer_samples, True)]
            if (width, height) == config.ladder_sizes[-1]:
                variants += list(config.pass_variants)
            for index, (pass_samples, denoise) in enumerate(variants):
                lit, split = ssdo_pipeline(blender, scene, folder, pass_samples, denoise)
                rmse, flip = _score(ref, mask, lit)
                label = f"SSDO default, {pass_samples} pass samples" + ("" if denoise else ", not denoised")
                rows.append(dict(scene=name, size=(width, height), contender=label, pass_samples=pass_samples,
                                 denoised=denoise, default=index == 0, seconds=sum(split.values()), split=split,
                                 rmse=rmse, flip=flip))
                log(f"pipeline: {name} {width}x{height} {label}: "
                    + ", ".join(f"{k} {v:.2f}" for k, v in split.items()) + f" s, error {rmse:.3f}")
            for samples, denoise in ((16, False), (4, True)):
                passes, seconds = blender.render_cycles(scene, folder, samples, max_bounces=1, denoise=denoise, seed=7)
                rmse, flip = _score(ref, mask, passes["combined"])
                label = f"Cycles 1 bounce{' + OIDN' if denoise else ''} {samples} spp"
                rows.append(dict(scene=name, size=(width, height), contender=label, seconds=seconds, rmse=rmse, flip=flip))
                log(f"pipeline: {name} {width}x{height} {label}: {seconds:.2f} s, error {rmse:.3f}")
    return rows


# Context views added to the heavy scene's 0-bounce render (its senders and occluders beyond the
# frame): rendered by the add-on's context render from the same camera, as Render SSDO does.
HEAVY_CONTEXT_SHARES = (25.0, 100.0, 200.0)


def context_view(blender, scene, folder, settings, share: float):
    """(ContextView, seconds) of the add-on's context render around `scene`'s frame, as Render SSDO
    renders it (pipeline.run.render_context_view, the world kept as in the studio's render)."""
    pipeline = blender.addon().pipeline.run
    camera, _ = blender.ssdo_inputs(scene)
    start = time.perf_counter()
    context, _ = pipeline.render_context_view(scene, scene.view_layers[0], scene.ssdo, True,
                                              pipeline.context_grid(camera, settings, share),
                                              os.path.join(folder, "context.exr"))
    return context, time.perf_counter() - start


def added_to_a_render(blender, config, folder, log, bounce_renders=(0, 1)) -> list[dict]:
    """The heavy scene: the studio's render with 0 and 1 bounces, and 0 bounces + SSDO on its passes
    (without and with a context view). SSDO at one bounce, as the reference holds."""
    from ssdo_addon import SSDOSettings
    from ssdo_addon.lighting.recipe import NORMAL_RENDER, light_passes

    from .metrics import interior_mask

    width, height = config.heavy_size
    ref_config = argparse.Namespace(width=config.heavy_reference_size[0], height=config.heavy_reference_size[1],
                                    reference_samples=config.heavy_reference_samples)
    ref = reference(blender, config.heavy_scene, ref_config, folder, log)
    mask = interior_mask(ref["normal"])
    rows = []
    scene = blender.open_scene(config.heavy_scene, width, height)
    camera, _ = blender.ssdo_inputs(scene)
    for bounces in bounce_renders:
        combined, passes, seconds, read = blender.render_production(scene, folder, config.heavy_samples, bounces)
        rmse, flip = _score(ref, mask, combined)
        rows.append(dict(contender=f"Cycles {bounces} bounce{'s' if bounces != 1 else ''}", seconds=seconds,
                         render=seconds, added=0.0, rmse=rmse, flip=flip))
        log(f"pipeline: {config.heavy_scene} {rows[-1]['contender']}: {seconds:.1f} s, error {rmse:.3f}")
        if bounces != 0:
            continue
        settings = SSDOSettings(**ONE_BOUNCE)
        for share in (0.0,) + HEAVY_CONTEXT_SHARES:
            context, context_seconds = (None, 0.0) if share == 0 else context_view(blender, scene, folder, settings,
                                                                                    share)
            start = time.perf_counter()
            lighting = light_passes(passes, camera, settings, NORMAL_RENDER, context=context)
            kernel = time.perf_counter() - start
            write = blender.write_back_seconds(lighting, passes.diffuse_color)
            write += blender.write_exr_seconds(os.path.join(folder, "ssdo_out.exr"), passes, lighting,
                                               NORMAL_RENDER, camera)
            rmse, flip = _score(ref, mask, lighting.lit)
            added = read + context_seconds + kernel + write
            label = "Cycles 0 bounces + SSDO (Apply on Render)" if share == 0 else \
                f"Cycles 0 bounces + SSDO, {share:.0f} % context view"
            rows.append(dict(contender=label, seconds=seconds + added, render=seconds, added=added, read=read,
                             context=context_seconds, kernel=kernel, write=write, rmse=rmse, flip=flip))
            log(f"pipeline: {config.heavy_scene} {label}: read {read:.2f} s, context render {context_seconds:.2f} s, "
                f"kernel {kernel:.2f} s, write {write:.2f} s, error {rmse:.3f}")
    return rows


def tables(data) -> list[str]:
    """The three tables as Markdown lines, from what `run` measured."""
    config = config_of(data)
    ref_w, ref_h = data["reference_size"]
    lines = ["## Resolution ladder: where the time goes", "",
             f"The add-on's pipeline at its defaults (pass render at {data['pass_samples']} samples with the world "
             "traced and its light denoised, kernel, file I/O: reading the pass EXR back (a second, warm read), "
             "writing the Blender images, the multilayer EXR and its PNG) against Cycles' whole render. Every frame "
             f"is 4:3 and box-filtered down to the {ref_w}x{ref_h} reference's pixels to be scored (no reference "
             "per size). Filtering down averages each block's noise, which favours the noisy contenders (Cycles) "
             "at the larger sizes, and edges average a little differently from the reference's point samples.", "",
             "| scene | size | contender | pass render (s) | kernel (s) | file I/O (s) | total (s) | rel. RMSE | FLIP |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in data["ladder"]:
        if "split" in r and not r["default"]:
            continue
        w, h = r["size"]
        if "split" in r:
            s = r["split"]
            lines.append(f"| {r['scene']} | {w}x{h} | {r['contender']} | {s['pass render']:.2f} | {s['kernel']:.2f} | "
                         f"{s['pass read'] + s['write']:.2f} | {r['seconds']:.2f} | {r['rmse']:.3f} | {r['flip']:.3f} |")
        else:
            lines.append(f"| {r['scene']} | {w}x{h} | {r['contender']} | | | | {r['seconds']:.2f} | {r['rmse']:.3f} | "
                         f"{r['flip']:.3f} |")
    top = config.ladder_sizes[-1]
    lines += ["", f"## Pass samples at {top[0]}x{top[1]}", "",
              "The pass render's samples go to the direct light (with shadows; denoised by OpenImageDenoise unless "
              "said); the other passes need one. Error of the final image on the reference's pixels:", "",
              "| scene | pass samples | pass light denoised | pass render (s) | total (s) | rel. RMSE | FLIP |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted((r for r in data["ladder"] if "split" in r and tuple(r["size"]) == tuple(top)),
                    key=lambda r: (r["scene"], r["pass_samples"], not r["denoised"])):
        lines.append(f"| {r['scene']} | {r['pass_samples']} | {'yes' if r['denoised'] else 'no'} | "
                     f"{r['split']['pass render']:.2f} | {r['seconds']:.2f} | {r['rmse']:.3f} | {r['flip']:.3f} |")
    w, h = config.heavy_size
    lines += ["", f"## Added to a real render: {config.heavy_scene}, {w}x{h}, {config.heavy_samples} samples", "",
              f"A studio's own render (adaptive sampling, OpenImageDenoise, default pixel filter) of "
              f"{config.heavy_scene}.blend, against a converged one-bounce reference at "
              f"{config.heavy_reference_size[0]}x{config.heavy_reference_size[1]} ({config.heavy_reference_samples} "
              "spp; frames box-filtered down to it). SSDO (one bounce, as the reference) lights the 0-bounce "
              "render's own passes, as Apply on Render does: what it adds is reading them, the kernel and its "
              "files; with a context view, also the add-on's context render around the frame.", "",
              "| contender | render (s) | added by SSDO (s) | of which context render (s) | added / render | total (s) "
              "| rel. RMSE | FLIP |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in data["heavy"]:
        lines.append(f"| {r['contender']} | {r['render']:.1f} | {r['added']:.2f} | {r.get('context', 0.0):.2f} | "
                     f"{r['added'] / r['render']:.3f} | {r['seconds']:.1f} | {r['rmse']:.3f} | {r['flip']:.3f} |")
    return lines


def plot(out: Path, data) -> None:
    """pipeline_time.png: stacked seconds per size (SSDO) beside Cycles' totals, per ladder scene."""
    config = config_of(data)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = config.ladder_scenes
    fig, axes = plt.subplots(1, len(scenes), figsize=(6 * len(scenes), 4), squeeze=False)
    for axis, name in zip(axes[0], scenes):
        sizes = [tuple(s) for s in config.ladder_sizes]
        x = np.arange(len(sizes))
        ssdo = [next(r for r in data["ladder"] if r["scene"] == name and tuple(r["size"]) == s and r.get("default"))
                for s in sizes]
        bottom = np.zeros(len(sizes))
        for part in ("pass render", "pass read", "kernel", "write"):
            values = np.array([r["split"][part] for r in ssdo])
            axis.bar(x - 0.2, values, 0.35, bottom=bottom, label=f"SSDO {part}")
            bottom += values
        for offset, label in ((0.2, "Cycles 1 bounce 16 spp"),):
            values = [next(r["seconds"] for r in data["ladder"] if r["scene"] == name and tuple(r["size"]) == s
                           and r["contender"] == label) for s in sizes]
            axis.bar(x + offset, values, 0.35, label=label, color="grey")
        axis.set_xticks(x, [f"{w}x{h}" for w, h in sizes])
        axis.set_ylabel("seconds")
        axis.set_title(f"{name}: where the time goes")
        axis.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "pipeline_time.png", dpi=110)
    plt.close(fig)


def run(blender, config, main_config, folder, log) -> dict:
    """Everything measured, with the configuration it was measured at (the report reads it back)."""
    from dataclasses import asdict

    return {"config": asdict(config), "pass_samples": main_config.gbuffer_samples,
            "reference_size": (main_config.width, main_config.height),
            "ladder": ladder(blender, config, main_config, folder, log),
            "heavy": added_to_a_render(blender, config, folder, log)}


def config_of(data) -> PipelineConfig:
    return config_from_json(PipelineConfig, data["config"])


def main(argv=None) -> int:
    import json

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="folder for pipeline.md and its plot")
    parser.add_argument("--smoke", action="store_true", help="tiny sizes (CI)")
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    config, main_config = (SMOKE, bench_config.SMOKE) if args.smoke else (FULL, bench_config.FULL)
    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(f"bench: {message}", flush=True)
    with tempfile.TemporaryDirectory(prefix="ssdo_bench_") as folder:
        data = run(blender, config, main_config, folder, log)
    (args.out / "pipeline.md").write_text("\n".join(["# Where the time goes", ""] + tables(data)) + "\n")
    (args.out / "pipeline.json").write_text(json.dumps(data, indent=1))
    plot(args.out, data)
    log(f"wrote {args.out / 'pipeline.md'}")
    from ssdo_blender.pipeline.console import remove_blender_session_folder

    remove_blender_session_folder()
    return 0


if __name__ == "__main__":
    import sys

    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)   # as bench/__main__.py: bpy 4.5 can hang in its exit handlers
