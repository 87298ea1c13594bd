"""The main run's report: results.md's tables and verdicts, each read from the measured rows (so
--report-only can write them again from results.json), and results.json itself."""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .config import RESOLUTION_LADDER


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


def _auto_label(height: int) -> str:
    from ssdo_addon.config.settings import resolution_name
    from ssdo_addon.estimators.resolution import trace_factor

    return resolution_name(trace_factor(0, height))


def write_report(out: Path, rows, references, scaling_data, config, seconds):
    import platform

    import bpy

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
