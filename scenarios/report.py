"""`report.png`: a multi-panel matplotlib figure of a run (the panels: `scenarios.report_data`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjdrive.scenarios.report_data import ReportData, report_data  # noqa: E402
from mjdrive.scenarios.trace import Trace  # noqa: E402

_HEADLINE = (
    "offset_mean_m", "offset_std_m", "grade_err_std_deg", "bankroll_err_std_deg", "fuel_g",
    "gap_err_rms_m",
)  # fmt: skip


def write_report(path: Path, *, trace: Trace, title: str, metrics: dict[str, float]) -> None:
    """Draw a run's trace into `path` (PNG)."""
    render_report(path, data=report_data(trace), title=title, metrics=metrics)


def render_report(path: Path, *, data: ReportData, title: str, metrics: dict[str, float]) -> None:
    """Draw `data` (two columns of panels, the headline metrics in the title) into `path`."""
    panels = data.panels
    rows = (len(panels) + 1) // 2
    fig, axes = plt.subplots(rows, 2, figsize=(13, 2.4 * rows + 0.8), sharex=True, squeeze=False)
    for ax, (label, names) in zip(axes.flat, panels, strict=False):
        for name in names:
            style = "--" if name.endswith("/estimate") or name.startswith("commands") else "-"
            ax.plot(data.time_s, data.columns[name], style, lw=1.1, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")  # "best" scans every data point: ~1 s a run
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    headline = ", ".join(f"{k} {v:.3g}" for k, v in metrics.items() if k in _HEADLINE)
    fig.suptitle(f"{title}   {headline}", fontsize=10)
    height = 2.4 * rows + 0.8
    # fixed margins: tight_layout draws the whole figure once more to measure it (~1 s a run)
    fig.subplots_adjust(
        left=0.07, right=0.985, bottom=0.55 / height, top=1.0 - 0.45 / height, wspace=0.2
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
