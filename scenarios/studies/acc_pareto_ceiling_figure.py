"""docs/figures/acc-pareto-ceiling.png: the fronts and the DP ceiling as fuel saved against the
LQ default's run, over the pooled RMS gap error (at g* the distances are the rows' numbers);
beside it, per window, each economic family's saving at g* against the window's ceiling."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjdrive.scenarios.run_folder import atomic_write
from mjdrive.scenarios.studies import acc_pareto_ceiling as ceiling
from mjdrive.scenarios.studies.acc_pareto import (
    FAMILIES,
    REFERENCE,
    ParetoStudy,
    front_fuel_at,
    saving_pct,
)
from mjdrive.scenarios.studies.acc_pareto_figure import _style


def write_ceiling_figure(
    study: ParetoStudy, ceilings: list[ceiling.WindowCeiling], path: Path
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = ceiling.solved(ceilings)
    reference = study.fronts[REFERENCE]
    lq_fuel = front_fuel_at(reference.gap_m, reference.fuel_g, study.gap_m)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11.5, 4.6), width_ratios=(1.3, 1.0))
    for name, front in study.fronts.items():
        colour, label = _style(name)
        ax.plot(front.gap_m, [saving_pct(lq_fuel, f) for f in front.fuel_g], "-o", ms=4,
                color=colour, label=label)  # fmt: skip
    hi = max(float(f.gap_m.max()) for f in study.fronts.values())
    grid = np.linspace(0.25, min(hi, 2.5), 60)
    ax.plot(grid, [ceiling.pooled_saving_pct(ok, g) for g in grid], "k-", lw=2,
            label="ceiling (DP, gear free, engine map; model fuel)")  # fmt: skip
    ax.axvline(study.gap_m, color="0.5", ls="--", lw=0.8, label=f"g* = {study.gap_m:.2f} m")
    ax.set_xlabel("RMS gap error, pooled over the windows [m]")
    ax.set_ylabel(f"fuel saved vs the {_style(REFERENCE)[1]} default at g* [%]")
    ax.set_title(f"fronts and ceiling over {len(ok)} windows", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    cap = {c.window: c.saving_pct for c in ok}
    for name, comp in study.comparisons.items():
        if name not in FAMILIES or not name.startswith("econ"):
            continue
        colour, label = _style(name)
        have = [(cap[w], s) for w, s in zip(comp.windows, comp.window_saving_pct, strict=True)
                if w in cap]  # fmt: skip
        x, y = np.array(have).T
        bx.scatter(x, y, s=14, color=colour, label=f"{label}: pooled {comp.saving_pct:+.2f} %")
    top = max(cap.values())
    bx.plot([0, top], [0, top], "k-", lw=0.8, label="= the window's ceiling")
    bx.axhline(-1.0, color="r", lw=0.6, ls=":")
    bx.set_xlabel("window's ceiling at its LQ gap error [%]")
    bx.set_ylabel("saving at g* vs the LQ [%]")
    bx.set_title("per window", fontsize=10)
    bx.legend(fontsize=7)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return path
