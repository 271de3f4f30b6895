"""docs/figures/acc-pareto.png: every family's settings and front (fuel per window against
pooled RMS gap error) in one panel, g* marked; beside it, each family's saving per window at g*.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjdrive.scenarios.run_folder import atomic_write
from mjdrive.scenarios.studies.acc_pareto import FAMILIES, REFERENCE, ParetoStudy


def _style(name: str) -> tuple[str, str]:
    family = FAMILIES.get(name)
    return (family.colour, family.title) if family else ("0.3", name)


def write_figure(study: ParetoStudy, path: Path, *, title: str = "acc-pareto") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(study.campaign.windows)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11.5, 4.6), width_ratios=(1.4, 1.0))
    for name, front in study.fronts.items():
        colour, label = _style(name)
        gap = [p.pooled_gap_m for p in front.points]
        fuel = [p.pooled_fuel_g / n for p in front.points]
        ax.scatter(gap, fuel, s=14, color=colour, alpha=0.35)
        ax.plot(front.gap_m, front.fuel_g / n, "-o", ms=4, color=colour, label=label)
    ax.axvline(study.gap_m, color="0.5", ls="--", lw=0.8, label=f"g* = {study.gap_m:.2f} m")
    ax.set_xlabel("RMS gap error, pooled over the windows [m]")
    ax.set_ylabel("fuel per 30 s window, mean [g] (plant engine map)")
    ax.set_title(f"{title}: fronts over {n} windows", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    windows = study.campaign.windows
    width = 0.8 / max(len(study.comparisons), 1)
    for k, (name, comp) in enumerate(study.comparisons.items()):
        colour, label = _style(name)
        x = np.arange(n) + (k - (len(study.comparisons) - 1) / 2) * width
        bx.bar(x, comp.window_saving_pct, width=width, color=colour,
               label=f"{label}: pooled {comp.saving_pct:+.2f} %")  # fmt: skip
    bx.axhline(0.0, color="k", lw=0.6)
    bx.axhline(-1.0, color="r", lw=0.6, ls=":")
    step = max(1, n // 12)
    bx.set_xticks(np.arange(n)[::step], list(windows[::step]), rotation=60, fontsize=7)
    bx.set_xlabel("window (start on the trace [s])")
    bx.set_ylabel(f"saving vs {_style(REFERENCE)[1]} at g* [%]")
    bx.set_title("per window at equal pooled RMS gap error", fontsize=10)
    if study.comparisons:
        bx.legend(fontsize=7)
    bx.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return path
