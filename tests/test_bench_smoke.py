"""The benchmark's smoke run: same outputs as the full run, tiny images (keeps bench/ from rotting)."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

needs = [m for m in ("bpy", "matplotlib", "flip_evaluator") if importlib.util.find_spec(m) is None]


@pytest.mark.skipif(bool(needs), reason=f"benchmark needs {', '.join(needs)}")
def test_smoke_run_writes_the_table_the_plot_and_the_verdicts(tmp_path):
    completed = subprocess.run([sys.executable, "-m", "bench", "--out", str(tmp_path), "--smoke"], cwd=ROOT,
                               capture_output=True, text=True, timeout=900,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert completed.returncode == 0, completed.stdout[-3000:] + completed.stderr[-3000:]
    table = (tmp_path / "results.md").read_text()
    for contender in ("SSDO classic raw N=4", "SSDO classic denoised N=8", "SSDO marched N=4 steps=8 r=4 thickness=1",
                      "SSDO bitmask N=1 steps=8 r=4 thickness=0.5", "SSDO default: ", "SSDO classic denoised N=16 r=4",
                      "SSAO", "Cycles 1 bounce 4 spp", "Cycles 0 bounces"):
        assert contender in table
    assert "Reference noise" in table and "Kernel scaling" in table
    assert "The defaults against Classic at the same kernel time" in table
    no_gi = table.split("## The default against no GI")[1].split("\n## ")[0]
    assert "| cornell_box | " in no_gi
    for section in ("Image quality at the defaults", "seed-to-seed Indirect", "## Trace resolution",
                    "| cornell_box | quarter |", "against Classic N=16", "Crawl: the noise when the camera moves"):
        assert section in table
    for image in ("check_cornell_box.png", "crops_cornell_box.png"):
        assert (tmp_path / image).stat().st_size > 1000
    assert (tmp_path / "error_vs_time_cornell_box.png").stat().st_size > 1000
    assert (tmp_path / "kernel_time_cornell_box.png").stat().st_size > 1000
    assert "at equal time" in completed.stdout
    # bench.pipeline: the time split up the sizes, the pass samples, the heavy scene added to a render
    for section in ("## Resolution ladder: where the time goes", "| cornell_box | 96x72 | SSDO default, 4 pass samples |",
                    "## Pass samples at 96x72", "## Added to a real render: city_block",
                    "| Cycles 0 bounces + SSDO (Apply on Render) |", "| Cycles 1 bounce |"):
        assert section in table
    assert (tmp_path / "pipeline_time.png").stat().st_size > 1000
    # the report again from the data alone, rendering nothing
    (tmp_path / "results.md").unlink()
    again = subprocess.run([sys.executable, "-m", "bench", "--out", str(tmp_path), "--report-only"], cwd=ROOT,
                           capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert (tmp_path / "results.md").read_text() == table


@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bench.shot needs bpy")
def test_the_shot_benchmarks_smoke_run_measures_every_window_against_cycles(tmp_path):
    completed = subprocess.run([sys.executable, "-m", "bench.shot", "--out", str(tmp_path), "--smoke"], cwd=ROOT,
                               capture_output=True, text=True, timeout=900,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert completed.returncode == 0, completed.stdout[-3000:] + completed.stderr[-3000:]
    table = (tmp_path / "shot.md").read_text()
    for row in ("| SSDO, shot window 0 |", "| SSDO, shot window 1 |", "| Cycles 16 spp + OIDN |",
                "| converged render, one half |", "A frame's record"):
        assert row in table
    assert (tmp_path / "shot_strip.png").stat().st_size > 1000
