"""The main run's plots: error against time per scene, everything by pipeline time and SSDO's
estimators alone by kernel time (where the bar of half Classic's error is read)."""

from __future__ import annotations

from pathlib import Path


def plot(out: Path, rows, config):
    """Per scene: everything by pipeline time, and SSDO's estimators alone by kernel time (the pass
    render they share left out), where the bar "half of Classic's error at the same kernel time"
    is read."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for scene in config.scenes:
        # Eevee's times are software GL's here, not comparable on a time axis (its own table has them)
        here = [r for r in rows if r.scene == scene and not r.family.startswith("Eevee")]
        _error_plot(plt, out / f"error_vs_time_{scene}.png", here, lambda r: r.pipeline_s, "pipeline time (s)",
                    f"{scene}: error against time", connect=True)
        classic = [r.rmse_final for r in here if r.family in ("SSDO classic raw", "SSDO classic denoised")]
        _error_plot(plt, out / f"kernel_time_{scene}.png", [r for r in here if r.family.startswith("SSDO")],
                    lambda r: r.kernel_s, "kernel time (s)", f"{scene}: SSDO estimators by kernel time",
                    connect=False, half=0.5 * min(classic) if classic else None)


def _error_plot(plt, path: Path, rows, time_of, xlabel, title, connect, half=None):
    figure, axis = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    families = list(dict.fromkeys(r.family for r in rows))
    for family in families:
        xs, ys = zip(*sorted((time_of(r), r.rmse_final) for r in rows if r.family == family))
        axis.plot(xs, ys, marker="o", label=family, linestyle="-" if connect and len(xs) > 1 else "none")
    if half is not None:
        axis.axhline(half, color="grey", linestyle="--", linewidth=1, label="half of Classic's best (r=0.5)")
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xlabel(xlabel)
    axis.set_ylabel("final image relative RMSE")
    axis.set_title(title)
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)
