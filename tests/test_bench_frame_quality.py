"""bench.frame_quality's smoke run: the finished frame scored on the whole frame, its silhouette band
and its interior, with the same tables as the full run (keeps the benchmark from rotting)."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

needs = [m for m in ("bpy", "flip_evaluator") if importlib.util.find_spec(m) is None]


@pytest.mark.skipif(bool(needs), reason=f"benchmark needs {', '.join(needs)}")
def test_smoke_run_scores_the_finished_frame_whole_band_and_interior(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    completed = subprocess.run([sys.executable, "-m", "bench.frame_quality", "--out", str(tmp_path), "--smoke"],
                               cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert completed.returncode == 0, completed.stdout[-3000:] + completed.stderr[-3000:]
    table = (tmp_path / "frame_quality.md").read_text()
    for metric in ("relative RMSE", "FLIP"):
        for region in ("whole frame (every pixel)", "silhouette band", "interior"):
            assert f"## Finished frame, {metric}: {region}" in table
    for contender in ("Cycles 4 spp, scene's bounces (4 diffuse)", "Cycles 4 spp, 0 diffuse bounces (no GI)",
                      "SSDO Combined, filtered frame on (default)", "SSDO Combined, filtered frame off",
                      "filtered frame render + reference's bounce", "pass render's frame + reference's bounce"):
        assert f"| {contender}" in table
    assert "where Render SSDO's time goes" in table and "the silhouette band against Cycles' own frame" in table

    data = json.loads((tmp_path / "frame_quality.json").read_text())
    (scene,) = data["scenes"]
    assert scene["scene"] == "object_on_ground"
    pixels = scene["pixels"]
    assert pixels["whole"] == 64 * 48 and 0 < pixels["band"] < pixels["whole"] and 0 < pixels["interior"]
    # geometry from the pass render's mask is (all but a pixel or two) where SSDO Diffuse Color is non-zero
    assert scene["albedo_mask_disagreement"] <= max(2, pixels["band"] // 20)
    rows = {r["contender"]: r for r in scene["rows"]}
    for row in rows.values():
        for key in ("rmse_whole", "rmse_band", "rmse_interior", "flip_whole", "flip_band", "flip_interior"):
            assert row[key] is not None and 0 <= row[key] < 2, (row["contender"], key, row[key])
    on, off = rows["SSDO Combined, filtered frame on (default)"], rows["SSDO Combined, filtered frame off"]
    # the SSDO Combined image is the pipeline's finished frame; only the filtered one renders a frame
    assert on["image_matches_result"] < 1e-6 and off["image_matches_result"] < 1e-6
    assert on["split"]["filtered frame render"] > 0 and off["split"]["filtered frame render"] == 0
    assert all(v >= 0 for v in on["split"].values())
    # the filtered frame's edges are smoother than the aliased pass render's (0.03 against 0.11 here)
    assert on["rmse_band"] < off["rmse_band"]

    (tmp_path / "frame_quality.md").unlink()
    again = subprocess.run([sys.executable, "-m", "bench.frame_quality", "--out", str(tmp_path), "--report-only"],
                           cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert (tmp_path / "frame_quality.md").read_text() == table
