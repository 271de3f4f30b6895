"""`report.png`: a multi-panel matplotlib figure of a run (the panels: `scenarios.report_data`).

`ReportFigure` builds the figure for a set of panels before it has their data, so that the
report process (`scenarios.report_process`) can build it, and draw it once (`warm`: the tick
artists, fonts and text layouts matplotlib creates on a first draw, ~60 % of a report's drawing
time), while the run simulates; given the data it only sets the lines and draws. A figure
built, warmed and drawn gives the same pixels as one built and drawn (tests/test_report_process.py).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mjdrive.scenarios.report_data import Panels, ReportData, report_data  # noqa: E402
from mjdrive.scenarios.trace import Trace  # noqa: E402

_HEADLINE = (
    "offset_mean_m", "offset_std_m", "grade_err_std_deg", "bankroll_err_std_deg", "fuel_g",
    "gap_err_rms_m",
)  # fmt: skip
_WARM_TICKS = 14  # tick artists made ahead per axis (a panel shows 5-10)


class ReportFigure:
    """The report's figure for `panels` (two columns, a shared time axis), lines not yet set."""

    def __init__(self, panels: Panels) -> None:
        self.panels = panels
        rows = (len(panels) + 1) // 2
        height = 2.4 * rows + 0.8
        fig, axes = plt.subplots(rows, 2, figsize=(13, height), sharex=True, squeeze=False)
        self._fig, self._axes, self._lines = fig, axes, {}
        placeholder = np.zeros(2)
        for ax, (label, names) in zip(axes.flat, panels, strict=False):
            for name in names:
                style = "--" if name.endswith("/estimate") or name.startswith("commands") else "-"
                (self._lines[name],) = ax.plot(placeholder, placeholder, style, lw=1.1, label=name)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")  # "best" scans every data point: ~1 s a run
        for ax in axes.flat[len(panels) :]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        # fixed margins: tight_layout draws the whole figure once more to measure it (~1 s a run)
        fig.subplots_adjust(
            left=0.07, right=0.985, bottom=0.55 / height, top=1.0 - 0.45 / height, wspace=0.2
        )

    def warm(self) -> None:
        """Draw once without data and make the tick artists ahead (what the final draw reuses)."""
        self._fig.canvas.draw()
        for ax in self._axes.flat:
            ax.xaxis.get_major_ticks(_WARM_TICKS)
            ax.yaxis.get_major_ticks(_WARM_TICKS)

    def save(self, path: Path, *, data: ReportData, title: str, metrics: dict[str, float]) -> None:
        """Set the lines to `data` (its panels must be this figure's), title it, write the PNG."""
        if data.panels != self.panels:
            raise ValueError("ReportFigure.save: data.panels differ from the figure's panels")
        for name, line in self._lines.items():
            line.set_data(data.time_s, data.columns[name])
        for ax in self._axes.flat:
            ax.relim()
            ax.autoscale_view()
        headline = ", ".join(f"{k} {v:.3g}" for k, v in metrics.items() if k in _HEADLINE)
        self._fig.suptitle(f"{title}   {headline}", fontsize=10)
        self._fig.savefig(path, dpi=110)

    def close(self) -> None:
        plt.close(self._fig)


def write_report(path: Path, *, trace: Trace, title: str, metrics: dict[str, float]) -> None:
    """Draw a run's trace into `path` (PNG)."""
    render_report(path, data=report_data(trace), title=title, metrics=metrics)


def render_report(path: Path, *, data: ReportData, title: str, metrics: dict[str, float]) -> None:
    """Draw `data` (two columns of panels, the headline metrics in the title) into `path`."""
    figure = ReportFigure(data.panels)
    try:
        figure.save(path, data=data, title=title, metrics=metrics)
    finally:
        figure.close()
