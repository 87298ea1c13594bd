"""Silhouettes of the filtered frame: each surface an edge pixel covers lit with its own light.

    python -m bench.edge_crops --out DIR [--scenes ...]      # 320x240, references from bench.frame_quality

Render SSDO at the defaults (Cycles passes, the filtered frame render) on each scene; its lit
frame is finished twice from the same layers: with the edge pixels taken apart
(lighting/edge_coverage.py, the default) and, as before, with every pixel's light that of the
surface at its centre times the filtered albedo. Both are scored against bench.frame_quality's
converged whole frame on the edge pixels (a neighbour on another surface or in the background:
edge_coverage.surface_edges) and the whole frame; edges_<scene>.png shows the blocks and silhouettes magnified: before, after, reference.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from .check_images import CROP_ZOOM, _display
from .frame_quality import FULL, SCENES, open_scene, reference, regions, scores

# Regions with silhouettes, as fractions of the frame (top, bottom, left, right).
EDGE_CROPS = {"cornell_box": (0.55, 0.92, 0.30, 0.70), "object_on_ground": (0.25, 0.75, 0.30, 0.70)}


def finished_both_ways(blender, name, config) -> dict:
    """The default's finished frame with and without the edge pixels taken apart, and its mask."""
    from ssdo_addon.lighting.recipe import finish

    scene = open_scene(blender, name, config.width, config.height)
    package = blender.addon()
    package.pipeline.run.clear_cache()
    run = package.pipeline.run.SSDORun(scene, report=lambda level, message: None)
    run.run()
    lit = run.lit
    environment = run.written_by.get("environment")
    after = finish(lit.lighting, lit.frame, lit.passes.mask, lit.camera, environment, lit.passes)
    before = finish(lit.lighting, lit.frame, lit.passes.mask, lit.camera, environment)
    from ssdo_addon.lighting.edge_coverage import surface_edges

    edges = surface_edges(lit.passes.position, lit.passes.normal, lit.passes.mask)
    return {"after": after.combined[..., :3], "before": before.combined[..., :3], "mask": lit.passes.mask,
            "edges": edges}


def _crop(image, box) -> np.ndarray:
    height, width = image.shape[:2]
    top, bottom, left, right = box
    piece = _display(image)[int(top * height):int(bottom * height), int(left * width):int(right * width)]
    return np.repeat(np.repeat(piece, CROP_ZOOM, 0), CROP_ZOOM, 1)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.edge_crops")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES))
    args = parser.parse_args(argv)
    from . import blender_runs as blender

    import OpenImageIO as oiio

    args.out.mkdir(parents=True, exist_ok=True)
    log = lambda message: print(f"edge_crops: {message}", file=sys.stderr, flush=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="ssdo_edge_crops_") as folder:
        for name in args.scenes:
            ref = reference(blender, name, FULL, folder, log)["final"][..., :3]
            frames = finished_both_ways(blender, name, FULL)
            masks = dict(regions(frames["mask"]), edges=frames["edges"])
            results[name] = {way: scores(frames[way], ref, masks) for way in ("before", "after")}
            log(f"{name}: edges {results[name]['before']['rmse_edges']:.4f} -> {results[name]['after']['rmse_edges']:.4f}")
            if name in EDGE_CROPS:
                pieces = [_crop(image, EDGE_CROPS[name]) for image in (frames["before"], frames["after"], ref)]
                gap = np.full((pieces[0].shape[0], 8, 3), 255, np.uint8)
                strip = np.concatenate([pieces[0], gap, pieces[1], gap, pieces[2]], axis=1)
                oiio.ImageBuf(np.ascontiguousarray(strip)).write(str(args.out / f"edges_{name}.png"))
    lines = ["# Silhouettes of the filtered frame", "",
             f"{FULL.width}x{FULL.height}, Render SSDO at the defaults (Cycles passes, the filtered frame render), "
             "finished with each edge pixel's surfaces lit apart (after) and with the centre surface's light alone "
             "(before), against bench.frame_quality's converged whole frame. Relative RMSE on the edge pixels (a neighbour on "
             "another surface or in the background) / the whole frame.",
             "", "| scene | before | after |", "| --- | --- | --- |"]
    for name, row in results.items():
        cells = [f"{row[way]['rmse_edges']:.4f} / {row[way]['rmse_whole']:.4f}" for way in ("before", "after")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    (args.out / "edge_crops.md").write_text("\n".join(lines) + "\n")
    (args.out / "edge_crops.json").write_text(json.dumps(results, indent=1, default=float))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from . import blender_runs

    blender_runs.run_as_script(main)
