"""What the context view brings (issue 23): Render SSDO's finished frame with Context View 0, 25,
50 and 100 % (and 0 and 50 % without the continuation past the border), against the converged whole frame of bench.frame_quality (its cached references).

    python -m bench.context_view --out DIR                 # the sample scenes at 320x240
    python -m bench.context_view --out DIR --scenes street_canyon --shares 0 50

Per scene and share: relative RMSE of the finished frame (whole frame and interior), the no-GI
frame's for scale (Cycles, 0 diffuse bounces), and the pipeline's time split: the pass render,
the context render and the kernel. Writes DIR/context_view.md and .json.
"""

from __future__ import annotations

import argparse
import importlib
import json
import tempfile
from pathlib import Path

import numpy as np

from ssdo_addon.config.settings import SSDOSettings
from ssdo_addon.estimators.hidden_side import HIDDEN_SIDES

from . import frame_quality as fq

SHARES = (0.0, 25.0, 50.0, 100.0)
DEFAULT_BOUNCES = SSDOSettings().diffuse_bounces


ENGINE = "CYCLES"     # --engine eevee: Eevee renders the passes (World Light Auto: screen space)


def ssdo_run(blender, name, config, share: float, continued: bool = True, bounces: int = DEFAULT_BOUNCES,
             hidden_side: str = "fitted", connected: bool = True) -> dict:
    """Render SSDO with Context View `share`; `continued` False: without the continuation past the
    border, `connected` False: each sample covering its own slab alone (kernel switches no panel
    shows, set here through the scene's settings); hidden_side: what a sender seen from behind
    sends (the hidden_side setting)."""
    scene = fq.open_scene(blender, name, config.width, config.height)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    importlib.import_module("ssdo_addon.lighting.compute").forget_previous_frame()
    scene.ssdo.context_view = share
    scene.ssdo.auto_context = False          # the share as given, 0 included
    scene.ssdo.diffuse_bounces = bounces
    scene.ssdo.pass_engine = ENGINE
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    group = type(scene.ssdo)
    declared = group.kernel_settings
    group.kernel_settings = lambda self: declared(self).with_(continue_past_border=continued,
                                                              connect_surfaces=connected, hidden_side=hidden_side)
    try:
        run.run()
    finally:
        group.kernel_settings = declared
    combined = fq._image_rgba("SSDO Combined", config.height, config.width)[..., :3]
    timings = dict(run.timings)
    return dict(rgb=combined, mask=np.asarray(run.passes.mask, bool), timings=timings,
                report=scene.ssdo.last_report)


def measure(blender, name, config, folder, shares, uncontinued, bounce_counts, log, hidden_sides=(),
            unconnected=False) -> dict:
    ref = fq.reference(blender, name, config, folder, log)
    no_gi, no_gi_seconds = fq.cycles_frame(blender, name, config, folder, 0)
    runs = {(share, True, bounces, "fitted"): ssdo_run(blender, name, config, share, True, bounces)
            for bounces in bounce_counts for share in shares}
    runs.update({(share, False, DEFAULT_BOUNCES, "fitted"): ssdo_run(blender, name, config, share, False)
                 for share in uncontinued})
    runs.update({(0.0, True, bounces, side): ssdo_run(blender, name, config, 0.0, True, bounces, side)
                 for side in hidden_sides if side != "fitted" for bounces in bounce_counts})
    if unconnected:
        runs.update({(0.0, True, bounces, "unconnected"): ssdo_run(blender, name, config, 0.0, True, bounces,
                                                                   connected=False) for bounces in bounce_counts})
    masks = fq.regions(runs[(shares[0], True, bounce_counts[0], "fitted")]["mask"])
    rows = [dict(contender="Cycles, 0 diffuse bounces (no GI)", seconds=no_gi_seconds,
                 **fq.scores(no_gi[..., :3], ref["final"], masks))]
    for (share, continued, bounces, side), run in runs.items():
        t = run["timings"]
        label = f"SSDO, context view {share:g} %" + ("" if continued else ", no continuation past the border") \
            + (f", {bounces} bounce{'s' if bounces > 1 else ''}" if bounces != DEFAULT_BOUNCES else "") \
            + (", surfaces not connected" if side == "unconnected" else
               f", hidden sides {side}" if side != "fitted" else "")
        rows.append(dict(contender=label, share=share, continued=continued,
                         render=t.get("render", 0.0), frame_render=t.get("frame render", 0.0),
                         context_render=t.get("context render", 0.0), kernel=t.get("kernel", 0.0),
                         **fq.scores(run["rgb"], ref["final"], masks)))
        log(f"{name}: {label}: whole {rows[-1]['rmse_whole']:.4f}, interior "
            f"{rows[-1]['rmse_interior']:.4f}, context render {rows[-1]['context_render']:.2f} s, "
            f"kernel {rows[-1]['kernel']:.2f} s")
    return dict(scene=name, rows=rows)


def tables(data) -> list[str]:
    lines = ["# Context view: light from beyond the frame", "",
             f"`python -m bench.context_view --out DIR` ({data['size'][0]}x{data['size'][1]}, Blender "
             f"{data['blender']}, pass engine {data.get('engine', 'CYCLES').title()}): relative RMSE of the finished frame against bench.frame_quality's "
             "converged whole frame; times in seconds (pass render, the filtered frame render, the context "
             "render, kernel).", "",
             "| scene | contender | whole | interior | of no GI (whole) | pass render | frame render | context render | kernel |",
             "|---|---|---|---|---|---|---|---|---|"]
    for scene in data["scenes"]:
        no_gi = scene["rows"][0]["rmse_whole"]
        for row in scene["rows"]:
            times = [row.get(k) for k in ("render", "frame_render", "context_render", "kernel")]
            cells = " | ".join("" if t is None else f"{t:.2f}" for t in times)
            lines.append(f"| {scene['scene']} | {row['contender']} | {row['rmse_whole']:.4f} | "
                         f"{row['rmse_interior']:.4f} | {row['rmse_whole'] / no_gi:.2f} | {cells} |")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", nargs="*", default=list(fq.SCENES))
    parser.add_argument("--shares", nargs="*", type=float, default=list(SHARES))
    parser.add_argument("--uncontinued", nargs="*", type=float, default=[0.0, 50.0],
                        help="shares also run without the continuation past the border")
    parser.add_argument("--bounces", nargs="*", type=int, default=[DEFAULT_BOUNCES],
                        help="Diffuse Bounces to run each share with (default: the settings' default)")
    parser.add_argument("--size", type=int, nargs=2, default=(fq.FULL.width, fq.FULL.height))
    parser.add_argument("--hidden-sides", nargs="*", default=[], choices=HIDDEN_SIDES,
                        help="also run context view 0 with senders seen from behind sending nothing (black) or "
                             "their visible side's light (visible), against the default's fit")
    parser.add_argument("--unconnected", action="store_true",
                        help="also run context view 0 with each sample covering its own slab alone (consecutive "
                             "samples on one surface not connected), against the default")
    parser.add_argument("--engine", choices=("cycles", "eevee"), default="cycles", help="the pass engine")
    args = parser.parse_args(argv)
    global ENGINE
    ENGINE = args.engine.upper()
    config = fq.FrameConfig(**{**fq.asdict(fq.FULL), "width": args.size[0], "height": args.size[1],
                               "scenes": tuple(args.scenes)})
    log = lambda message: print(f"bench: {message}", flush=True)
    import bpy

    from . import blender_runs as blender

    with tempfile.TemporaryDirectory(prefix="ssdo_context_") as folder:
        fq.warm_up(blender, args.scenes[0], folder)
        scenes = [measure(blender, name, config, folder, tuple(args.shares), tuple(args.uncontinued),
                          tuple(args.bounces), log, tuple(args.hidden_sides), args.unconnected)
                  for name in args.scenes]
    data = dict(size=list(args.size), blender=bpy.app.version_string, engine=ENGINE, scenes=scenes)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "context_view.json").write_text(json.dumps(data, indent=1, default=float))
    (args.out / "context_view.md").write_text("\n".join(tables(data)) + "\n")
    log(f"wrote {args.out / 'context_view.md'}")
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
