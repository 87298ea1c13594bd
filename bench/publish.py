"""Everything a run leaves in DIR, from measured data: results.md with bench.pipeline's and
bench.frame_quality's tables after the main run's, the plots and the printed verdicts; and all of
it again from DIR's JSON alone (--report-only), rendering nothing."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict
from pathlib import Path

from . import frame_quality, pipeline
from .config import FULL, SMOKE, Config, config_from_json
from .contenders import Row
from .error_plots import plot
from .report import acceptance, comparisons, write_report


def publish(out: Path, rows, noise, scaling_data, config, seconds, pipeline_data=None, frame_data=None) -> None:
    """results.md, results.json and the plots from the measured data (and bench.pipeline's and
    bench.frame_quality's, if any)."""
    write_report(out, rows, noise, scaling_data, config, seconds)
    plot(out, rows, config)
    if pipeline_data is not None:
        with open(out / "results.md", "a") as report:
            report.write("\n" + "\n".join(pipeline.tables(pipeline_data)) + "\n\n"
                         "![where the time goes](pipeline_time.png)\n")
        pipeline.plot(out, pipeline_data)
    if frame_data is not None:
        with open(out / "results.md", "a") as report:
            report.write("\n## The finished frame (SSDO Combined), edges included\n\n"
                         + "\n".join(frame_quality.tables(frame_data)) + "\n")
    for line in acceptance(rows) + comparisons(rows):
        print(line)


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
