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
import json
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

from . import frame_quality, pipeline
from .check_images import write_check_image
from .config import FULL, SMOKE, Config
from .contenders import cycles_rows, eevee_rows
from .kernel_scaling import scaling
from .publish import publish, report_only
from .references import reference
from .ssdo_contenders import ssdo_rows


def main(argv=None) -> int:
    """The whole run: each scene's contenders, bench.pipeline's and bench.frame_quality's runs, the
    kernel's scaling and crawl, then the report (with --report-only, the report alone)."""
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
            pipeline_config = pipeline.SMOKE if args.smoke else pipeline.FULL
            pipeline_data = pipeline.run(blender, pipeline_config, config, folder, log)
        frame_data = None
        if not args.skip_frame_quality:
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
